"""``rrrobot view`` seen from a WebSocket client that speaks to it as the Foxglove app does."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from rrrobot_bags import BagReader
from rrrobot_bringup.view import LAYOUT
from rrrobot_msgs_py import names
from rrrobot_msgs_py.definitions import full_definition
from rrrobot_msgs_py.messages import JointStateMsg, MarkerArrayMsg, PoseStampedMsg, StringMsg
from rrrobot_msgs_py.ros import msg_type, topic_qos

from .conftest import Client, Processes
from .foxglove_client import PAUSE, PLAY, foxglove_client, view_server, wait_for_server

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "gait1_roll_yaw.mcap"
NS = 1_000_000_000


def quaternion_roll_yaw(q: tuple[float, float, float, float]) -> tuple[float, float]:
    x, y, z, w = q
    return (float(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))),
            float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


def hull_matches_state(frame: MarkerArrayMsg, state: JointStateMsg) -> None:
    hull = next(m for m in frame.markers if m.ns.endswith("hull"))
    position = state.by_name("position")
    assert hull.stamp_ns == state.stamp_ns
    roll, yaw = quaternion_roll_yaw(hull.orientation)
    assert roll == pytest.approx(position["body_roll_joint"], abs=1e-9)
    assert yaw == pytest.approx(position["body_yaw_joint"], abs=1e-9)


def test_bag_is_served_with_ros2_schemas_and_playback_control() -> None:
    reader = BagReader(BAG)
    states = [m for m in reader.messages(["/joint_states"])]
    with view_server([str(BAG)], dict(os.environ)) as (_, port), foxglove_client(port) as client:
        info = client.server_info
        assert {"playbackControl", "time"} <= set(info["capabilities"])
        assert info["dataEndTime"] == {"sec": 4, "nsec": 500_000_000}
        for topic, topic_info in reader.info.topics.items():
            channel = client.channels[topic]
            assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
            assert channel["schemaName"] == topic_info.type_name
            assert channel["schema"] == full_definition(topic_info.type_name)
        # The golden bag has no markers: the viewer draws them from the joint states.
        assert client.channels["/robot_markers"]["schemaName"] == "visualization_msgs/msg/MarkerArray"
        client.subscribe("/joint_states", "/robot_markers")

        # Paused at 2 s: the newest state up to then, byte for byte, and the robot drawn in it.
        seek = 2 * NS + 2_500_000
        client.playback_control(PAUSE, seek_ns=seek, request_id="seek")
        newest = max((m for m in states if m.log_time_ns <= seek), key=lambda m: m.log_time_ns)
        client.pump_until(lambda: any(m.data == newest.data for m in client.on("/joint_states")))
        received = next(m for m in client.on("/joint_states") if m.data == newest.data)
        assert received.log_time_ns == newest.log_time_ns
        newest_state = JointStateMsg.decode(newest.data)

        def frame_of_newest() -> MarkerArrayMsg | None:
            frames = [MarkerArrayMsg.decode(m.data) for m in client.on("/robot_markers")]
            return next((f for f in frames if f.markers[0].stamp_ns == newest_state.stamp_ns), None)

        hull_matches_state(client.pump_until(frame_of_newest), newest_state)
        assert client.pump_until(lambda: client.playback_states)

        # Playing at 4x from there: the bag's states in order, and the time moving with them.
        client.messages.clear()
        client.playback_control(PLAY, speed=4.0, request_id="play")
        client.pump_until(lambda: len(client.on("/joint_states")) >= 100)
        got = [m.data for m in client.on("/joint_states")]
        start = next(i for i, m in enumerate(states) if m.data == got[0])
        assert got == [m.data for m in states[start:start + len(got)]]
        assert states[start].log_time_ns >= seek - 5_000_000
        client.pump_until(lambda: client.times and client.times[-1] > seek)
        by_stamp = {JointStateMsg.decode(m.data).stamp_ns: JointStateMsg.decode(m.data) for m in states}
        for marker_msg in client.pump_until(lambda: client.on("/robot_markers")[-3:]):
            frame = MarkerArrayMsg.decode(marker_msg.data)
            hull_matches_state(frame, by_stamp[frame.markers[0].stamp_ns])


def test_layout_shows_the_stack() -> None:
    layout = json.loads(LAYOUT.read_text())
    text = json.dumps(layout)
    for needed in ("/robot_markers", "/gait", "/goal_pose", "/joint_states.position[0]",
                   "/gait_reference.position[0]", "/joint_commands.effort[0]", "@rpy",
                   "/ground_truth.pose.pose.position.x", "/odom.pose.pose.position.x"):
        assert needed in text, needed


def test_bad_bag_and_address_are_one_line_errors(tmp_path: Path) -> None:
    import subprocess
    import sys

    not_a_bag = tmp_path / "x.mcap"
    not_a_bag.write_text("hello")
    for args in ([str(not_a_bag)], [str(BAG), "--port", "70000"], [str(tmp_path / "missing.mcap")]):
        out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "view", *args],
                             capture_output=True, text=True, timeout=60, check=False)
        assert out.returncode == 2, out
        assert out.stderr.count("\n") == 1 and "rrrobot view: error:" in out.stderr
        assert "Traceback" not in out.stderr


SIM = "rrrobot_sim.simulator_node"
GAIT = "rrrobot_gaits.gait_node"
MARKERS = "rrrobot_bringup.marker_node"


@pytest.mark.ros
def test_live_stack_markers_and_gait_selector(processes: Processes, client: Client,
                                              ros_env: dict[str, str]) -> None:
    """The simulator and the gait controller in realtime, the marker node drawing the robot,
    the viewer bridging them; a client publishes a gait choice and a goal that reach DDS."""
    processes.start("simulator", SIM, "-p", "lockstep:=false")
    processes.start("gait_controller", GAIT, "-p", "gait:=gait1")
    processes.start("robot_markers", MARKERS)
    gaits: list[str] = []
    client.node.create_subscription(msg_type(names.GAIT), names.GAIT,
                                    lambda raw: gaits.append(StringMsg.decode(raw).data),
                                    topic_qos(names.GAIT), raw=True)
    goals: list[PoseStampedMsg] = []
    client.node.create_subscription(msg_type(names.GOAL_POSE), names.GOAL_POSE,
                                    lambda raw: goals.append(PoseStampedMsg.decode(raw)),
                                    topic_qos(names.GOAL_POSE), raw=True)
    with view_server([], ros_env) as (_, port), foxglove_client(port) as fox:
        assert {"clientPublish", "time"} <= set(fox.server_info["capabilities"])
        assert "cdr" in fox.server_info["supportedEncodings"]
        for topic, type_name in names.TOPIC_TYPES.items():
            channel = fox.channels[names.resolve(topic)]
            assert channel["schemaName"] == type_name and channel["encoding"] == "cdr"
        fox.subscribe("/joint_states", "/robot_markers")

        states: dict[int, JointStateMsg] = {}
        frames: list[MarkerArrayMsg] = []
        read = 0

        def rocking_frames_with_their_state() -> list[tuple[MarkerArrayMsg, JointStateMsg]] | None:
            """Three frames of a tilted body whose joint state the client also received (both
            streams are best effort, and a busy machine loses some samples)."""
            nonlocal read
            for message in fox.messages[read:]:
                if message.topic == "/joint_states":
                    state = JointStateMsg.decode(message.data)
                    states[state.stamp_ns] = state
                else:
                    frames.append(MarkerArrayMsg.decode(message.data))
            read = len(fox.messages)
            pairs = [(f, states[f.markers[0].stamp_ns]) for f in frames
                     if f.markers[0].stamp_ns in states
                     and abs(quaternion_roll_yaw(f.markers[0].orientation)[0]) > 1e-4]
            return pairs[:3] if len(pairs) >= 3 else None

        for frame, state in fox.pump_until(rocking_frames_with_their_state):
            hull_matches_state(frame, state)

        fox.advertise(7, "/joint_commands", "sensor_msgs/msg/JointState")
        fox.pump_until(lambda: any("/joint_commands" in s["message"] for s in fox.statuses))
        fox.advertise(8, "/gait", "std_msgs/msg/String")
        fox.publish(8, b"\x00\x01\x00")  # not a String: refused with a status
        fox.pump_until(lambda: any("dropped" in s["message"] for s in fox.statuses))
        fox.publish(8, StringMsg("gait2").encode())
        client.spin_until(lambda: "gait2" in gaits)
        # The simulator's ~/pause through the app's service call, CDR both ways.
        from rclpy.serialization import deserialize_message, serialize_message
        from std_srvs.srv import SetBool

        service = fox.services["/simulator/pause"]
        assert service["type"] == "std_srvs/srv/SetBool"
        fox.call_service("/simulator/pause", 1, bytes(serialize_message(SetBool.Request(data=True))))
        reply = deserialize_message(fox.pump_until(lambda: fox.service_responses.get(1)),
                                    SetBool.Response)
        assert reply.success
        paused_at = JointStateMsg.decode(fox.on("/joint_states")[-1].data).stamp_ns
        fox.call_service("/simulator/pause", 2, bytes(serialize_message(SetBool.Request(data=False))))
        assert deserialize_message(fox.pump_until(lambda: fox.service_responses.get(2)),
                                   SetBool.Response).success
        fox.pump_until(lambda: JointStateMsg.decode(fox.on("/joint_states")[-1].data).stamp_ns > paused_at)
        from std_srvs.srv import Trigger

        fox.call_service("/odometry/reset", 3, bytes(serialize_message(Trigger.Request())))
        assert "not available" in fox.pump_until(lambda: fox.service_failures.get(3))  # no such node
        fox.call_service("/simulator/pause", 4, b"\x00\x01")  # not a SetBool request
        assert "deserialize" in fox.pump_until(lambda: fox.service_failures.get(4))

        goal = PoseStampedMsg(0, "odom", (1.5, -0.5, 0.0), (0.0, 0.0, 0.6, 0.8))
        fox.advertise(9, "/goal_pose", "geometry_msgs/msg/PoseStamped")
        fox.publish(9, goal.encode())
        client.spin_until(lambda: goals)
    assert gaits == ["gait2"]
    assert goals == [goal]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.ros
@pytest.mark.slow
def test_launch_view_in_a_namespace_draws_and_records_markers(ros_env: dict[str, str],
                                                               tmp_path: Path) -> None:
    import subprocess
    import sys

    port = _free_port()
    launch = subprocess.Popen(
        [sys.executable, "-m", "rrrobot_bringup.cli", "launch", "--gait", "gait1", "--realtime",
         "--duration", "4", "--namespace", "robot2", "--view", str(port), "--record", "run.mcap", "-q"],
        cwd=tmp_path, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_server(port, lambda: launch.poll() is None)
        with foxglove_client(port) as fox:
            assert "/robot2/robot_markers" in fox.channels and "/robot2/joint_states" in fox.channels
            fox.subscribe("/robot2/robot_markers")
            fox.pump_until(lambda: len(fox.on("/robot2/robot_markers")) >= 2)
            for frame in fox.on("/robot2/robot_markers"):
                assert all(m.ns.startswith("robot2/") for m in MarkerArrayMsg.decode(frame.data).markers)
        output, _ = launch.communicate(timeout=60)
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.wait()
    assert launch.returncode == 0, output
    reader = BagReader(tmp_path / "run.mcap")
    states = {JointStateMsg.decode(m.data).stamp_ns: JointStateMsg.decode(m.data)
              for m in reader.messages(["/robot2/joint_states"])}
    recorded = [MarkerArrayMsg.decode(m.data) for m in reader.messages(["/robot2/robot_markers"])]
    assert len(recorded) >= 30 * 3  # ~30 frames per sim second
    for frame in recorded[::10]:
        hull_matches_state(frame, states[frame.markers[0].stamp_ns])
