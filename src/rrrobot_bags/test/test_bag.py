"""Bags: written here, read back by mcap, by the independent rosbags library, and by us."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rrrobot_bags import BagError, BagReader, BagWriter
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.messages import ClockMsg, JointStateMsg
from rrrobot_msgs_py.qos import TOPIC_QOS


def write_bag(path: Path, steps: int = 500, compression: str = "zstd") -> list[JointStateMsg]:
    written = []
    with BagWriter(path, compression=compression, run_metadata={"simulator.model": "yaw"},
                   chunk_size=4096) as bag:
        for topic in (names.CLOCK, names.JOINT_STATES):
            bag.add_topic(topic, names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
        for k in range(steps):
            t = k * 5_000_000
            msg = conversions.joint_state(t, "yaw", (0.01 * k, 0.0), (1.0, 0.0), (0.1, 0.0),
                                          0.0, 0.001 * k, 0.0, 0.2)
            bag.write(names.CLOCK, t, ClockMsg(t).encode())
            bag.write(names.JOINT_STATES, t, msg.encode())
            written.append(msg)
    return written


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_roundtrip_ours(tmp_path: Path, compression: str) -> None:
    path = tmp_path / "run.mcap"
    written = write_bag(path, compression=compression)
    reader = BagReader(path)
    info = reader.info
    assert not info.truncated
    assert info.topics[names.JOINT_STATES].count == len(written)
    assert info.run_parameters == {"simulator.model": "yaw"}
    back = [JointStateMsg.decode(m.data) for m in reader.messages([names.JOINT_STATES])]
    assert back == written
    meta = yaml.safe_load(info.metadata["rosbag2"]["serialized_metadata"])
    assert meta["ros_distro"] == "jazzy" and meta["message_count"] == 2 * len(written)
    assert meta["storage_identifier"] == "mcap"


def test_rosbags_reads_our_bag(tmp_path: Path) -> None:
    rosbags = pytest.importorskip("rosbags.rosbag2")
    from rosbags.typesys import Stores, get_typestore

    path = tmp_path / "run.mcap"
    written = write_bag(path)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with rosbags.Reader(path) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert connections[names.JOINT_STATES].msgtype == "sensor_msgs/msg/JointState"
        qos = connections[names.JOINT_STATES].ext.offered_qos_profiles
        assert qos and qos[0].reliability.name == "RELIABLE"
        positions = [typestore.deserialize_cdr(raw, c.msgtype).position[0]
                     for c, _, raw in reader.messages([connections[names.JOINT_STATES]])]
    assert positions == pytest.approx([m.position[0] for m in written])


def test_mcap_reader_sees_ros2_profile_and_channel_metadata(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    write_bag(path)
    with path.open("rb") as handle:
        reader = make_reader(handle)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
        names_seen = {m.name for m in reader.iter_metadata()}
    assert {"rosbag2", "rrrobot"} <= names_seen


def test_truncated_bag_recovers_complete_chunks(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    written = write_bag(path, steps=2000)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    info = BagReader(cut).info
    assert info.truncated and info.problem
    assert 0 < info.topics[names.JOINT_STATES].count < len(written)
    assert info.run_parameters == {"simulator.model": "yaw"}


def test_bad_files_give_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such bag"):
        BagReader(tmp_path / "missing.mcap")
    text = tmp_path / "text.mcap"
    text.write_text("not a bag")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(text)
    with pytest.raises(BagError, match="unknown compression"):
        BagWriter(tmp_path / "x.mcap", compression="gzip")
