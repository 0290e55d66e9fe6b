"""The ROS 2 stack from outside: node processes on DDS, observed and poked by a client."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from rrrobot_bags import BagReader
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import (
    DiagnosticArrayMsg,
    ImuMsg,
    JointStateMsg,
    OdometryMsg,
    StringMsg,
)
from rrrobot_msgs_py.ros import msg_type, topic_qos

from .conftest import Client, Processes, children, running

pytestmark = pytest.mark.ros

SIM = "rrrobot_sim.simulator_node"
GAIT = "rrrobot_gaits.gait_node"
ODOM = "rrrobot_estimator.odometry_node"


def subscribe(client: Client, topic: str, decode, into: list) -> None:  # type: ignore[no-untyped-def]
    client.node.create_subscription(msg_type(topic), topic, lambda raw: into.append(decode(raw)),
                                    topic_qos(topic), raw=True)


def publisher(client: Client, topic: str):  # type: ignore[no-untyped-def]
    return client.node.create_publisher(msg_type(topic), topic, topic_qos(topic))


def diagnostics(client: Client) -> list[str]:
    seen: list[str] = []
    subscribe(client, names.DIAGNOSTICS,
              lambda raw: " | ".join(f"{s.name}: {s.message}" for s in DiagnosticArrayMsg.decode(raw).status),
              seen)
    return seen


def command(stamp_ns: int, efforts: tuple[float, ...], joints=names.LEG_JOINTS) -> bytes:  # type: ignore[no-untyped-def]
    return JointStateMsg(stamp_ns, tuple(joints), effort=efforts).encode()


def run_cli(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


def states_until(path: Path, end_ns: int) -> dict[str, list[bytes]]:
    reader = BagReader(path)
    out: dict[str, list[bytes]] = {}
    for topic in (names.JOINT_STATES, names.JOINT_COMMANDS, names.GAIT_REFERENCE, names.IMU):
        resolved = names.resolve(topic)
        out[topic] = [m.data for m in reader.messages([resolved]) if m.log_time_ns <= end_ns]
    out["odom"] = [m.data for m in reader.messages([names.resolve(names.ODOM)]) if m.log_time_ns <= end_ns]
    return out


@pytest.mark.slow
def test_launch_is_deterministic_and_equals_simulate(ros_env: dict[str, str], tmp_path: Path) -> None:
    """Lockstep over DDS gives the same state sequence twice, and the same as rrrobot simulate."""
    common = ["--gait", "gait1", "--cycles", "1", "-p", "kp:=2.5"]
    for name in ("a", "b"):
        out = run_cli(ros_env, tmp_path, "launch", *common, "--duration", "3", "--record", f"{name}.mcap",
                      "-q")
        assert out.returncode == 0, out.stdout + out.stderr
        assert "net_roll_rad" in out.stdout
    out = run_cli(ros_env, tmp_path, "simulate", *common, "--duration", "3", "-o", "offline.mcap", "-q")
    assert out.returncode == 0, out.stderr
    end = 3_000_000_000
    a, b, offline = (states_until(tmp_path / f, end) for f in ("a.mcap", "b.mcap", "offline.mcap"))
    assert len(a[names.JOINT_STATES]) == 601  # 0 .. 3 s at 200 Hz: nothing lost
    for topic in (names.JOINT_STATES, names.JOINT_COMMANDS, names.GAIT_REFERENCE, names.IMU):
        assert a[topic] == b[topic], f"{topic} differs between two lockstep runs"
        assert a[topic] == offline[topic], f"{topic} differs from rrrobot simulate"
    # Odometry: the node recovers roll and yaw from the IMU quaternion, so the last bits differ.
    live = [OdometryMsg.decode(d) for d in a["odom"]]
    off = [OdometryMsg.decode(d) for d in offline["odom"]]
    assert len(live) == len(off)
    assert max(abs(p.position[1] - q.position[1]) for p, q in zip(live, off, strict=True)) < 1e-12
    # Message contents: names, frames, stamps.
    states = [JointStateMsg.decode(d) for d in a[names.JOINT_STATES]]
    assert states[0].name == ("leg1_joint", "leg2_joint", "body_roll_joint", "body_yaw_joint")
    stamps = [s.stamp_ns for s in states]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    commands = [JointStateMsg.decode(d) for d in a[names.JOINT_COMMANDS]]
    assert [c.stamp_ns for c in commands] == stamps  # each command answers the state of its stamp
    clock = [m.log_time_ns for m in BagReader(tmp_path / "a.mcap").messages([names.CLOCK])
             if m.log_time_ns <= end]
    assert clock == stamps  # /clock ticks with every state: it is what drives the nodes on sim time
    odom_stamps = [o.stamp_ns for o in live]
    assert odom_stamps == stamps  # the odometry node stamps odom with the sim time of its input
    imu = ImuMsg.decode(a[names.IMU][0])
    assert imu.frame_id == "base_link" and imu.linear_acceleration_covariance[0] == -1.0
    assert live[0].frame_id == "odom" and live[0].child_frame_id == "base_link"
    assert any(v > 0 for v in live[-1].pose_covariance)


def test_simulator_rejects_bad_commands_and_keeps_running(processes: Processes, client: Client) -> None:
    processes.start("sim", SIM)
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    seen = diagnostics(client)
    commands = publisher(client, names.JOINT_COMMANDS)
    client.spin_until(lambda: states)  # the initial state, resent until answered
    assert states[0].stamp_ns == 0
    for bad in (command(0, (math.nan, 0.0)), command(0, (0.1,)),
                command(0, (0.1, 0.1), ("leg1_joint", "tail_joint")), b"\x00\x01\x00\x00\x05"):
        commands.publish(bad)
    client.spin_until(lambda: len([d for d in seen if "rejected command" in d]) >= 1)
    client.spin_for(0.3)
    assert all(s.stamp_ns == 0 for s in states)  # nothing was integrated
    commands.publish(command(0, (0.01, -0.01)))
    client.spin_until(lambda: any(s.stamp_ns == 5_000_000 for s in states))
    assert processes.started[0][1].poll() is None
    text = " ".join(seen)
    assert "non-finite" in text or "unknown joints" in text


def test_pause_and_reset_services(processes: Processes, client: Client) -> None:
    from std_srvs.srv import SetBool, Trigger

    processes.start("sim", SIM, "-p", "lockstep:=false", "-p", "initial_leg_angles:=[0.5, 0.0]")
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    commands = publisher(client, names.JOINT_COMMANDS)
    client.spin_until(lambda: len(states) > 20)
    assert client.call(SetBool, "/simulator/pause", SetBool.Request(data=True)).success
    client.spin_for(0.2)
    count = len(states)
    client.spin_for(0.5)
    assert len(states) <= count + 1  # time stopped
    assert client.call(SetBool, "/simulator/pause", SetBool.Request(data=False)).success
    for _ in range(20):
        commands.publish(command(states[-1].stamp_ns, (0.05, 0.0)))
        client.spin_for(0.02)
    moved = states[-1].position[0]
    assert abs(moved - 0.5) > 1e-4
    before = states[-1].stamp_ns
    reply = client.call(Trigger, "/simulator/reset", Trigger.Request())
    assert reply.success and "time continues" in reply.message
    client.spin_until(lambda: any(s.stamp_ns > before and abs(s.position[0] - 0.5) < 1e-6
                                  and s.velocity[0] == 0.0 for s in states))


def test_watchdog_zeroes_stale_commands(processes: Processes, client: Client) -> None:
    processes.start("sim", SIM, "-p", "lockstep:=false", "-p", "command_timeout:=0.05")
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    seen = diagnostics(client)
    commands = publisher(client, names.JOINT_COMMANDS)
    client.spin_until(lambda: states)
    for _ in range(10):
        commands.publish(command(states[-1].stamp_ns, (0.2, 0.2)))
        client.spin_for(0.02)
    assert any(s.effort[0] == pytest.approx(0.2) for s in states)
    client.spin_until(lambda: any("command watchdog" in d for d in seen), timeout=10)
    client.spin_for(0.1)
    assert states[-1].effort[:2] == (0.0, 0.0)


def test_gait_controller_switches_refuses_and_zeroes_on_exit(processes: Processes, client: Client) -> None:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    processes.start("sim", SIM)
    gait = processes.start("gait", GAIT, "-p", "gait:=hold")
    references: list[JointStateMsg] = []
    commands: list[JointStateMsg] = []
    subscribe(client, names.GAIT_REFERENCE, JointStateMsg.decode, references)
    subscribe(client, names.JOINT_COMMANDS, JointStateMsg.decode, commands)
    seen = diagnostics(client)
    client.spin_until(lambda: len(references) > 10)
    gait_topic = publisher(client, names.GAIT)
    gait_topic.publish(StringMsg("moonwalk").encode())
    client.spin_until(lambda: any("unknown gait 'moonwalk'" in d and "gait2_prime" in d for d in seen))
    gait_topic.publish(StringMsg("gait2").encode())
    # The joining move heads for Gait 2's start pose (pi/2, pi/2).
    client.spin_until(lambda: references[-1].position[0] > 1.0, timeout=30)
    reply = client.call(SetParameters, "/gait_controller/set_parameters", SetParameters.Request(
        parameters=[Parameter("kp", Parameter.Type.DOUBLE, -1.0).to_parameter_msg()]))
    assert not reply.results[0].successful and reply.results[0].reason
    reply = client.call(SetParameters, "/gait_controller/set_parameters", SetParameters.Request(
        parameters=[Parameter("gait", Parameter.Type.STRING, "warp").to_parameter_msg()]))
    assert not reply.results[0].successful and "yaw_bracket" in reply.results[0].reason
    reply = client.call(SetParameters, "/gait_controller/set_parameters", SetParameters.Request(
        parameters=[Parameter("kd", Parameter.Type.DOUBLE, 0.2).to_parameter_msg()]))
    assert reply.results[0].successful
    assert gait.poll() is None
    assert processes.stop(gait) == 0
    client.spin_until(lambda: commands[-1].effort == (0.0, 0.0))
    client.spin_for(0.3)
    assert commands[-1].effort == (0.0, 0.0)  # the goodbye command is the last one


def test_odometry_node_and_reset(processes: Processes, client: Client) -> None:
    from std_srvs.srv import Trigger

    processes.start("odom", ODOM)
    odom: list[OdometryMsg] = []
    subscribe(client, names.ODOM, OdometryMsg.decode, odom)
    imu = publisher(client, names.IMU)
    from rrrobot_msgs_py import conversions

    client.spin_until(lambda: client.node.count_subscribers(names.IMU) >= 1)
    client.spin_for(0.3)
    for k in range(101):  # roll at 0.5 rad/s for 0.5 s at yaw 0: Y = -r * 0.25
        imu.publish(conversions.imu(k * 5_000_000, 0.5 * k * 0.005, 0.0, (0.5, 0.0, 0.0)).encode())
        client.spin_for(0.005)
    client.spin_until(lambda: odom and odom[-1].stamp_ns == 500_000_000)
    assert odom[-1].position[1] == pytest.approx(-0.2 * 0.25, rel=1e-9)
    assert client.call(Trigger, "/odometry/reset", Trigger.Request()).success
    # After the reset the pose starts again from the origin: the next sample only sets the
    # attitude, the one after it integrates one step from there.
    for k in (101, 102):
        imu.publish(conversions.imu(k * 5_000_000, 0.5 * k * 0.005, 0.0, (0.5, 0.0, 0.0)).encode())
    client.spin_until(lambda: odom[-1].stamp_ns == 510_000_000)
    assert odom[-2].stamp_ns == 505_000_000 and odom[-2].position[:2] == (0.0, 0.0)
    assert odom[-1].position[1] == pytest.approx(-0.2 * 0.5 * 0.005, rel=1e-9)


def test_launch_in_a_namespace(ros_env: dict[str, str], tmp_path: Path) -> None:
    out = run_cli(ros_env, tmp_path, "launch", "--namespace", "robot2", "--gait", "gait1", "--duration", "1",
                  "--record", "ns.mcap", "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    topics = BagReader(tmp_path / "ns.mcap").info.topics
    assert topics["/robot2/joint_states"].count == topics["/robot2/joint_commands"].count >= 201
    assert topics["/clock"].count >= 201  # the clock stays global


@pytest.mark.parametrize("mode", [[], ["--processes"]], ids=["composed", "processes"])
def test_launch_ctrl_c_stops_everything_cleanly(ros_env: dict[str, str], tmp_path: Path,
                                                client: Client, mode: list[str]) -> None:
    import signal

    logs = tmp_path / "logs"
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    process = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "launch", *mode, "--gait",
                                "gait3", "--log-dir", str(logs), "-q"], cwd=tmp_path, env=ros_env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    client.spin_until(lambda: states and states[-1].stamp_ns > 1_000_000_000, timeout=60)  # running
    nodes = children(process.pid)
    # simulator, gait controller, odometry, robot markers: their own processes, or the launcher's
    assert len(nodes) == (4 if mode else 0)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 0, out + err
    assert "stopped: interrupted" in out and "net_roll_rad" in out
    assert "Traceback" not in out + err
    for log in logs.iterdir():
        assert "Traceback" not in log.read_text(), log.name
    assert not [pid for pid in nodes if running(pid)], "node processes left running"


def test_launch_realtime_reports_its_loop(ros_env: dict[str, str], tmp_path: Path) -> None:
    out = run_cli(ros_env, tmp_path, "launch", "--realtime", "--gait", "gait1", "--duration", "2", "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    summary = dict(line.split(None, 1) for line in out.stdout.splitlines()[2:] if line.startswith("  "))
    for key in ("period_jitter_p99_ms", "period_jitter_max_ms", "watchdog_trips", "dropped_commands"):
        assert float(summary[key]) >= 0.0
    # The loop ran at the wall clock's pace: 2 s of sim time, about as long as it took.
    assert 0.2 < float(summary["real_time_factor"]) < 1.5
    # How many watchdog trips a shared machine's stalls cause is a benchmark's figure
    # (benchmarks/soak.py), not a test's.
