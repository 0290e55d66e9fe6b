"""The keyboard teleop in a real pseudo-terminal, against a running simulator and controller."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import JointStateMsg, StringMsg, TwistStampedMsg
from rrrobot_msgs_py.ros import msg_type, topic_qos

from .conftest import Client, Processes

pytestmark = pytest.mark.ros


def read_until(fd: int, text: str, timeout: float = 20.0) -> str:
    seen = ""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            try:
                seen += os.read(fd, 4096).decode(errors="replace")
            except OSError:
                break
            if text in seen:
                return seen
    raise AssertionError(f"{text!r} not seen; screen was:\n{seen}")


def _gait_parameter(client: Client) -> str:
    from rcl_interfaces.srv import GetParameters

    reply = client.call(GetParameters, "/gait_controller/get_parameters",
                        GetParameters.Request(names=["gait"]))
    return str(reply.values[0].string_value)


def _set_gait_parameter(client: Client, name: str) -> Any:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    reply = client.call(SetParameters, "/gait_controller/set_parameters", SetParameters.Request(
        parameters=[Parameter("gait", Parameter.Type.STRING, name).to_parameter_msg()]))
    return reply.results[0]


def test_teleop_keys(processes: Processes, client: Client, ros_env: dict[str, str],
                     tmp_path: Path) -> None:
    library = tmp_path / "gaits"
    library.mkdir()
    (library / "zigzag.yaml").write_text(
        "format: 1\nname: zigzag\nperiod: 2\nkeyframes: [[0, 0, 0], [1, 0.5, 0.5]]\n")
    ros_env["RRROBOT_GAIT_PATH"] = str(library)  # the processes' environment, teleop's too
    processes.start("sim", "rrrobot_sim.simulator_node")
    processes.start("gait", "rrrobot_gaits.gait_node", "-p", "gait:=hold")
    gaits: list[str] = []
    targets: list[JointStateMsg] = []
    client.node.create_subscription(msg_type(names.GAIT), names.GAIT,
                                    lambda raw: gaits.append(StringMsg.decode(raw).data),
                                    topic_qos(names.GAIT), raw=True)
    client.node.create_subscription(msg_type(names.LEG_TARGETS), names.LEG_TARGETS,
                                    lambda raw: targets.append(JointStateMsg.decode(raw)),
                                    topic_qos(names.LEG_TARGETS), raw=True)
    twists: list[TwistStampedMsg] = []
    client.node.create_subscription(msg_type(names.CMD_VEL), names.CMD_VEL,
                                    lambda raw: twists.append(TwistStampedMsg.decode(raw)),
                                    topic_qos(names.CMD_VEL), raw=True)
    main_fd, child_fd = pty.openpty()
    teleop = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "teleop"], stdin=child_fd,
                              stdout=child_fd, stderr=child_fd, env=ros_env, close_fds=True)
    os.close(child_fd)
    try:
        screen = read_until(main_fd, "Ctrl-C: quit")
        assert "yaw_bracket" in screen and "manual" in screen
        client.spin_until(lambda: client.node.count_publishers(names.GAIT) >= 1)
        client.spin_for(0.5)
        os.write(main_fd, b"4")
        read_until(main_fd, "gait: gait2")
        client.spin_until(lambda: "gait2" in gaits)
        os.write(main_fd, b"G")  # the library's last gait by name
        read_until(main_fd, "gait: zigzag")
        client.spin_until(lambda: "zigzag" in gaits)
        # The controller took the library gait: its gait parameter follows the topic, as for
        # a built-in; a name neither built in nor in the library is refused, naming both kinds.
        client.spin_until(lambda: _gait_parameter(client) == "zigzag")
        refused = _set_gait_parameter(client, "moonwalk")
        assert not refused.successful and "gait3" in refused.reason and "zigzag" in refused.reason
        os.write(main_fd, b"J")  # teleop_twist_keyboard's strafe left, repeated while in force
        read_until(main_fd, "cmd_vel: linear (+0.00, +0.50)")
        client.spin_until(lambda: len(twists) >= 3)
        assert {t.twist.linear for t in twists} == {(0.0, 0.5, 0.0)}
        os.write(main_fd, b"k")
        read_until(main_fd, "cmd_vel: linear (+0.00, +0.00)")
        client.spin_until(lambda: twists[-1].twist.linear == (0.0, 0.0, 0.0))
        os.write(main_fd, b"p")
        read_until(main_fd, "gait: manual")
        os.write(main_fd, b"q")
        read_until(main_fd, "leg targets:")
        client.spin_until(lambda: targets)
        os.write(main_fd, b"+")
        read_until(main_fd, "gait3: amplitude")
        os.write(main_fd, b"?")
        read_until(main_fd, "RRRobot teleop -- keys")
        os.write(main_fd, b"x")
        read_until(main_fd, "left the robot holding")
        assert teleop.wait(timeout=10) == 0
        client.spin_until(lambda: gaits and gaits[-1] == "hold")
    finally:
        if teleop.poll() is None:
            teleop.kill()
        os.close(main_fd)


def test_teleop_refuses_without_a_terminal(ros_env: dict[str, str]) -> None:
    out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "teleop"], stdin=subprocess.DEVNULL,
                         capture_output=True, text=True, env=ros_env, timeout=60, check=False)
    assert out.returncode == 2 and "needs a terminal" in out.stderr
