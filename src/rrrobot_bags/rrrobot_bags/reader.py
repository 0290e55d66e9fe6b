"""Reading rosbag2-compatible MCAP bags: one file or a split bag's directory.

A finalized file is read through its summary and chunk index (``mcap.reader.make_reader``):
:attr:`BagReader.info` comes from the summary's statistics without touching a message, and
:meth:`BagReader.messages` decompresses only the chunks that hold the topics and times asked
for, in log-time order. A file without a readable summary (cut short by a crash, a full disk,
a kill) is recovered by one streaming pass that keeps every complete record before the
damage and says so (:attr:`BagInfo.truncated`, :attr:`BagInfo.recovered_bytes`).
"""

from __future__ import annotations

import heapq
import io
import os
import struct
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader, breakup_chunk

from rrrobot_bags.errors import BagError
from rrrobot_bags.layout import DIRECTORY_METADATA, MCAP_MAGIC, PROFILE, piece_name

DAMAGE = (McapError, struct.error, EOFError, ValueError, OSError, RuntimeError, KeyError, IndexError,
          OverflowError, UnicodeDecodeError, MemoryError, zstandard.ZstdError)
"""What the mcap library, zstd and lz4 raise on damaged bytes."""
RECORD_SIZE_LIMIT = 1 << 30
"""No record of a bag of ours is near this; a corrupt length field beyond it is damage."""


def _reason(exc: BaseException) -> str:
    """One line saying what damage ``exc`` met."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else 'the file ends inside a record'}"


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
    files: list[Path] = field(default_factory=list)
    truncated: bool = False
    problem: str = ""
    recovered_bytes: int = 0
    """Bytes of complete records kept from the damaged files (0 when nothing is damaged)."""
    damaged_bytes: int = 0
    """Size of the damaged files."""

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def run_parameters(self) -> dict[str, str]:
        return self.metadata.get("rrrobot", {})


@dataclass
class _Piece:
    """What one MCAP file holds; ``indexed`` when its summary and chunk index are usable."""

    path: Path
    size: int
    profile: str
    indexed: bool
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    counts: Counter[int]
    start_ns: int
    end_ns: int
    compression: set[str]
    metadata: dict[str, dict[str, str]]
    problem: str = ""
    recovered_bytes: int = 0

    def type_of(self, channel: Channel) -> str:
        schema = self.schemas.get(channel.schema_id)
        return schema.name if schema else ""


def _open(path: Path) -> IO[bytes]:
    try:
        return open(path, "rb")
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror}") from exc


def _scan(path: Path) -> _Piece:
    with _open(path) as handle:
        if handle.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
        size = handle.seek(0, io.SEEK_END)
        handle.seek(0)
        try:
            reader = SeekingReader(handle, validate_crcs=True, record_size_limit=RECORD_SIZE_LIMIT)
            profile = reader.get_header().profile
        except DAMAGE as exc:
            raise BagError(f"{path} is not an MCAP file ({_reason(exc)})") from exc
        if profile != PROFILE:
            raise BagError(f"{path} is an MCAP file with profile {profile!r}, not a ROS 2 bag")
        try:
            piece = _from_summary(path, size, profile, reader)
        except DAMAGE:
            piece = None
        if piece is None:
            handle.seek(0)
            piece = _recover(path, size, handle)
    if "rosbag2" not in piece.metadata and not piece.problem:
        piece.problem = "file ended before the rosbag2 metadata record"
    return piece


def _from_summary(path: Path, size: int, profile: str, reader: SeekingReader) -> _Piece | None:
    summary = reader.get_summary()
    if summary is None or summary.statistics is None:
        return None
    if summary.statistics.message_count and not summary.chunk_indexes:
        return None  # unchunked messages: nothing to seek by
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    stats = summary.statistics
    for channel in summary.channels.values():
        if channel.schema_id and channel.schema_id not in summary.schemas:
            raise McapError(f"channel {channel.id} names missing schema {channel.schema_id}")
    return _Piece(
        path=path, size=size, profile=profile, indexed=True, schemas=dict(summary.schemas),
        channels=dict(summary.channels), counts=Counter(stats.channel_message_counts),
        start_ns=stats.message_start_time, end_ns=stats.message_end_time,
        compression={c.compression or "none" for c in summary.chunk_indexes}, metadata=metadata)


def _records(handle: IO[bytes]) -> Iterator[tuple[object, int]]:
    """Every record of a stream, chunk contents inlined, each with the end offset of the
    top-level record it came from; stops with the damage it met."""
    reader = StreamReader(handle, validate_crcs=True, emit_chunks=True, record_size_limit=RECORD_SIZE_LIMIT)
    for record in reader.records:
        end = handle.tell()
        if isinstance(record, Chunk):
            inner = list(breakup_chunk(record, validate_crc=True))
            for item in inner:
                yield item, end
            yield record, end
        else:
            yield record, end


def _recover(path: Path, size: int, handle: IO[bytes]) -> _Piece:
    piece = _Piece(path=path, size=size, profile="", indexed=False, schemas={}, channels={},
                   counts=Counter(), start_ns=0, end_ns=0, compression=set(), metadata={})
    times: list[int] = []
    try:
        for record, end in _records(handle):
            if isinstance(record, Header):
                piece.profile = record.profile
            elif isinstance(record, Schema):
                piece.schemas[record.id] = record
            elif isinstance(record, Channel):
                piece.channels[record.id] = record
            elif isinstance(record, McapMessage):
                if record.channel_id not in piece.channels:
                    raise McapError(f"message on undeclared channel {record.channel_id}")
                piece.counts[record.channel_id] += 1
                times.append(record.log_time)
            elif isinstance(record, Metadata):
                piece.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Chunk):
                piece.compression.add(record.compression or "none")
            piece.recovered_bytes = end
    except DAMAGE as exc:
        piece.problem = _reason(exc)
    piece.start_ns, piece.end_ns = min(times, default=0), max(times, default=0)
    return piece


def _recovered_messages(piece: _Piece, topics: set[str] | None, start_ns: int | None,
                        end_ns: int | None) -> Iterator[BagMessage]:
    """The complete records of a damaged file, chunk by chunk, each chunk in log-time order."""
    batch: list[BagMessage] = []
    with _open(piece.path) as handle:
        try:
            for record, _ in _records(handle):
                if isinstance(record, McapMessage):
                    channel = piece.channels.get(record.channel_id)
                    if channel is None or (topics is not None and channel.topic not in topics):
                        continue
                    if (start_ns is not None and record.log_time < start_ns) or (
                            end_ns is not None and record.log_time >= end_ns):
                        continue
                    batch.append(BagMessage(channel.topic, piece.type_of(channel), record.log_time,
                                            bytes(record.data)))
                elif isinstance(record, Chunk):
                    batch.sort(key=lambda m: m.log_time_ns)
                    yield from batch
                    batch = []
        except DAMAGE:
            pass  # the scan already said where the file ends; its complete chunks are read
    batch.sort(key=lambda m: m.log_time_ns)
    yield from batch


def _indexed_messages(piece: _Piece, topics: set[str] | None, start_ns: int | None,
                      end_ns: int | None) -> Iterator[BagMessage]:
    with _open(piece.path) as handle:
        reader = SeekingReader(handle, validate_crcs=True, record_size_limit=RECORD_SIZE_LIMIT)
        try:
            for schema, channel, message in reader.iter_messages(
                    topics=sorted(topics) if topics is not None else None,
                    starting_at=start_ns, ending_before=end_ns, log_time_order=True):
                yield BagMessage(channel.topic, schema.name if schema else "", message.log_time,
                                 bytes(message.data))
        except DAMAGE as exc:
            raise BagError(f"{piece.path}: damaged chunk ({_reason(exc)})") from exc


def _pieces_of(directory: Path) -> tuple[list[Path], str]:
    """The MCAP files of a split bag: those ``metadata.yaml`` lists, then any later piece
    of a recording that did not finish; and what is missing, if anything."""
    listed: list[Path] = []
    problem = ""
    meta_path = directory / DIRECTORY_METADATA
    if meta_path.is_file():
        try:
            meta = yaml.safe_load(meta_path.read_text())
            names = meta["rosbag2_bagfile_information"]["relative_file_paths"]
            listed = [directory / Path(str(name)).name for name in names]
        except (yaml.YAMLError, OSError, TypeError, KeyError, UnicodeDecodeError) as exc:
            raise BagError(f"{meta_path} is not rosbag2 bag metadata ({type(exc).__name__})") from exc
        missing = [p.name for p in listed if not p.is_file()]
        if missing:
            problem = f"{', '.join(missing)} listed in {DIRECTORY_METADATA} but missing"
            listed = [p for p in listed if p.is_file()]
    else:
        problem = f"no {DIRECTORY_METADATA}: the recording did not finish"
    index = len(listed)
    while (directory / piece_name(directory, index)).is_file():
        extra = directory / piece_name(directory, index)
        if extra not in listed:
            listed.append(extra)
        index += 1
    if not listed:
        raise BagError(f"{directory} holds no bag (no {DIRECTORY_METADATA}, no {piece_name(directory, 0)})")
    return listed, problem


class BagReader:
    """Reads a bag written by :class:`~rrrobot_bags.BagWriter` (or by rosbag2's MCAP
    storage): an ``.mcap`` file or a split bag's directory.

    Raises
    ------
    BagError
        If the bag is missing, is not MCAP, or is not a ROS 2 bag.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        problems: list[str] = []
        if self.path.is_dir():
            files, problem = _pieces_of(self.path)
            if problem:
                problems.append(problem)
        elif self.path.is_file():
            files = [self.path]
        else:
            raise BagError(f"no such bag file: {self.path}")
        self._pieces = [_scan(f) for f in files]
        problems += [f"{p.path.name}: {p.problem}" if len(files) > 1 else p.problem
                     for p in self._pieces if p.problem]
        self.info = self._summarize(problems)

    def _summarize(self, problems: list[str]) -> BagInfo:
        topics: dict[str, TopicInfo] = {}
        for piece in self._pieces:
            for cid, channel in piece.channels.items():
                entry = topics.setdefault(channel.topic, TopicInfo(
                    channel.topic, piece.type_of(channel), 0,
                    channel.metadata.get("offered_qos_profiles", ""),
                    channel.metadata.get("topic_type_hash", "")))
                entry.count += piece.counts[cid]
        with_messages = [p for p in self._pieces if sum(p.counts.values())]
        damaged = [p for p in self._pieces if not p.indexed]
        return BagInfo(
            path=self.path, size_bytes=sum(p.size for p in self._pieces), profile=PROFILE,
            start_ns=min((p.start_ns for p in with_messages), default=0),
            end_ns=max((p.end_ns for p in with_messages), default=0),
            message_count=sum(t.count for t in topics.values()), topics=topics,
            compression=set().union(*(p.compression for p in self._pieces)),
            metadata=self._pieces[0].metadata, files=[p.path for p in self._pieces],
            truncated=bool(problems), problem="; ".join(problems),
            recovered_bytes=sum(p.recovered_bytes for p in damaged),
            damaged_bytes=sum(p.size for p in damaged))

    def messages(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order, optionally only on ``topics`` and in
        [``start_ns``, ``end_ns``); streamed, a chunk at a time.

        Raises
        ------
        BagError
            When a chunk of a finalized file turns out to be damaged.
        """
        wanted = set(topics) if topics is not None else None
        streams = []
        for piece in self._pieces:
            if (end_ns is not None and piece.start_ns >= end_ns) or (
                    start_ns is not None and piece.end_ns < start_ns):
                continue
            read = _indexed_messages if piece.indexed else _recovered_messages
            streams.append(read(piece, wanted, start_ns, end_ns))
        yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)
