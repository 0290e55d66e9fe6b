"""Plain little-endian CDR (XCDR1), the encoding rmw_fastrtps puts on the wire and rosbag2
stores: a 4-byte encapsulation header, then fields aligned to their own size relative to the
end of that header; strings as uint32 length (with the NUL) + bytes + NUL; sequences as a
uint32 count + elements; fixed arrays without a count.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options

_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_F64 = struct.Struct("<d")


class CdrError(ValueError):
    """Bytes that do not decode as the expected message (truncated or foreign)."""


class CdrWriter:
    """Appends CDR fields to a buffer."""

    def __init__(self) -> None:
        self._buffer = bytearray(ENCAPSULATION)
        self.float64_arrays: list[tuple[int, int]] = []
        """(offset, count) of each float64 array written, in order: where rrrobot_msgs_py.bulk
        puts the values of many messages of one layout."""

    def _align(self, size: int) -> None:
        pad = -(len(self._buffer) - 4) % size
        if pad:
            self._buffer.extend(b"\x00" * pad)

    def uint8(self, value: int) -> None:
        self._buffer.append(value & 0xFF)

    def uint32(self, value: int) -> None:
        self._align(4)
        self._buffer.extend(_U32.pack(value))

    def int32(self, value: int) -> None:
        self._align(4)
        self._buffer.extend(_I32.pack(value))

    def float64(self, value: float) -> None:
        self._align(8)
        self._buffer.extend(_F64.pack(value))

    def float32_array(self, values: Sequence[float]) -> None:
        """A fixed-size array (no count)."""
        if values:
            self._align(4)
            self._buffer.extend(struct.pack(f"<{len(values)}f", *values))

    def float64_array(self, values: Sequence[float]) -> None:
        """A fixed-size array (no count)."""
        if values:
            self._align(8)
            self.float64_arrays.append((len(self._buffer), len(values)))
            self._buffer.extend(struct.pack(f"<{len(values)}d", *values))

    def float64_sequence(self, values: Sequence[float]) -> None:
        self.uint32(len(values))
        self.float64_array(values)

    def string(self, value: str) -> None:
        data = value.encode()
        self.uint32(len(data) + 1)
        self._buffer.extend(data)
        self._buffer.append(0)

    def string_sequence(self, values: Sequence[str]) -> None:
        self.uint32(len(values))
        for value in values:
            self.string(value)

    def time(self, nanoseconds: int) -> None:
        """builtin_interfaces/Time from integer nanoseconds."""
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        self.int32(sec)
        self.uint32(nanosec)

    def getvalue(self) -> bytes:
        return bytes(self._buffer)


class CdrReader:
    """Reads CDR fields in order; every read checks the bounds."""

    def __init__(self, data: bytes | memoryview) -> None:
        self._data = memoryview(data)
        if len(self._data) < 4 or bytes(self._data[:2]) != ENCAPSULATION[:2]:
            raise CdrError("not a little-endian CDR payload")
        self._pos = 4

    def _take(self, size: int, align: int) -> memoryview:
        self._pos += -(self._pos - 4) % align
        end = self._pos + size
        if end > len(self._data):
            raise CdrError(f"message truncated: need {end} bytes, have {len(self._data)}")
        view = self._data[self._pos:end]
        self._pos = end
        return view

    def uint8(self) -> int:
        return self._take(1, 1)[0]

    def uint32(self) -> int:
        return int(_U32.unpack(self._take(4, 4))[0])

    def int32(self) -> int:
        return int(_I32.unpack(self._take(4, 4))[0])

    def float64(self) -> float:
        return float(_F64.unpack(self._take(8, 8))[0])

    def float32_array(self, count: int) -> tuple[float, ...]:
        if count == 0:
            return ()
        return struct.unpack(f"<{count}f", self._take(4 * count, 4))

    def uint8_sequence(self) -> bytes:
        return bytes(self._take(self.uint32(), 1))

    def float64_array(self, count: int) -> tuple[float, ...]:
        if count == 0:
            return ()
        return struct.unpack(f"<{count}d", self._take(8 * count, 8))

    def float64_sequence(self) -> tuple[float, ...]:
        return self.float64_array(self.uint32())

    def string(self) -> str:
        size = self.uint32()
        if size == 0:
            return ""
        raw = bytes(self._take(size, 1))
        try:
            return raw[:-1].decode()
        except UnicodeDecodeError as exc:
            raise CdrError(f"string is not UTF-8 ({exc.reason} at byte {exc.start})") from exc

    def string_sequence(self) -> tuple[str, ...]:
        return tuple(self.string() for _ in range(self.uint32()))

    def time(self) -> int:
        sec = self.int32()
        return sec * 1_000_000_000 + self.uint32()


def shift_leading_time(data: bytes, offset_ns: int) -> bytes:
    """``data`` with the builtin_interfaces/Time that opens it moved by ``offset_ns``: the stamp
    of a message that starts with a std_msgs/Header, or a rosgraph_msgs/Clock's time.

    Raises
    ------
    CdrError
        If ``data`` is not little-endian CDR or is too short to hold a time.
    """
    sec, nanosec = divmod(CdrReader(data).time() + offset_ns, 1_000_000_000)
    return data[:4] + _I32.pack(sec) + _U32.pack(nanosec) + data[12:]
