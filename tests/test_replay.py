"""Golden-bag replay: the stack must reproduce what bags/ recorded (regenerate on purpose with
tools/make_golden_bags.sh)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from rrrobot_bags import BagReader
from rrrobot_bringup.config import RunConfig
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import JointStateMsg, OdometryMsg
from rrrobot_msgs_py.ros import msg_type, topic_qos

from .conftest import Client, Processes

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = sorted((ROOT / "bags").glob("*.mcap"))
ODOM_TOLERANCE_M = 1e-12  # the node recovers attitude from a quaternion: last-bit differences
TORQUE_TOLERANCE_NM = 0.0  # the same code on the same doubles: exact


def test_golden_bags_exist_and_are_small() -> None:
    assert len(GOLDEN) >= 4
    assert sum(p.stat().st_size for p in GOLDEN) < 2 * 2**20


@pytest.mark.parametrize("bag", GOLDEN, ids=lambda p: p.stem)
def test_readable_by_rosbags_and_mcap(bag: Path) -> None:
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        counts = {c.topic: 0 for c in reader.connections}
        for connection, _, raw in reader.messages():
            store.deserialize_cdr(raw, connection.msgtype)
            counts[connection.topic] += 1
    ours = BagReader(bag).info
    assert counts == {t: i.count for t, i in ours.topics.items()}
    with bag.open("rb") as handle:
        mcap = make_reader(handle)
        assert mcap.get_header().profile == "ros2"
        assert sum(1 for _ in mcap.iter_messages()) == ours.message_count


@pytest.mark.parametrize("bag", GOLDEN, ids=lambda p: p.stem)
def test_resimulation_from_the_bag_matches(bag: Path, tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "simulate", "--from-bag", str(bag),
                          "-o", "again.mcap", "-q"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300, check=False)
    assert out.returncode == 0, out.stderr
    old, new = BagReader(bag), BagReader(tmp_path / "again.mcap")
    for topic in (names.JOINT_STATES, names.JOINT_COMMANDS, names.GAIT_REFERENCE, names.IMU, names.ODOM,
                  names.GROUND_TRUTH):
        resolved = names.resolve(topic)
        assert (resolved in old.info.topics) == (resolved in new.info.topics), topic
        before = [m.data for m in old.messages([resolved])]
        after = [m.data for m in new.messages([resolved])]
        assert before == after, f"{topic} changed: physics or controller differ from {bag.name}"


def node_params_file(bag: Path, node: str, directory: Path) -> Path:
    values = RunConfig.from_cli([], [], base=RunConfig.metadata_parameters(
        BagReader(bag).info.run_parameters)).values[node]
    path = directory / f"{node}.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return path


def play(env: dict[str, str], bag: Path, *topics: str) -> None:
    out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "play", str(bag), "--rate", "4",
                          "--wait", "20", "-q", "--topics", *topics], env=env, capture_output=True,
                         text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr


def replay(bag: Path, processes: Processes, client: Client, env: dict[str, str], directory: Path,
           node: str, module: str, inputs: tuple[str, ...], output: str,
           decode: Callable[[bytes], Any]) -> tuple[dict[int, Any], list[Any]]:
    """Start ``node`` with the bag's parameters, play ``inputs`` into it, collect ``output``.

    Returns what the node published, by stamp, and what the bag recorded on ``output``.
    """
    processes.start(node, module, "--params-file", str(node_params_file(bag, node, directory)))
    got: dict[int, Any] = {}

    def keep(raw: bytes) -> None:
        message = decode(raw)
        got.setdefault(message.stamp_ns, message)

    client.node.create_subscription(msg_type(output), output, keep, topic_qos(output), raw=True)
    client.spin_until(lambda: client.node.count_publishers(output) >= 1)
    client.spin_for(0.5)
    play(env, bag, *inputs)
    recorded = [decode(m.data) for m in BagReader(bag).messages([names.resolve(output)])]
    client.spin_until(lambda: len(got) >= len(recorded), timeout=30)
    return got, recorded


@pytest.mark.ros
@pytest.mark.parametrize("bag", GOLDEN, ids=lambda p: p.stem)
def test_odometry_replay(bag: Path, processes: Processes, client: Client, ros_env: dict[str, str],
                         tmp_path: Path) -> None:
    got, recorded = replay(bag, processes, client, ros_env, tmp_path, "odometry",
                           "rrrobot_estimator.odometry_node", (names.CLOCK, names.IMU), names.ODOM,
                           OdometryMsg.decode)
    for expected in recorded:
        actual = got[expected.stamp_ns]
        assert actual.position == pytest.approx(expected.position, abs=ODOM_TOLERANCE_M)
        assert actual.orientation == pytest.approx(expected.orientation, abs=1e-12)
        assert actual.pose_covariance == pytest.approx(expected.pose_covariance, rel=1e-9)


@pytest.mark.ros
@pytest.mark.parametrize("bag", GOLDEN, ids=lambda p: p.stem)
def test_gait_controller_replay(bag: Path, processes: Processes, client: Client, ros_env: dict[str, str],
                                tmp_path: Path) -> None:
    got, recorded = replay(bag, processes, client, ros_env, tmp_path, "gait_controller",
                           "rrrobot_gaits.gait_node", (names.CLOCK, names.JOINT_STATES),
                           names.JOINT_COMMANDS, JointStateMsg.decode)
    for expected in recorded:
        assert got[expected.stamp_ns].effort == pytest.approx(expected.effort, abs=TORQUE_TOLERANCE_NM)
