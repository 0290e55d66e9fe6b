"""Bags: written here, read back by mcap, by the independent rosbags library, and by us."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rrrobot_bags import BagError, BagReader, BagWriter
from rrrobot_bags.writer import TopicRows
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.bulk import encode_rows
from rrrobot_msgs_py.messages import ClockMsg, JointStateMsg
from rrrobot_msgs_py.qos import TOPIC_QOS


def write_bag(path: Path, steps: int = 500, compression: str = "zstd", **split: float) -> list[JointStateMsg]:
    written = []
    with BagWriter(path, compression=compression, run_metadata={"simulator.model": "yaw"},
                   chunk_size=4096, **split) as bag:  # type: ignore[arg-type]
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


def _piece_summary(path: Path) -> tuple[dict[str, int], set[str], int, int]:
    """What one piece holds, read on its own through its index: counts per topic, metadata
    record names, first and last log time."""
    from mcap.reader import make_reader

    with path.open("rb") as handle:
        reader = make_reader(handle, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert {s.name for s in summary.schemas.values()} == {"rosgraph_msgs/msg/Clock",
                                                              "sensor_msgs/msg/JointState"}
        for channel in summary.channels.values():
            assert "offered_qos_profiles" in channel.metadata and channel.metadata["topic_type_hash"]
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        records = {m.name for m in reader.iter_metadata()}
        assert sum(1 for _ in reader.iter_messages()) == summary.statistics.message_count
        return counts, records, summary.statistics.message_start_time, summary.statistics.message_end_time


def _messages_end(path: Path) -> int:
    """Offset where a piece's last chunk (with its message indexes) ends."""
    from mcap.reader import make_reader

    with path.open("rb") as handle:
        summary = make_reader(handle).get_summary()
    assert summary is not None
    return max(c.chunk_start_offset + c.chunk_length + c.message_index_length for c in summary.chunk_indexes)


@pytest.mark.parametrize("split", [{"max_bag_size": 20_000}, {"max_bag_duration": 1.0}])
def test_split_bag_pieces_are_complete_and_hold_every_message_once(tmp_path: Path,
                                                                   split: dict[str, float]) -> None:
    written = write_bag(tmp_path / "run.mcap", steps=2000, **split)
    directory = tmp_path / "run"
    pieces = sorted(directory.glob("run_*.mcap"), key=lambda p: int(p.stem.split("_")[-1]))
    assert [p.name for p in pieces] == [f"run_{k}.mcap" for k in range(len(pieces))]
    assert len(pieces) >= 5
    meta = yaml.safe_load((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [p.name for p in pieces]
    assert meta["message_count"] == 2 * len(written)
    total: dict[str, int] = {}
    for piece, entry in zip(pieces, meta["files"], strict=True):
        counts, records, first, last = _piece_summary(piece)
        assert records == {"rosbag2", "rrrobot"}
        assert entry["message_count"] == sum(counts.values())
        for topic, n in counts.items():
            total[topic] = total.get(topic, 0) + n
        if "max_bag_size" in split:
            # the limit holds for the messages; the metadata record and the summary come on top
            assert _messages_end(piece) <= split["max_bag_size"]
        else:
            assert last - first < 1_000_000_000
    assert total == {names.CLOCK: len(written), names.JOINT_STATES: len(written)}
    reader = BagReader(directory)
    assert not reader.info.truncated and reader.info.files == pieces
    assert reader.info.topics[names.JOINT_STATES].count == len(written)
    assert reader.info.run_parameters == {"simulator.model": "yaw"}
    back = [JointStateMsg.decode(m.data) for m in reader.messages([names.JOINT_STATES])]
    assert back == written
    window = list(reader.messages([names.CLOCK], start_ns=2_000_000_000, end_ns=3_000_000_000))
    assert [m.log_time_ns for m in window] == list(range(2_000_000_000, 3_000_000_000, 5_000_000))


def test_rosbags_reads_our_split_bag(tmp_path: Path) -> None:
    rosbags = pytest.importorskip("rosbags.rosbag2")
    written = write_bag(tmp_path / "run.mcap", steps=1000, max_bag_duration=1.0)
    with rosbags.Reader(tmp_path / "run") as reader:
        assert reader.message_count == 2 * len(written)
        stamps = [t for c, t, _ in reader.messages() if c.topic == names.JOINT_STATES]
    assert stamps == [k * 5_000_000 for k in range(len(written))]


def test_split_bag_of_a_killed_recorder_is_recovered(tmp_path: Path) -> None:
    """The pieces closed before a crash are whole; the open one keeps its complete chunks."""
    bag = BagWriter(tmp_path / "run.mcap", max_bag_duration=1.0, chunk_size=4096)
    for topic in (names.CLOCK, names.JOINT_STATES):
        bag.add_topic(topic, names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
    for k in range(500):
        bag.write(names.CLOCK, k * 5_000_000, ClockMsg(k * 5_000_000).encode())
    bag.flush()  # what a SIGKILL leaves: no close
    info = BagReader(tmp_path / "run").info
    assert info.truncated and "run_2.mcap" in info.problem
    assert len(info.files) == 3 and 400 <= info.topics[names.CLOCK].count < 500
    assert 0 < info.recovered_bytes <= info.damaged_bytes
    messages = list(BagReader(tmp_path / "run").messages())
    assert [m.log_time_ns for m in messages] == [k * 5_000_000 for k in range(len(messages))]


def test_bad_split_options_and_directories(tmp_path: Path) -> None:
    for size in (-1, 100):
        with pytest.raises(BagError, match="max-bag-size must be 0"):
            BagWriter(tmp_path / "a.mcap", max_bag_size=size)
    with pytest.raises(BagError, match="max-bag-duration"):
        BagWriter(tmp_path / "a.mcap", max_bag_duration=float("nan"))
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "other.txt").write_text("x")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "taken.mcap", max_bag_size=100_000)
    with pytest.raises(BagError, match="holds no bag"):
        BagReader(tmp_path / "taken")


DISK_FULL = """
import resource, sys
from rrrobot_bags import BagError, BagWriter
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import ClockMsg
from rrrobot_msgs_py.qos import TOPIC_QOS
resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))
try:
    with BagWriter(sys.argv[1], chunk_size=4096) as bag:
        bag.add_topic(names.CLOCK, names.TOPIC_TYPES[names.CLOCK], TOPIC_QOS[names.CLOCK])
        for k in range(100_000):
            bag.write(names.CLOCK, k, ClockMsg(k).encode() + bytes(k % 97))
except BagError as exc:
    print(exc)
    sys.exit(2)
"""


def test_disk_full_is_one_line_and_what_was_written_is_readable(tmp_path: Path) -> None:
    import subprocess
    import sys

    path = tmp_path / "full.mcap"
    done = subprocess.run([sys.executable, "-c", DISK_FULL, str(path)], capture_output=True, text=True,
                          timeout=60, check=False)
    assert done.returncode == 2, done.stderr
    assert done.stdout.count("\n") == 1 and "File too large" in done.stdout and not done.stderr
    info = BagReader(path).info
    assert info.truncated and info.topics[names.CLOCK].count > 1000
    stamps = [m.log_time_ns for m in BagReader(path).messages()]
    assert stamps == list(range(len(stamps)))


@pytest.mark.parametrize("split", [{}, {"max_bag_duration": 0.7}])
def test_many_messages_at_once_make_the_bag_of_one_at_a_time(tmp_path: Path, split: dict[str, float]) -> None:
    """BagWriter.write_rows: the same file as write() per message in the rows' order, across
    chunk boundaries, interleaved with single writes and over pieces."""
    count = 400
    times = np.arange(count, dtype=np.int64) * 5_000_000
    legs = np.column_stack([0.01 * np.arange(count), np.cos(np.arange(count))])
    states = encode_rows(conversions.leg_command(0, (0.0, 0.0)), times, [legs])
    clocks = encode_rows(ClockMsg(0), times, [])
    paths = []
    for how in ("one", "many"):
        (tmp_path / how).mkdir()
        path = tmp_path / how / "bag.mcap"
        with BagWriter(path, chunk_size=4096, **split) as bag:  # type: ignore[arg-type]
            for topic in (names.CLOCK, names.JOINT_COMMANDS):
                bag.add_topic(topic, names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
            bag.write(names.CLOCK, 0, ClockMsg(0).encode())
            if how == "one":
                for k in range(1, count):
                    bag.write(names.CLOCK, int(times[k]), ClockMsg(int(times[k])).encode())
                    bag.write(names.JOINT_COMMANDS, int(times[k]),
                              conversions.leg_command(int(times[k]), tuple(legs[k])).encode())
            else:
                rest = np.arange(1, count)
                bag.write_rows([TopicRows(names.CLOCK, rest, times[1:], clocks[1:]),
                                TopicRows(names.JOINT_COMMANDS, rest, times[1:], states[1:])])
            bag.write(names.CLOCK, int(times[-1]) + 1, ClockMsg(int(times[-1]) + 1).encode())
        paths.append(bag.path)
    one, many = (sorted(p.rglob("*")) if p.is_dir() else [p] for p in paths)
    assert [p.name for p in one] == [p.name for p in many]
    for a, b in zip(one, many, strict=True):
        if a.is_file():
            assert a.read_bytes() == b.read_bytes(), a.name
    assert len(list(BagReader(paths[1]).messages([names.JOINT_COMMANDS]))) == count - 1


def test_a_topic_in_rows_of_several_sizes_is_numbered_in_sample_order(tmp_path: Path) -> None:
    """write_rows with one topic split by message size (as a live recorder batches what
    arrived): sequence numbers and order as one write() per message."""
    sizes = [8, 12, 8, 8, 16, 12, 8]
    data = [bytes([k]) * size for k, size in enumerate(sizes)]
    topic = names.DIAGNOSTICS
    batch = []
    for size in (12, 8, 16):
        ks = [k for k, s in enumerate(sizes) if s == size]
        rows = np.frombuffer(b"".join(data[k] for k in ks), np.uint8).reshape(len(ks), size)
        batch.append(TopicRows(topic, np.array(ks, np.int64), np.array(ks, np.int64) + 1, rows))
    paths = []
    for how in ("one", "many"):
        (tmp_path / how).mkdir()
        path = tmp_path / how / "bag.mcap"  # the same name: the bag's metadata holds it
        with BagWriter(path, chunk_size=40) as bag:
            bag.add_topic(topic, names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
            bag.write(topic, 0, b"\0" * 4)
            if how == "one":
                for k, d in enumerate(data):
                    bag.write(topic, k + 1, d)
            else:
                bag.write_rows(batch)
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_records_are_written_alike_by_python_and_by_numba() -> None:
    from rrrobot_bags import bulk

    rng = np.random.default_rng(3)
    count, size = 50, 7
    channel = bulk.ChannelRows(
        channel_id=513, sample=np.arange(count, dtype=np.int64),
        log_time_ns=rng.integers(0, 2**62, size=count, dtype=np.int64),
        sequence=rng.integers(0, 2**32, size=count, dtype=np.int64),
        rows=rng.integers(0, 256, size=(count, size), dtype=np.uint8))
    record = bulk.MESSAGE_HEADER + size
    starts = np.arange(count, dtype=np.int64)[::-1] * record + 3
    copies = []
    for limit in (1, bulk.COMPILED_RECORDS_FROM):
        buffer = np.zeros(3 + count * record, np.uint8)
        bulk.COMPILED_RECORDS_FROM, saved = limit, bulk.COMPILED_RECORDS_FROM
        try:
            bulk._write_records(buffer, starts, channel)
        finally:
            bulk.COMPILED_RECORDS_FROM = saved
        copies.append(buffer)
    assert (copies[0] == copies[1]).all()
    last = copies[0][3:3 + record]  # the last message's record comes first
    assert last[0] == bulk.MESSAGE_OPCODE and last[bulk.MESSAGE_HEADER:].tolist() == channel.rows[-1].tolist()
    assert int.from_bytes(last[11:15].tobytes(), "little") == channel.sequence[-1]
