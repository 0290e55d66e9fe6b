"""Many messages into an MCAP chunk stream at once, byte for byte as one ``add_message`` call
each would write them.

``mcap.writer.Writer.add_message`` costs several microseconds of Python per message (a record
object, struct packing, index tuples); a run of the simulator has hundreds of thousands. Here
the message records of a whole batch are laid out with numpy (every message of a topic has
the same size), cut into chunks where the writer would cut them (after the message that takes
the open chunk past ``chunk_size``), and handed to the writer's own chunk builder, which then
compresses, indexes and summarizes them as usual. The writer's builder and statistics are
private attributes of ``mcap`` (pinned in requirements.txt); src/rrrobot_bags/test/test_bag.py checks
that a bulk bag is the same file as the one written message by message.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.records import MessageIndex
from mcap.writer import Writer
from numpy.typing import NDArray

MESSAGE_OPCODE = 0x05
MESSAGE_INDEX_OPCODE = 0x07
MESSAGE_HEADER = 31
"""Opcode (1), record length (8), channel id (2), sequence (4), log and publish time (8 each)."""


@dataclass(frozen=True)
class ChannelRows:
    """Messages of one channel: ``rows[i]`` is the data of message i (all the same size),
    logged and published at ``log_time_ns[i]`` with ``sequence[i]``; ``sample[i]`` orders it
    among the batch's messages (see :func:`add_messages`)."""

    channel_id: int
    sample: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]
    sequence: NDArray[np.int64]
    rows: NDArray[np.uint8]


class _ArrayMessageIndex(MessageIndex):  # type: ignore[misc]  # mcap is untyped
    """A MessageIndex whose (log time, offset) pairs are arrays (``blocks``), written in one
    piece; pairs the builder appends to ``records`` one by one come after them."""

    def __init__(self, channel_id: int) -> None:
        super().__init__(channel_id=channel_id, records=[])
        self.blocks: list[NDArray[np.uint64]] = []

    def add(self, pairs: NDArray[np.uint64]) -> None:
        if self.records:  # messages added one by one since the last block come first
            self.blocks.append(np.array(self.records, dtype="<u8").reshape(-1, 2))
            self.records.clear()
        self.blocks.append(pairs)

    def write(self, stream: RecordBuilder) -> None:
        pairs = np.concatenate([*self.blocks, np.array(self.records, dtype="<u8").reshape(-1, 2)])
        stream.start_record(MESSAGE_INDEX_OPCODE)
        stream.write2(self.channel_id)
        stream.write4(pairs.size * 8)
        stream.write(np.ascontiguousarray(pairs, dtype="<u8").tobytes())
        stream.finish_record()


def _records(channel: ChannelRows) -> NDArray[np.uint8]:
    """The MCAP message records of a channel's messages, one row each."""
    count, size = channel.rows.shape
    records = np.empty((count, MESSAGE_HEADER + size), dtype=np.uint8)
    records[:, 0] = MESSAGE_OPCODE
    records[:, 1:9] = np.full(count, size + MESSAGE_HEADER - 9, dtype="<u8").view(np.uint8).reshape(count, 8)
    records[:, 9:11] = np.full(count, channel.channel_id, dtype="<u2").view(np.uint8).reshape(count, 2)
    records[:, 11:15] = channel.sequence.astype("<u4").view(np.uint8).reshape(count, 4)
    times = channel.log_time_ns.astype("<u8").view(np.uint8).reshape(count, 8)
    records[:, 15:23] = times
    records[:, 23:31] = times
    records[:, 31:] = channel.rows
    return records


COMPILED_RECORDS_FROM = 20_000
"""Rows from which a channel's records are written by numba's loop (rrrobot_bags._scatter),
below by numpy and Python: a live recorder's half-second batch (about 100 rows a channel)
costs them 0.1 ms, where importing and loading numba would cost 0.8-1.5 s of CPU; a whole
run's channels (20,000 rows per 100 s at 200 Hz) repay the load."""


def _write_records(buffer: NDArray[np.uint8], starts: NDArray[np.int64], channel: ChannelRows) -> None:
    """Channel ``channel``'s message record i at ``buffer[starts[i]:]`` for every row i."""
    if len(channel.rows) >= COMPILED_RECORDS_FROM:
        from rrrobot_bags._scatter import write_records  # numba: only large batches pay for its import

        write_records(buffer, starts, MESSAGE_OPCODE, channel.channel_id, channel.sequence,
                      channel.log_time_ns, channel.rows)
        return
    records = _records(channel)
    size = records.shape[1]
    for start, record in zip(starts.tolist(), records, strict=True):
        buffer[start:start + size] = record


def add_messages(writer: Writer, chunk_size: int, channels: Sequence[ChannelRows]) -> None:
    """Add every message of ``channels`` to ``writer`` (chunked, ``chunk_size`` as the writer
    was made with), in the order of their ``sample`` and, within a sample, of ``channels``:
    the order consecutive ``add_message`` calls would have."""
    channels = [c for c in channels if len(c.rows)]
    if not channels:
        return
    sizes = np.concatenate([np.full(len(c.rows), MESSAGE_HEADER + c.rows.shape[1], np.int64)
                            for c in channels])
    which = np.concatenate([np.full(len(c.rows), k, np.int64) for k, c in enumerate(channels)])
    samples = np.concatenate([c.sample for c in channels])
    order = np.lexsort((which, samples))
    ends = np.cumsum(sizes[order])
    starts_in_order = ends - sizes[order]
    buffer = np.empty(int(ends[-1]), dtype=np.uint8)
    start_of = np.empty(len(order), np.int64)
    start_of[order] = starts_in_order
    first = 0
    first_starts = []
    for channel in channels:
        count = len(channel.rows)
        first_starts.append(int(start_of[first]))
        _write_records(buffer, start_of[first:first + count], channel)
        first += count
    channel_ids = np.array([c.channel_id for c in channels])[which[order]]
    log_times = np.concatenate([c.log_time_ns for c in channels])[order]
    private: Any = writer
    builder = private._Writer__chunk_builder
    statistics = private._Writer__statistics
    _count_statistics(statistics, channels, first_starts, log_times)
    position = 0
    total = len(order)
    while position < total:
        base = builder.count
        done_before = int(starts_in_order[position])
        # The writer closes a chunk after the message that takes it past chunk_size.
        past = np.searchsorted(ends[position:] - done_before + base, chunk_size, side="right")
        stop = min(total, position + int(past) + 1)
        _append(builder, buffer[done_before:int(ends[stop - 1])], channel_ids[position:stop],
                log_times[position:stop], starts_in_order[position:stop] - done_before + base)
        private._Writer__maybe_finalize_chunk()
        position = stop


def _count_statistics(statistics: Any, channels: Sequence[ChannelRows], first_starts: list[int],
                      log_times: NDArray[np.int64]) -> None:
    """The writer's statistics as add_message would count ``channels``, whose first messages
    are at ``first_starts`` in the batch."""
    first, last = int(log_times.min()), int(log_times.max())
    if statistics.message_count == 0:
        statistics.message_start_time = first
    else:
        statistics.message_start_time = min(first, statistics.message_start_time)
    statistics.message_end_time = max(last, statistics.message_end_time)
    # Counted in the order of each channel's first message, as add_message fills the dict.
    for k in np.argsort(first_starts, kind="stable").tolist():
        statistics.channel_message_counts[channels[k].channel_id] += len(channels[k].rows)
    statistics.message_count += len(log_times)


def _append(builder: Any, data: NDArray[np.uint8], channel_ids: NDArray[np.int64],
            log_times: NDArray[np.int64], offsets: NDArray[np.int64]) -> None:
    """Messages already serialized into the open chunk, as ChunkBuilder.add_message would."""
    first, last = int(log_times.min()), int(log_times.max())
    if builder.num_messages == 0:
        builder.message_start_time = first
    else:
        builder.message_start_time = min(builder.message_start_time, first)
    builder.message_end_time = max(builder.message_end_time, last)
    # Indexes in the order of each channel's first message, as the builder's dict fills.
    ids, first_seen = np.unique(channel_ids, return_index=True)
    for channel_id in ids[np.argsort(first_seen)].tolist():
        index = builder.message_indices.get(channel_id)
        if not isinstance(index, _ArrayMessageIndex):
            array_index = _ArrayMessageIndex(channel_id)
            array_index.records.extend(index.records if index else [])
            builder.message_indices[channel_id] = index = array_index
        mine = channel_ids == channel_id
        index.add(np.column_stack([log_times[mine], offsets[mine]]).astype("<u8"))
    builder.num_messages += len(channel_ids)
    builder.record_writer.write(data.tobytes())
