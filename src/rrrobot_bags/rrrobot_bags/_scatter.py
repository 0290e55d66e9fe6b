"""The one loop of rrrobot_bags.bulk that numpy cannot do without a huge index array: every
message record of a channel laid out in place in the batch's buffer, header and data."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py.numba_cache import njit


@njit(cache=True)
def _put(buffer: NDArray[np.uint8], at: int, value: int, size: int) -> None:
    """``value`` as a ``size``-byte little-endian unsigned integer at ``buffer[at:]``."""
    for b in range(size):
        buffer[at + b] = (value >> (8 * b)) & 0xFF


@njit(cache=True)
def write_records(buffer: NDArray[np.uint8], starts: NDArray[np.int64], opcode: int, channel_id: int,
                  sequence: NDArray[np.int64], log_time_ns: NDArray[np.int64],
                  rows: NDArray[np.uint8]) -> None:
    """MCAP message record i at ``buffer[starts[i]:]``: ``opcode``, the record's length (8
    bytes), ``channel_id`` (2), ``sequence[i]`` (4), ``log_time_ns[i]`` as log and publish
    time (8 each), then ``rows[i]``; all integers little-endian."""
    size = rows.shape[1]
    length = size + 22  # what follows the length: channel id, sequence, the two times, the data
    for i in range(rows.shape[0]):
        at = starts[i]
        buffer[at] = opcode
        _put(buffer, at + 1, length, 8)
        _put(buffer, at + 9, channel_id, 2)
        _put(buffer, at + 11, sequence[i], 4)
        _put(buffer, at + 15, log_time_ns[i], 8)
        _put(buffer, at + 23, log_time_ns[i], 8)
        for j in range(size):
            buffer[at + 31 + j] = rows[i, j]
