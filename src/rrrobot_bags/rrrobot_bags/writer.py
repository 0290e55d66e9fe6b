"""Writing rosbag2-compatible MCAP bags: one file, or a directory of pieces split by size or
duration as ``ros2 bag record --max-bag-size/--max-bag-duration`` does.

What :class:`BagWriter` writes is what ``ros2 bag record -s mcap`` (Jazzy) writes, so
``ros2 bag info/play``, the ``rosbags`` library and Foxglove read it: profile ``ros2``;
``ros2msg`` schemas holding the complete definition; ``cdr`` messages; channel metadata
``offered_qos_profiles`` (YAML) and ``topic_type_hash``; a metadata record ``rosbag2`` whose
``serialized_metadata`` is the bag metadata YAML (version 9, with ``ros_distro``); and a
metadata record ``rrrobot`` with the run's parameters, written first so that even a file
cut short by a crash says how it was made.

A split bag is a directory ``NAME/`` holding ``NAME_0.mcap``, ``NAME_1.mcap``, ... and
``metadata.yaml`` (rosbag2's layout). Every piece is a complete MCAP file of its own, with
the schemas, channels and both metadata records; each message is in exactly one piece.
``metadata.yaml`` is rewritten each time a piece is closed, so after a crash it lists every
piece that was finished.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray

from rrrobot_bags import bulk
from rrrobot_bags.errors import BagError
from rrrobot_bags.layout import (
    BAG_METADATA_VERSION,
    DIRECTORY_METADATA,
    PROFILE,
    ROS_DISTRO,
    bag_directory,
    piece_name,
)
from rrrobot_msgs_py.definitions import full_definition, type_hash
from rrrobot_msgs_py.qos import QosSpec

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
MIN_BAG_SIZE = 16384
"""The smallest piece size taken: a piece's schemas and channels alone take several KB, and a
mistyped limit must not make a file per message."""
MESSAGE_RECORD_OVERHEAD = 31
"""Bytes of an MCAP message record besides its data (opcode, length, ids, times)."""


@dataclass(frozen=True)
class TopicRows:
    """Messages of one topic for :meth:`BagWriter.write_rows`: ``rows[i]`` is message i's
    serialized data (all of one size), logged at ``log_time_ns[i]`` (sim time), in the
    batch's order at ``sample[i]``."""

    topic: str
    sample: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]
    rows: NDArray[np.uint8]


@dataclass
class _Topic:
    type_name: str
    qos: QosSpec
    definition: str
    type_hash: str
    count: int = 0


@dataclass
class _Span:
    """Messages and their log-time range, for the bag metadata of a piece or of the bag."""

    counts: dict[str, int] = field(default_factory=dict)
    first_ns: int | None = None
    last_ns: int = 0

    def add(self, topic: str, log_time_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if self.first_ns is None or log_time_ns < self.first_ns:
            self.first_ns = log_time_ns
        self.last_ns = max(self.last_ns, log_time_ns)

    def add_many(self, topic: str, count: int, first_ns: int, last_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + count
        if self.first_ns is None or first_ns < self.first_ns:
            self.first_ns = first_ns
        self.last_ns = max(self.last_ns, last_ns)

    @property
    def start_ns(self) -> int:
        return self.first_ns or 0

    @property
    def duration_ns(self) -> int:
        return max(0, self.last_ns - self.start_ns)

    @property
    def total(self) -> int:
        return sum(self.counts.values())


class _Piece:
    """One open MCAP file of the bag."""

    def __init__(self, path: Path, compression: str, chunk_size: int,
                 run_metadata: Mapping[str, str]) -> None:
        self.path = path
        try:
            self.file: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise BagError(f"cannot write {path}: {exc.strerror}") from exc
        self.chunk_size = chunk_size
        self.writer = Writer(self.file, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self.writer.start(profile=PROFILE, library="rrrobot")
        if run_metadata:
            self.writer.add_metadata("rrrobot", dict(run_metadata))
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.span = _Span()
        self._written = self.file.tell()
        self._pending = 0

    def add_channel(self, topic: str, entry: _Topic) -> None:
        if entry.type_name not in self.schemas:
            self.schemas[entry.type_name] = self.writer.register_schema(
                name=entry.type_name, encoding="ros2msg", data=entry.definition.encode())
        metadata = {"offered_qos_profiles": yaml.safe_dump([entry.qos.as_rosbag2()], sort_keys=False),
                    "topic_type_hash": entry.type_hash}
        self.channels[topic] = self.writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self.schemas[entry.type_name],
            metadata=metadata)

    @property
    def size_estimate(self) -> int:
        """Bytes in the file so far plus the uncompressed bytes of the chunk being filled."""
        return self._written + self._pending

    def write(self, topic: str, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        self.writer.add_message(channel_id=self.channels[topic], log_time=log_time_ns, data=data,
                                publish_time=publish_time_ns, sequence=self.span.counts.get(topic, 0))
        self.span.add(topic, log_time_ns)
        written = self.file.tell()
        if written != self._written:  # the chunk was written out, this message in it
            self._written, self._pending = written, 0
        else:
            self._pending += len(data) + MESSAGE_RECORD_OVERHEAD

    def write_rows(self, batch: list[TopicRows]) -> None:
        channels = [bulk.ChannelRows(self.channels[entry.topic], entry.sample, entry.log_time_ns,
                                     sequence, entry.rows)
                    for entry, sequence in zip(batch, self._sequences(batch), strict=True)]
        bulk.add_messages(self.writer, self.chunk_size, channels)
        for entry in batch:
            if len(entry.rows):
                self.span.add_many(entry.topic, len(entry.rows), int(entry.log_time_ns.min()),
                                   int(entry.log_time_ns.max()))
        self._written, self._pending = self.file.tell(), 0

    def _sequences(self, batch: list[TopicRows]) -> list[NDArray[np.int64]]:
        """Each message's sequence number on its topic (as :meth:`write` numbers them): a
        topic's messages may come in several entries (one per message size), numbered together
        in the batch's order."""
        entries: dict[str, list[int]] = {}
        for k, entry in enumerate(batch):
            entries.setdefault(entry.topic, []).append(k)
        sequences: list[NDArray[np.int64]] = [np.empty(0, np.int64)] * len(batch)
        for topic, ks in entries.items():
            samples = np.concatenate([batch[k].sample for k in ks])
            rank = np.empty(len(samples), np.int64)
            rank[np.argsort(samples, kind="stable")] = np.arange(len(samples))
            rank += self.span.counts.get(topic, 0)
            for k, part in zip(ks, np.split(rank, np.cumsum([len(batch[k].sample) for k in ks])[:-1]),
                               strict=True):
                sequences[k] = part
        return sequences

    def close(self, topics: Mapping[str, _Topic]) -> None:
        self.writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            bag_metadata(topics, [(self.path.name, self.span)], self.span), sort_keys=False)})
        self.writer.finish()
        self.file.close()


def bag_metadata(topics: Mapping[str, _Topic], files: list[tuple[str, _Span]],
                 whole: _Span) -> dict[str, object]:
    """rosbag2's bag metadata (version 9) for ``files``, counting what ``whole`` counts."""
    return {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": whole.duration_ns},
        "starting_time": {"nanoseconds_since_epoch": whole.start_ns},
        "message_count": whole.total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic,
                    "type": entry.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [entry.qos.as_rosbag2()],
                    "type_description_hash": entry.type_hash,
                },
                "message_count": whole.counts.get(topic, 0),
            }
            for topic, entry in topics.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [name for name, _ in files],
        "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": span.start_ns},
                   "duration": {"nanoseconds": span.duration_ns}, "message_count": span.total}
                  for name, span in files],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }


class BagWriter:
    """Writes one rosbag2-compatible bag: a single MCAP file, or a directory of pieces.

    Parameters
    ----------
    path:
        Output file (``.mcap``); its directory must exist. With splitting, the bag is the
        directory ``path`` less its ``.mcap`` suffix, which must not exist or be empty.
    compression:
        Chunk compression: ``zstd`` (default), ``lz4`` or ``none``.
    run_metadata:
        Written as the ``rrrobot`` metadata record of every piece (values become strings).
    chunk_size:
        Bytes per chunk before it is compressed and written; a crash loses at most one.
    max_bag_size:
        Bytes (0: no limit): a piece is closed before the bytes written plus the open chunk's
        uncompressed bytes would pass it; the rosbag2 metadata record and the summary
        (schemas, channels and indexes again: a few KB) come on top, as in rosbag2.
    max_bag_duration:
        Seconds of log (sim) time per piece (0: no limit): piece k holds the messages logged
        in [t0 + k·D, t0 + (k+1)·D), t0 the bag's first log time, so two identical runs split
        alike; a message logged earlier than its piece's start (it arrived late) stays in the
        piece being written.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = "zstd",
        run_metadata: Mapping[str, object] | None = None,
        chunk_size: int = 256 * 1024,
        max_bag_size: int = 0,
        max_bag_duration: float = 0.0,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r}; use one of {', '.join(COMPRESSIONS)}")
        if max_bag_size != 0 and not max_bag_size >= MIN_BAG_SIZE:
            raise BagError(f"--max-bag-size must be 0 (no limit) or at least {MIN_BAG_SIZE} bytes, "
                           f"got {max_bag_size}")
        if not max_bag_duration >= 0.0 or max_bag_duration == float("inf"):
            raise BagError(f"--max-bag-duration must be >= 0 s and finite, got {max_bag_duration}")
        self.compression = compression
        self.max_bag_size = int(max_bag_size)
        self.max_duration_ns = round(max_bag_duration * 1e9)
        self.split = self.max_bag_size > 0 or self.max_duration_ns > 0
        # Small chunks keep a size-limited piece close to its limit.
        self._chunk_size = (min(chunk_size, max(4096, self.max_bag_size // 4)) if self.max_bag_size
                            else chunk_size)
        self._run_metadata = {k: str(v) for k, v in (run_metadata or {}).items()}
        self._topics: dict[str, _Topic] = {}
        self._done: list[tuple[str, _Span]] = []
        self._span = _Span()
        self._closed = False
        self._failed = False
        self._piece_start_ns = 0  # where the open piece's duration counts from, ns of log time
        if self.split:
            self.path = bag_directory(Path(path))
            if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
                raise BagError(f"{self.path} already exists; a split bag needs a new directory")
            try:
                self.path.mkdir(parents=False, exist_ok=True)
            except OSError as exc:
                raise BagError(f"cannot create {self.path}: {exc.strerror}") from exc
        else:
            self.path = Path(path)
        self._piece = self._open_piece()

    def _open_piece(self) -> _Piece:
        path = self.path / piece_name(self.path, len(self._done)) if self.split else self.path
        piece = _Piece(path, self.compression, self._chunk_size, self._run_metadata)
        for topic, entry in self._topics.items():
            piece.add_channel(topic, entry)
        return piece

    def add_topic(self, topic: str, type_name: str, qos: QosSpec, *, definition: str | None = None) -> None:
        """Declare a topic; ``definition`` defaults to the complete ros2msg text of the type."""
        if topic in self._topics:
            return
        entry = _Topic(type_name, qos, definition if definition is not None else full_definition(type_name),
                       type_hash(type_name))
        self._topics[topic] = entry
        self._guard(self._piece.add_channel, topic, entry)

    def write(self, topic: str, log_time_ns: int, data: bytes, *, publish_time_ns: int | None = None) -> None:
        """Append one serialized message; ``log_time_ns`` is sim time.

        Raises
        ------
        BagError
            Unknown topic, or the file cannot be written (disk full, file-size limit); after
            that the bag takes nothing more and :meth:`close` leaves what was written.
        """
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f"topic {topic!r} was not added to the bag")
        if self._failed or self._closed:
            raise BagError(f"{self.path} is {'closed' if self._closed else 'no longer writable'}")
        if self._span.first_ns is None:
            self._piece_start_ns = log_time_ns
        if self.split and self._piece.span.total and self._full(log_time_ns, len(data)):
            self._guard(self._roll_over, log_time_ns)
        self._guard(self._piece.write, topic, log_time_ns,
                    log_time_ns if publish_time_ns is None else publish_time_ns, data)
        entry.count += 1
        self._span.add(topic, log_time_ns)

    def write_rows(self, batch: Sequence[TopicRows]) -> None:
        """Append many serialized messages at once (:class:`TopicRows`), ordered by their
        ``sample`` and, within a sample, by their place in ``batch``: the same bag as
        :meth:`write` called for each in that order, at array speed.

        Raises
        ------
        BagError
            As :meth:`write` does.
        """
        batch = list(batch)
        for entry in batch:
            if entry.topic not in self._topics:
                raise BagError(f"topic {entry.topic!r} was not added to the bag")
        if self._failed or self._closed:
            raise BagError(f"{self.path} is {'closed' if self._closed else 'no longer writable'}")
        if self.split:  # pieces end at a message: the plain path decides where
            order = sorted(((int(s), k, i) for k, e in enumerate(batch) for i, s in enumerate(e.sample)))
            for _, k, i in order:
                entry = batch[k]
                self.write(entry.topic, int(entry.log_time_ns[i]), entry.rows[i].tobytes())
            return
        present = [e for e in batch if len(e.rows)]
        if not present:
            return
        if self._span.first_ns is None:
            self._piece_start_ns = min(int(e.log_time_ns[np.argmin(e.sample)]) for e in present)
        self._guard(self._piece.write_rows, present)
        for entry in present:
            self._topics[entry.topic].count += len(entry.rows)
            self._span.add_many(entry.topic, len(entry.rows), int(entry.log_time_ns.min()),
                                int(entry.log_time_ns.max()))

    def _full(self, log_time_ns: int, size: int) -> bool:
        piece = self._piece
        if self.max_bag_size and piece.size_estimate + size + MESSAGE_RECORD_OVERHEAD > self.max_bag_size:
            return True
        return bool(self.max_duration_ns) and log_time_ns >= self._piece_start_ns + self.max_duration_ns

    def _roll_over(self, log_time_ns: int) -> None:
        if self.max_duration_ns and log_time_ns >= self._piece_start_ns + self.max_duration_ns:
            periods = (log_time_ns - self._piece_start_ns) // self.max_duration_ns
            self._piece_start_ns += periods * self.max_duration_ns
        self._piece.close(self._topics)
        self._done.append((self._piece.path.name, self._piece.span))
        self._write_directory_metadata()
        self._piece = self._open_piece()

    def _guard(self, action: Callable[..., object], *args: object) -> None:
        """Run a file operation; an OS error (disk full, file-size limit) becomes a BagError
        and ends writing, keeping what is on disk."""
        try:
            action(*args)
        except OSError as exc:
            self._failed = True
            raise BagError(f"cannot write {self._piece.path}: {exc.strerror or exc}; "
                           "what was written before is kept (rrrobot info recovers it)") from exc

    def _write_directory_metadata(self) -> None:
        info = {"rosbag2_bagfile_information": bag_metadata(self._topics, self._done, self._span)}
        temporary = self.path / f"{DIRECTORY_METADATA}.tmp"
        temporary.write_text(yaml.safe_dump(info, sort_keys=False))
        os.replace(temporary, self.path / DIRECTORY_METADATA)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return {topic: entry.count for topic, entry in self._topics.items()}

    def flush(self) -> None:
        """Push every complete chunk written so far to the operating system (a crash then
        loses at most the chunk being filled)."""
        if not self._failed and not self._closed:
            self._guard(self._piece.file.flush)

    def close(self) -> None:
        """Write the rosbag2 metadata record and the summary, and close the file (after a
        write error: only close it, keeping what reached the disk)."""
        if self._closed:
            return
        self._closed = True
        if self._failed:
            with contextlib.suppress(OSError):  # already reported; the rest is on disk
                self._piece.file.close()
            return
        self._guard(self._piece.close, self._topics)
        if self.split:
            self._done.append((self._piece.path.name, self._piece.span))
            self._guard(self._write_directory_metadata)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
