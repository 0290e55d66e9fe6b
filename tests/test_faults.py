"""Regression tests for the defects found driving the stack as a ROS user would: each one
failed on the code before its fix (crashes, stalls, silent deadlocks, overshooting bags,
nodes outliving a killed launcher)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rrrobot_bags import BagReader
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.messages import DiagnosticStatusMsg, JointStateMsg, OdometryMsg

from .conftest import Client, Processes, children, running
from .test_ros_stack import GAIT, ODOM, SIM, command, diagnostics, publisher, run_cli, subscribe

pytestmark = pytest.mark.ros


def test_diagnostics_report_warnings_and_errors_from_one_place(client: Client) -> None:
    """The simulator died on its second diagnostic: rclpy forbids one logging call site to
    change severity, and Diagnostics.report logged WARN and ERROR from one line."""
    from rrrobot_msgs_py.ros import Diagnostics

    diag = Diagnostics(client.node, "test", min_interval=0.0)
    diag.report(DiagnosticStatusMsg.WARN, "watchdog", "a warning", 0)
    diag.report(DiagnosticStatusMsg.ERROR, "divergence", "an error", 0)
    diag.report(DiagnosticStatusMsg.WARN, "watchdog", "a warning again", 0)
    assert diag.counts == {"watchdog": 2, "divergence": 1}


def test_integer_parameters_are_accepted_for_doubles(processes: Processes, client: Client,
                                                     tmp_path: Path) -> None:
    """`ros2 run ... gait_controller --ros-args -p kp:=3` crashed (an integer for a double),
    and so did a params file with `control_rate: 10`."""
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.parameter import Parameter

    params = tmp_path / "gait.yaml"
    params.write_text("/**:\n  ros__parameters:\n    control_rate: 10\n    phase: [0, 2]\n")
    gait = processes.start("gait", GAIT, "-p", "kp:=3", "--params-file", str(params))
    reply = client.call(GetParameters, "/gait_controller/get_parameters",
                        GetParameters.Request(names=["kp", "control_rate", "phase"]))
    values = [Parameter.from_parameter_msg(_named(n, v)).value
              for n, v in zip(("kp", "control_rate", "phase"), reply.values, strict=True)]
    assert values[0] == 3.0 and isinstance(values[0], float)
    assert values[1] == 10.0 and list(values[2]) == [0.0, 2.0]
    # At run time too: `ros2 param set /gait_controller kd 1` sends an integer.
    reply = client.call(SetParameters, "/gait_controller/set_parameters", SetParameters.Request(
        parameters=[Parameter("kd", Parameter.Type.INTEGER, 1).to_parameter_msg()]))
    assert reply.results[0].successful, reply.results[0].reason
    reply = client.call(SetParameters, "/gait_controller/set_parameters", SetParameters.Request(
        parameters=[Parameter("kd", Parameter.Type.STRING, "stiff").to_parameter_msg()]))
    assert not reply.results[0].successful and "type" in reply.results[0].reason.lower()
    assert gait.poll() is None


def _named(name: str, value: object) -> object:
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value)


@pytest.mark.parametrize(("node", "assignment", "line"), [
    (GAIT, "kp:=stiff", "gait_controller: kp must be a number, got 'stiff'"),
    (GAIT, "kp:=-1.0", "gait_controller: kp=-1.0 is below its minimum 0.0 N m/rad"),
    (GAIT, "gait:=moonwalk", "gait_controller: unknown gait 'moonwalk'; valid gaits: yaw_bracket"),
    (SIM, "publish_rate:=0.0", "simulator: publish_rate=0.0 is below its minimum 1.0 Hz"),
])
def test_a_bad_parameter_is_one_line_at_start_up(ros_env: dict[str, str], node: str, assignment: str,
                                                 line: str) -> None:
    out = subprocess.run([sys.executable, "-m", node, "--ros-args", "-p", assignment], env=ros_env,
                         capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(line), out.stderr


def test_node_help_is_printed_not_ignored(ros_env: dict[str, str]) -> None:
    out = subprocess.run([sys.executable, "-m", SIM, "--help"], env=ros_env, capture_output=True,
                         text=True, timeout=60, check=False)
    assert out.returncode == 0
    assert "max_leg_speed" in out.stdout and "rad/s" in out.stdout


def test_lockstep_with_a_slower_controller_does_not_stall(processes: Processes, client: Client) -> None:
    """A controller with control_rate below publish_rate stalled lockstep at t = 5 ms."""
    processes.start("sim", SIM)
    # Not told that the simulator is in lockstep, it learns so from the first resend.
    processes.start("gait", GAIT, "-p", "control_rate:=100.0", "-p", "gait:=gait1", "-p", "lockstep:=false")
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    client.spin_until(lambda: states and states[-1].stamp_ns >= 1_000_000_000, timeout=60)


def test_a_stalled_lockstep_reports_itself(processes: Processes, client: Client) -> None:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    seen = diagnostics(client)
    processes.start("sim", SIM)  # lockstep, and nobody answers
    client.spin_until(lambda: any("lockstep stalled" in d for d in seen), timeout=15)
    reply = client.call(SetParameters, "/simulator/set_parameters", SetParameters.Request(
        parameters=[Parameter("lockstep", Parameter.Type.BOOL, False).to_parameter_msg()]))
    assert not reply.results[0].successful and "read-only" in reply.results[0].reason


def test_time_going_back_restarts_the_controller_and_odometry_once(processes: Processes,
                                                                   client: Client) -> None:
    """A restarted simulator or a replayed bag left the controller silent until time passed
    its old maximum and the odometry warning every second."""
    processes.start("gait", GAIT, "-p", "gait:=gait1")
    processes.start("odom", ODOM)
    commands: list[JointStateMsg] = []
    odom: list[OdometryMsg] = []
    subscribe(client, names.JOINT_COMMANDS, JointStateMsg.decode, commands)
    subscribe(client, names.ODOM, OdometryMsg.decode, odom)
    seen = diagnostics(client)
    states, imu = publisher(client, names.JOINT_STATES), publisher(client, names.IMU)
    client.spin_until(lambda: client.node.count_subscribers(names.JOINT_STATES) >= 1
                      and client.node.count_subscribers(names.IMU) >= 1)
    client.spin_for(0.3)

    def run(start_ns: int, count: int) -> None:
        for k in range(count):
            t = start_ns + k * 5_000_000
            states.publish(conversions.joint_state(t, "roll_yaw", (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                                                   0.0, 0.0, 0.0, 0.0).encode())
            imu.publish(conversions.imu(t, 0.01 * k, 0.0, (0.5, 0.0, 0.0)).encode())
            client.spin_for(0.004)

    run(10_000_000_000, 40)
    client.spin_until(lambda: commands and commands[-1].stamp_ns >= 10_195_000_000)
    run(0, 40)  # the clock starts again from zero
    client.spin_until(lambda: commands[-1].stamp_ns == 195_000_000 and odom[-1].stamp_ns == 195_000_000)
    client.spin_for(1.5)
    jumps = [d for d in seen if "time went back" in d]
    assert len(jumps) == 2, jumps  # once by each node, not every second
    # Integrated afresh: Y = -r roll_rate t over the second run alone (not twice that).
    assert odom[-1].position[1] == pytest.approx(-0.2 * 0.5 * 0.195, rel=1e-9)


def test_monitor_survives_a_malformed_command_while_recording(ros_env: dict[str, str], tmp_path: Path,
                                                              client: Client) -> None:
    """One joint_commands without leg2_joint under `launch --record` aborted the launcher."""
    bad = publisher(client, names.JOINT_COMMANDS)
    launch = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "launch", "--gait", "gait1",
                               "--duration", "4", "--record", "run.mcap", "-q"], cwd=tmp_path, env=ros_env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while launch.poll() is None and time.monotonic() < deadline:
            bad.publish(command(0, (0.1,), ("leg1_joint",)))
            client.spin_for(0.1)
        out, err = launch.communicate(timeout=60)
    finally:
        if launch.poll() is None:
            launch.kill()
    assert launch.returncode == 0, out + err
    assert "Traceback" not in err
    assert "net_roll_rad" in out


@pytest.mark.slow
def test_a_duration_run_records_exactly_that_span(ros_env: dict[str, str], tmp_path: Path) -> None:
    """`launch --duration 3 --record` gave 606 and 706 joint_states in two runs."""
    data = []
    for name in ("a", "b"):
        out = run_cli(ros_env, tmp_path, "launch", "--gait", "gait2", "--duration", "3", "--record",
                      f"{name}.mcap", "-q")
        assert out.returncode == 0, out.stdout + out.stderr
        reader = BagReader(tmp_path / f"{name}.mcap")
        by_topic = {topic: [m.data for m in reader.messages([topic])]
                    for topic in reader.info.topics if topic != names.DIAGNOSTICS}
        assert len(by_topic["/joint_states"]) == 601
        assert max(m.log_time_ns for m in reader.messages()) <= 3_000_000_000
        data.append(by_topic)
    assert data[0] == data[1]


def test_killing_the_launcher_takes_every_node_with_it(ros_env: dict[str, str], tmp_path: Path,
                                                       client: Client) -> None:
    """`kill -KILL` of the launcher's process group left the three nodes running (composed, the
    nodes are the launcher's own process: only ``--processes`` has any to leave behind)."""
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    launch = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "launch", "--processes",
                               "--gait", "gait3", "-q"], cwd=tmp_path, env=ros_env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        client.spin_until(lambda: states and states[-1].stamp_ns > 500_000_000, timeout=60)
        nodes = children(launch.pid)
        assert len(nodes) == 4  # simulator, gait controller, odometry, robot markers
        os.killpg(launch.pid, signal.SIGKILL)
        launch.wait(timeout=10)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and any(running(p) for p in nodes):
            time.sleep(0.05)
        alive = [p for p in nodes if running(p)]
    finally:
        if launch.poll() is None:
            launch.kill()
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, "node processes outlived the launcher by more than a second"
