"""Steering over DDS: cmd_vel and goal_pose reach the gait controller's steering, as any Twist
publisher and RViz's goal tool send them (the policy itself is tested in rrrobot_gaits)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import (
    DiagnosticArrayMsg,
    DiagnosticStatusMsg,
    PoseStampedMsg,
    TwistMsg,
    TwistStampedMsg,
)
from rrrobot_msgs_py.qos import TOPIC_QOS
from rrrobot_msgs_py.ros import message_class, qos_profile

from .conftest import Client, Processes
from .test_interface_faults import _get
from .test_ros_stack import GAIT, ODOM, SIM, publisher, subscribe

pytestmark = pytest.mark.ros

FORWARD_GAIT = """format: 1
name: test_forward
period: 2
keyframes: [[0, 0, 0], [1, 0.5, 0.5]]
performance: {velocity: [0.0002, 0.0], yaw_rate: 0.0, objective: translate 1 0}
"""


@pytest.mark.parametrize("stamped", [True, False], ids=["TwistStamped", "Twist"])
def test_cmd_vel_and_goal_pose_drive_the_steering(processes: Processes, client: Client,
                                                  ros_env: dict[str, str], tmp_path: Path,
                                                  stamped: bool) -> None:
    """A forward TwistStamped (a Twist with enable_stamped_cmd_vel false, as Nav2 sends it)
    starts the library's forward gait (the `gait` parameter says so), even stamped by the wall
    clock (said on /diagnostics: aged from its arrival instead); a goal in another frame
    is refused with the reason; a goal where the robot already is ends at once, reached, on
    /diagnostics."""
    library = tmp_path / "gaits"
    library.mkdir()
    (library / "test_forward.yaml").write_text(FORWARD_GAIT)
    ros_env["RRROBOT_GAIT_PATH"] = str(library)
    statuses: list[DiagnosticStatusMsg] = []
    subscribe(client, names.DIAGNOSTICS, lambda raw: DiagnosticArrayMsg.decode(raw).status, statuses)
    processes.start("sim", SIM)
    processes.start("odom", ODOM)
    processes.start("gait", GAIT, "-p", "gait:=hold", "-p", f"enable_stamped_cmd_vel:={str(stamped).lower()}")
    goal = publisher(client, names.GOAL_POSE)
    twist = TwistMsg((0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    if stamped:
        cmd_vel = publisher(client, names.CMD_VEL)
        # Stamped by the wall clock, as a publisher without use_sim_time does: aged from arrival.
        forward = TwistStampedMsg(time.time_ns(), names.BASE_FRAME, twist).encode()
    else:
        cmd_vel = client.node.create_publisher(message_class(names.CMD_VEL_UNSTAMPED_TYPE), names.CMD_VEL,
                                               qos_profile(TOPIC_QOS[names.CMD_VEL]))
        forward = twist.encode()
    client.spin_until(lambda: cmd_vel.get_subscription_count() >= 1 and goal.get_subscription_count() >= 1)

    def driven() -> bool:
        cmd_vel.publish(forward)
        client.spin_for(0.05)
        return _get(client, "gait_controller", "gait") == ["test_forward"]

    client.spin_until(driven)

    def said(predicate) -> bool:  # type: ignore[no-untyped-def]
        return any(predicate(s) for batch in statuses for s in batch)

    if stamped:
        client.spin_until(lambda: said(lambda s: s.name.endswith("cmd_vel clock")))
    goal.publish(PoseStampedMsg(0, "map", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)).encode())
    client.spin_until(lambda: said(lambda s: s.name.endswith("rejected goal_pose") and "map" in s.message))
    goal.publish(PoseStampedMsg(0, names.ODOM_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)).encode())
    client.spin_until(lambda: said(lambda s: s.name.endswith(": goal") and s.level == DiagnosticStatusMsg.OK
                                   and s.message.startswith("goal reached")), timeout=60.0)


@pytest.mark.slow
def test_launch_drives_to_a_goal_and_stops_there(ros_env: dict[str, str], tmp_path: Path) -> None:
    """`rrrobot launch --goal`: the whole stack over DDS, the odometry in the loop; it stops
    when the gait controller says the goal ended and reports the error by ground truth."""
    from .test_rolling_stack import run_cli

    out = run_cli(ros_env, tmp_path, "launch", "--model", "rolling", "--goal", "0", "0.003",
                  "-p", "roll_damping:=1.0", "-p", "pitch_damping:=1.0", "-p", "yaw_damping:=1.0",
                  "-p", "kp:=20.0", "-p", "kd:=0.4", "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    values = dict(line.split(maxsplit=1) for line in out.stdout.splitlines() if line.startswith("  "))
    assert values["goal_outcome"].startswith("goal reached")
    assert float(values["goal_error_m"]) <= 2e-3  # goal_tolerance
    assert float(values["sim_time_s"]) < 120.0  # it stopped at the goal, not at a limit
