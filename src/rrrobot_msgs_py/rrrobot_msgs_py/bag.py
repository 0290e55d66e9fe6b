"""rosbag2-compatible MCAP files: one run, one file (docs/interface.md, Bags).

What :class:`BagWriter` writes is what ``ros2 bag record -s mcap`` (Jazzy) writes, so
``ros2 bag info/play``, the ``rosbags`` library and Foxglove read it: profile ``ros2``;
``ros2msg`` schemas holding the complete definition; ``cdr`` messages; channel metadata
``offered_qos_profiles`` (YAML) and ``topic_type_hash``; a metadata record ``rosbag2`` whose
``serialized_metadata`` is the bag metadata YAML (version 9, with ``ros_distro``); and a
metadata record ``rrrobot`` with the run's parameters, written first so that even a file
cut short by a crash says how it was made.

:class:`BagReader` reads a whole file in one streaming pass and, where the file ends early,
keeps every complete record before the damage and says so (:attr:`BagInfo.truncated`).
"""

from __future__ import annotations

import io
import os
import struct
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Header, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from rrrobot_msgs_py.definitions import full_definition, type_hash
from rrrobot_msgs_py.qos import QosSpec

MCAP_MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
ROS_DISTRO = "jazzy"
BAG_METADATA_VERSION = 9
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagError(Exception):
    """A bag that cannot be written or read; the message says why in one line."""


@dataclass
class _Topic:
    channel_id: int
    type_name: str
    qos: QosSpec
    count: int = 0
    type_hash: str = ""


class BagWriter:
    """Writes one rosbag2-compatible MCAP file.

    Parameters
    ----------
    path:
        Output file (``.mcap``); its directory must exist.
    compression:
        Chunk compression: ``zstd`` (default), ``lz4`` or ``none``.
    run_metadata:
        Written as the ``rrrobot`` metadata record (values are converted to strings).
    chunk_size:
        Bytes per chunk before it is compressed and written; a crash loses at most one.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = "zstd",
        run_metadata: Mapping[str, object] | None = None,
        chunk_size: int = 256 * 1024,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r}; use one of {', '.join(COMPRESSIONS)}")
        self.path = Path(path)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise BagError(f"cannot write {self.path}: {exc.strerror}") from exc
        self.compression = compression
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library="rrrobot")
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._closed = False
        if run_metadata:
            self._writer.add_metadata("rrrobot", {k: str(v) for k, v in run_metadata.items()})

    def add_topic(self, topic: str, type_name: str, qos: QosSpec, *, definition: str | None = None) -> None:
        """Declare a topic; ``definition`` defaults to the complete ros2msg text of the type."""
        if topic in self._topics:
            return
        if type_name not in self._schemas:
            text = definition if definition is not None else full_definition(type_name)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=text.encode())
        digest = type_hash(type_name)
        metadata = {"offered_qos_profiles": yaml.safe_dump([qos.as_rosbag2()], sort_keys=False),
                    "topic_type_hash": digest}
        channel = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name], metadata=metadata)
        self._topics[topic] = _Topic(channel, type_name, qos, type_hash=digest)

    def write(self, topic: str, log_time_ns: int, data: bytes, *, publish_time_ns: int | None = None) -> None:
        """Append one serialized message; ``log_time_ns`` is sim time."""
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f"topic {topic!r} was not added to the bag")
        self._writer.add_message(
            channel_id=entry.channel_id, log_time=log_time_ns, data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=entry.count)
        entry.count += 1
        if self._first_ns is None or log_time_ns < self._first_ns:
            self._first_ns = log_time_ns
        self._last_ns = max(self._last_ns, log_time_ns)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return {topic: entry.count for topic, entry in self._topics.items()}

    def flush(self) -> None:
        """Push every complete chunk written so far to the operating system (a crash then
        loses at most the chunk being filled)."""
        self._file.flush()

    def close(self) -> None:
        """Write the rosbag2 metadata record and the summary, and close the file."""
        if self._closed:
            return
        self._closed = True
        self._writer.add_metadata("rosbag2", {"serialized_metadata": self._bag_metadata()})
        self._writer.finish()
        self._file.close()

    def _bag_metadata(self) -> str:
        start = self._first_ns or 0
        duration = max(0, self._last_ns - start)
        total = sum(t.count for t in self._topics.values())
        name = self.path.name
        info = {
            "version": BAG_METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": topic,
                        "type": entry.type_name,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": [entry.qos.as_rosbag2()],
                        "type_description_hash": entry.type_hash,
                    },
                    "message_count": entry.count,
                }
                for topic, entry in self._topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": {},
            "ros_distro": ROS_DISTRO,
        }
        return yaml.safe_dump(info, sort_keys=False)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message read back: topic, type, sim-time log stamp (ns) and CDR bytes."""

    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


@dataclass
class TopicInfo:
    name: str
    type_name: str
    count: int
    offered_qos_profiles: str
    type_hash: str


@dataclass
class BagInfo:
    """What :meth:`BagReader.info` reports, like ``ros2 bag info``."""

    path: Path
    size_bytes: int
    profile: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict[str, TopicInfo]
    compression: set[str]
    metadata: dict[str, dict[str, str]]
    truncated: bool = False
    problem: str = ""

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def run_parameters(self) -> dict[str, str]:
        return self.metadata.get("rrrobot", {})


class BagReader:
    """Reads a bag written by :class:`BagWriter` (or by rosbag2's MCAP storage).

    Raises
    ------
    BagError
        If the file is missing, is not MCAP, or is not a ROS 2 bag.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise BagError(f"no such bag file: {self.path}")
        self._messages: list[BagMessage] = []
        self.info = self._scan()

    def _scan(self) -> BagInfo:
        data = self.path.read_bytes()
        if not data.startswith(MCAP_MAGIC):
            raise BagError(f"{self.path} is not an MCAP file (it does not start with the MCAP magic)")
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        metadata: dict[str, dict[str, str]] = {}
        compression: set[str] = set()
        counts: Counter[int] = Counter()
        profile = ""
        truncated, problem = False, ""
        reader = StreamReader(io.BytesIO(data), validate_crcs=True, emit_chunks=True)

        def handle(record: object) -> None:
            nonlocal profile
            if isinstance(record, Header):
                profile = record.profile
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, McapMessage):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise BagError(f"{self.path}: message on undeclared channel {record.channel_id}")
                schema = schemas.get(channel.schema_id)
                self._messages.append(BagMessage(
                    channel.topic, schema.name if schema else "", record.log_time, bytes(record.data)))
                counts[record.channel_id] += 1
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)

        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    compression.add(record.compression or "none")
                    for inner in breakup_chunk(record, validate_crc=True):
                        handle(inner)
                else:
                    handle(record)
        except BagError:
            raise
        except (McapError, struct.error, EOFError, ValueError, OSError, RuntimeError) as exc:
            if not profile:
                raise BagError(f"{self.path} is not an MCAP file ({exc})") from exc
            truncated, problem = True, f"{type(exc).__name__}: {exc}"
        if profile != PROFILE:
            raise BagError(f"{self.path} is an MCAP file with profile {profile!r}, not a ROS 2 bag")
        if "rosbag2" not in metadata and not truncated:
            truncated, problem = True, "file ended before the rosbag2 metadata record"
        self._messages.sort(key=lambda m: m.log_time_ns)
        topics = {}
        for cid, channel in channels.items():
            schema = schemas.get(channel.schema_id)
            topics[channel.topic] = TopicInfo(
                channel.topic, schema.name if schema else "", counts[cid],
                channel.metadata.get("offered_qos_profiles", ""),
                channel.metadata.get("topic_type_hash", ""))
        times = [m.log_time_ns for m in self._messages]
        return BagInfo(
            path=self.path, size_bytes=len(data), profile=profile,
            start_ns=min(times, default=0), end_ns=max(times, default=0),
            message_count=len(self._messages), topics=topics, compression=compression,
            metadata=metadata, truncated=truncated, problem=problem,
        )

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order, optionally only on ``topics``."""
        wanted = set(topics) if topics is not None else None
        for message in self._messages:
            if wanted is None or message.topic in wanted:
                yield message
