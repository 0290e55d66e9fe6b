"""Many messages of one layout encoded at once: the messages of one topic in a run share their
strings and sequence lengths, so their CDR bytes differ only in the stamp and the float64
arrays, at the same offsets in every message.

:func:`encode_rows` encodes the first message with its own encoder (the template, whose
CdrWriter says where each float64 array went), repeats it, and writes each message's stamp
and arrays into the copies with array assignments: the same bytes as encoding each message,
at the cost of a few array copies.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrobot_msgs_py.cdr import ENCAPSULATION, CdrWriter

NANOSECONDS = 1_000_000_000
STAMP_OFFSET = len(ENCAPSULATION)
"""Where builtin_interfaces/Time starts: every stamped message begins with its header."""


class Writable(Protocol):
    def write(self, w: CdrWriter) -> None: ...


def encode_rows(template: Writable, stamps_ns: NDArray[np.int64] | None,
                arrays: Sequence[ArrayLike | None]) -> NDArray[np.uint8]:
    """The CDR bytes of len(stamps_ns) messages shaped like ``template``, one row each.

    ``arrays[i]`` holds the values of the template's i-th float64 array (or sequence) for
    every message, shape (messages, its length), or None to keep the template's values
    (constant covariances, say). ``stamps_ns`` replaces the header stamp (None: a message
    without one; then the number of messages comes from the arrays).

    Raises
    ------
    ValueError
        If the arrays do not match the template's float64 arrays.
    """
    w = CdrWriter()
    template.write(w)
    data = np.frombuffer(w.getvalue(), dtype=np.uint8)
    slots = w.float64_arrays
    if len(arrays) != len(slots):
        raise ValueError(f"the template has {len(slots)} float64 arrays, got {len(arrays)} columns")
    count = len(stamps_ns) if stamps_ns is not None else next(
        len(np.asarray(a)) for a in arrays if a is not None)
    rows = np.tile(data, (count, 1))
    if stamps_ns is not None:
        seconds, nanoseconds = np.divmod(np.asarray(stamps_ns, dtype=np.int64), NANOSECONDS)
        rows[:, STAMP_OFFSET:STAMP_OFFSET + 4] = seconds.astype("<i4").view(np.uint8).reshape(count, 4)
        rows[:, STAMP_OFFSET + 4:STAMP_OFFSET + 8] = (
            nanoseconds.astype("<u4").view(np.uint8).reshape(count, 4))
    for (offset, length), values in zip(slots, arrays, strict=True):
        if values is None:
            continue
        block = np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype="<f8"), (count, length)))
        rows[:, offset:offset + 8 * length] = block.view(np.uint8).reshape(count, 8 * length)
    return rows
