"""Regression tests for the interface faults a ROS user hit (issue 8, second part, and
`play --loop` from the first): each failed on the code before its fix. The nodes run as
processes on DDS; the client stands in for ros2cli (``ros2 topic pub``, ``ros2 param
list/get/set/describe/dump``)."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import JointStateMsg, StringMsg
from rrrobot_msgs_py.parameters import NODES
from rrrobot_msgs_py.qos import LATCHED, QosSpec

from .conftest import Client, Processes
from .test_ros_stack import GAIT, ODOM, SIM, subscribe

MODULES = {"simulator": SIM, "gait_controller": GAIT, "odometry": ODOM}


def _get(client: Client, node: str, *parameters: str) -> list[Any]:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    reply = client.call(GetParameters, f"/{node}/get_parameters",
                        GetParameters.Request(names=list(parameters)))
    return [parameter_value_to_python(v) for v in reply.values]


def _set(client: Client, node: str, name: str, value: Any) -> Any:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    reply = client.call(SetParameters, f"/{node}/set_parameters", SetParameters.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg()]))
    return reply.results[0]


@pytest.mark.ros
def test_gait_topic_takes_plain_and_latched_publishers_and_the_parameter_follows(
        processes: Processes, client: Client) -> None:
    """`ros2 topic pub /gait std_msgs/msg/String "{data: gait2}"` hung: the only reader was
    transient-local, which a plain (volatile) writer does not match. A latched sample
    published before the controller started still selects its gait, a live latched sample
    selects it once, and the `gait` parameter says which gait runs."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from rrrobot_msgs_py.ros import msg_type, qos_profile

    latched = client.node.create_publisher(msg_type(names.GAIT), names.GAIT, qos_profile(LATCHED))
    latched.publish(StringMsg("gait1").encode())  # before the controller exists
    gait = processes.start("gait", GAIT, "-p", "gait:=gait3")
    client.spin_until(lambda: _get(client, "gait_controller", "gait") == ["gait1"])
    # What `ros2 topic pub` offers: reliable, volatile, depth 10.
    plain = client.node.create_publisher(msg_type(names.GAIT), names.GAIT, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
    assert qos_profile(QosSpec(depth=10)).durability == DurabilityPolicy.VOLATILE
    client.spin_until(lambda: plain.get_subscription_count() >= 1)
    plain.publish(StringMsg("gait2").encode())
    client.spin_until(lambda: _get(client, "gait_controller", "gait") == ["gait2"])
    latched.publish(StringMsg("gait1_prime").encode())
    client.spin_until(lambda: _get(client, "gait_controller", "gait") == ["gait1_prime"])
    client.spin_for(0.3)  # the second reader's copy, had it restarted the gait, is logged by now
    plain.publish(StringMsg("gait2_prime").encode())  # both readers still deliver
    client.spin_until(lambda: _get(client, "gait_controller", "gait") == ["gait2_prime"])
    log = processes.log("gait")
    assert log.count("gait gait1_prime from legs") == 1, log
    assert "incompatible QoS" not in log
    assert gait.poll() is None


@pytest.mark.ros
def test_every_parameter_has_a_typed_value(processes: Processes, client: Client) -> None:
    """`ros2 param dump /simulator` printed an empty mapping and `ros2 param get /simulator
    initial_leg_angles` said "not set" (an unset parameter empties the whole get_parameters
    answer). As ros2cli does it: list, get, describe every parameter of every node."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, ListParameters

    for node, module in MODULES.items():
        processes.start(node, module)
    for node, table in NODES.items():
        listed = client.call(ListParameters, f"/{node}/list_parameters",
                             ListParameters.Request()).result.names
        assert set(table) | {"use_sim_time"} <= set(listed)
        values = dict(zip(listed, _get(client, node, *listed), strict=True))
        assert all(v is not None for v in values.values()), values  # none "not set"
        described = client.call(DescribeParameters, f"/{node}/describe_parameters",
                                DescribeParameters.Request(names=list(listed))).descriptors
        for descriptor in described:
            assert descriptor.type != ParameterType.PARAMETER_NOT_SET, descriptor.name
        assert values["use_sim_time"] is (node != "simulator"), node
        for name, spec in table.items():
            expected = spec.default
            assert values[name] == pytest.approx(expected) if spec.kind != "str" else values[name] == expected
    by_name = {d.name: d for d in client.call(DescribeParameters, "/simulator/describe_parameters",
                                              DescribeParameters.Request(names=["initial_leg_angles"])).descriptors}
    assert by_name["initial_leg_angles"].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert _set(client, "simulator", "initial_leg_angles", [0.1, 0.2]).successful
    assert _get(client, "simulator", "initial_leg_angles") == [[0.1, 0.2]]


@pytest.mark.ros
def test_use_sim_time_is_fixed(processes: Processes, client: Client, ros_env: dict[str, str]) -> None:
    """A use_sim_time change was accepted and had no effect (the nodes take time from the
    simulator's stamps), and `-p use_sim_time:=false` was silently overridden on the
    controller and the odometry: now refused with the reason, at start-up in one line."""
    out = subprocess.run([sys.executable, "-m", ODOM, "--ros-args", "-p", "use_sim_time:=false"], env=ros_env,
                         capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "odometry: use_sim_time is fixed: true on every node of this stack but the simulator, which "
        "publishes /clock and paces itself by the wall clock; got use_sim_time:=False"]
    processes.start("sim", SIM, "-p", "lockstep:=false", "-p", "use_sim_time:=false")
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    client.spin_until(lambda: states and states[-1].stamp_ns >= 200_000_000)
    result = _set(client, "simulator", "use_sim_time", True)
    assert not result.successful and "use_sim_time is fixed" in result.reason
    assert _get(client, "simulator", "use_sim_time") == [False]


EXECUTABLES = [("rrrobot_sim", "simulator", SIM), ("rrrobot_gaits", "gait_controller", GAIT),
               ("rrrobot_estimator", "odometry", ODOM),
               ("rrrobot_gaits", "teleop_keyboard", "rrrobot_gaits.teleop")]


@pytest.mark.parametrize(("package", "executable", "module"), EXECUTABLES)
def test_every_executable_prints_its_help(package: str, executable: str, module: str,
                                          ros_env: dict[str, str]) -> None:
    """`--help` started the node (teleop refused it for want of a terminal)."""
    import importlib

    out = subprocess.run([sys.executable, "-m", module, "--help"], env=ros_env, capture_output=True,
                         text=True, timeout=60, stdin=subprocess.DEVNULL, check=False)
    assert out.returncode == 0, out.stderr
    doc = (importlib.import_module(module).__doc__ or "").strip()
    assert out.stdout.startswith(doc.splitlines()[0])
    assert f"Usage: ros2 run {package} {executable} [--ros-args" in out.stdout
    table = NODES.get(executable, {})
    for name, spec in table.items():
        assert f"  {name} (default {spec.default!r}): {spec.describe()}" in out.stdout
    assert f"use_sim_time (default {executable != 'simulator'})" in out.stdout
    if executable == "teleop_keyboard":
        assert "1 yaw_bracket" in out.stdout


@pytest.mark.ros
def test_zero_torque_on_shutdown_is_acknowledged(processes: Processes, client: Client) -> None:
    """The zero command on the way out was published and the node torn down at once, with
    nothing to say whether it reached the simulator."""
    import signal

    from rrrobot_msgs_py import conversions

    from .test_ros_stack import publisher

    gait = processes.start("gait", GAIT, "-p", "gait:=gait1")
    commands: list[JointStateMsg] = []
    subscribe(client, names.JOINT_COMMANDS, JointStateMsg.decode, commands)
    states = publisher(client, names.JOINT_STATES)
    client.spin_until(lambda: states.get_subscription_count() >= 1
                      and client.node.count_publishers(names.JOINT_COMMANDS) >= 1)
    state = conversions.joint_state(5_000_000, "roll_yaw", (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                                    0.0, 0.0, 0.0, 0.0).encode()
    client.spin_until(lambda: states.publish(state) or commands, timeout=20)
    gait.send_signal(signal.SIGINT)
    client.spin_until(lambda: gait.poll() is not None)
    assert gait.returncode == 0
    client.spin_for(0.1)
    assert commands[-1].effort == (0.0, 0.0) and commands[-1].stamp_ns == 5_000_000
    # Acknowledged, or (on a loaded machine) said not to be once the bounded wait ran out.
    log = processes.log("gait")
    assert "zero torque command acknowledged" in log or "zero torque command not acknowledged within" in log


@pytest.mark.ros
def test_play_loop_keeps_time_increasing(ros_env: dict[str, str], tmp_path: Path, client: Client) -> None:
    """`rrrobot play --loop` sent each loop's /clock and header stamps as recorded, so time
    jumped back at every loop. Loop k now moves them by k (span + step): 0, 5, ..., 45 ms,
    then 50 ms on."""
    import signal

    from rrrobot_bags import BagWriter
    from rrrobot_msgs_py import conversions
    from rrrobot_msgs_py.messages import ClockMsg
    from rrrobot_msgs_py.qos import TOPIC_QOS

    bag = tmp_path / "short.mcap"
    with BagWriter(bag) as writer:
        writer.add_topic(names.CLOCK, "rosgraph_msgs/msg/Clock", TOPIC_QOS[names.CLOCK])
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState", TOPIC_QOS[names.JOINT_STATES])
        for k in range(10):
            t = k * 5_000_000
            writer.write(names.CLOCK, t, ClockMsg(t).encode())
            writer.write("/joint_states", t, conversions.joint_state(
                t, "roll_yaw", (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.0, 0.0, 0.0).encode())
    states: list[JointStateMsg] = []
    clock: list[ClockMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    subscribe(client, names.CLOCK, ClockMsg.decode, clock)
    player = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "play", str(bag), "--loop",
                               "--wait", "10", "-q"], env=ros_env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    try:
        client.spin_until(lambda: len(states) >= 35 and len(clock) >= 35, timeout=60)
    finally:
        player.send_signal(signal.SIGINT)
        player.communicate(timeout=30)
    # The first loop may start before the client matched; from the first sample heard on,
    # every stamp is one step after the one before.
    for stamps in ([s.stamp_ns for s in states], [c.stamp_ns for c in clock]):
        assert all(b - a == 5_000_000 for a, b in itertools.pairwise(stamps)), stamps
        assert stamps[-1] >= 100_000_000  # the third loop
