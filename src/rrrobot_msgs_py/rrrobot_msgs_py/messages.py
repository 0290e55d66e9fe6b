"""The stack's messages as frozen dataclasses with a CDR codec, free of rclpy.

The same bytes go into offline bags, onto DDS (rclpy publishes and receives them raw) and
into live recordings, so an offline run and a live run can be compared byte for byte. The
tests check the encoding against rclpy's own serializer.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass, field
from typing import ClassVar, Protocol, TypeVar

from rrrobot_msgs_py.cdr import ENCAPSULATION, CdrError, CdrReader, CdrWriter

UNKNOWN_COVARIANCE = (-1.0,) + (0.0,) * 8
"""sensor_msgs/Imu convention: covariance[0] = -1 marks the quantity as not provided."""


class Message(Protocol):
    TYPE: ClassVar[str]

    def encode(self) -> bytes: ...


M = TypeVar("M", bound="Message")


@dataclass(frozen=True)
class JointStateMsg:
    """sensor_msgs/msg/JointState (rad, rad/s, N m)."""

    TYPE: ClassVar[str] = "sensor_msgs/msg/JointState"
    stamp_ns: int
    name: tuple[str, ...]
    position: tuple[float, ...] = ()
    velocity: tuple[float, ...] = ()
    effort: tuple[float, ...] = ()
    frame_id: str = ""

    def encode(self) -> bytes:
        layout = _JOINT_STATE_LAYOUTS.get((self.frame_id, self.name, len(self.position),
                                           len(self.velocity), len(self.effort)))
        if layout is None:
            layout = _joint_state_layout(self.frame_id, self.name, len(self.position),
                                         len(self.velocity), len(self.effort))
        opening, tail = layout
        sec, nanosec = divmod(self.stamp_ns, 1_000_000_000)
        return b"".join((ENCAPSULATION, _STAMP.pack(sec, nanosec), opening, tail.pack(
            len(self.position), *self.position, len(self.velocity), *self.velocity,
            len(self.effort), *self.effort)))

    def write(self, w: CdrWriter) -> None:
        w.time(self.stamp_ns)
        w.string(self.frame_id)
        w.string_sequence(self.name)
        w.float64_sequence(self.position)
        w.float64_sequence(self.velocity)
        w.float64_sequence(self.effort)

    @classmethod
    def decode(cls, data: bytes | memoryview) -> JointStateMsg:
        if isinstance(data, bytes) and data.startswith(_LITTLE_ENDIAN):
            for opening, frame, names in _JOINT_STATE_OPENINGS:
                if data.startswith(opening, _OPENING_AT):
                    try:
                        return cls._decode_after(data, frame, names, _OPENING_AT + len(opening))
                    except struct.error:
                        break  # truncated: the general reader says where
        r = CdrReader(data)
        stamp = r.time()
        frame = r.string()
        msg = cls(stamp, r.string_sequence(), r.float64_sequence(), r.float64_sequence(),
                  r.float64_sequence(), frame)
        if isinstance(data, bytes):
            _remember_opening(frame, msg.name)
        return msg

    @classmethod
    def _decode_after(cls, data: bytes, frame: str, names: tuple[str, ...], offset: int) -> JointStateMsg:
        """The float sequences after a known opening (frame id and names) that ends at ``offset``."""
        sequences = []
        for _ in range(3):
            offset += -(offset - 4) % 4
            (count,) = _U32.unpack_from(data, offset)
            offset += 4
            if count:
                offset += -(offset - 4) % 8
                sequences.append(_doubles(count).unpack_from(data, offset))
                offset += 8 * count
            else:
                sequences.append(())
        sec, nanosec = _STAMP.unpack_from(data, 4)
        return cls(sec * 1_000_000_000 + nanosec, names, sequences[0], sequences[1], sequences[2], frame)

    def by_name(self, field_name: str) -> dict[str, float]:
        """One of position/velocity/effort keyed by joint name (missing entries left out)."""
        values = getattr(self, field_name)
        return dict(zip(self.name, values, strict=False))


# The messages of one stream share their opening (frame id, joint names) and their layout: the
# stack's hot path encodes and decodes JointState through a cache of both instead of field by
# field (a third of the time), with the same bytes and values as the general codec (tested).
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time, right after the encapsulation header
_OPENING_AT = len(ENCAPSULATION) + _STAMP.size
_LITTLE_ENDIAN = ENCAPSULATION[:2]
_U32 = struct.Struct("<I")
_JointStateKey = tuple[str, tuple[str, ...], int, int, int]
_JOINT_STATE_LAYOUTS: dict[_JointStateKey, tuple[bytes, struct.Struct]] = {}
_JOINT_STATE_OPENINGS: list[tuple[bytes, str, tuple[str, ...]]] = []
_LAYOUT_LIMIT = 16
"""Layouts and openings kept: a process sees a handful (states, commands, references)."""


@functools.lru_cache(maxsize=64)
def _doubles(count: int) -> struct.Struct:
    return struct.Struct(f"<{count}d")


def _opening(frame: str, names: tuple[str, ...]) -> bytes:
    """The CDR of frame id and names, as they follow the stamp."""
    w = CdrWriter()
    w.time(0)
    w.string(frame)
    w.string_sequence(names)
    return w.getvalue()[_OPENING_AT:]


def _joint_state_layout(frame: str, names: tuple[str, ...], positions: int, velocities: int,
                        efforts: int) -> tuple[bytes, struct.Struct]:
    """The opening and a struct for the three (count, doubles) sequences with their padding."""
    opening = _opening(frame, names)
    offset = _OPENING_AT + len(opening)
    fmt = "<"
    for count in (positions, velocities, efforts):
        pad = -(offset - 4) % 4
        fmt += f"{pad}xI" if pad else "I"
        offset += pad + 4
        if count:
            pad = -(offset - 4) % 8
            fmt += f"{pad}x{count}d" if pad else f"{count}d"
            offset += pad + 8 * count
    layout = (opening, struct.Struct(fmt))
    if len(_JOINT_STATE_LAYOUTS) < _LAYOUT_LIMIT:
        _JOINT_STATE_LAYOUTS[(frame, names, positions, velocities, efforts)] = layout
    return layout


def _remember_opening(frame: str, names: tuple[str, ...]) -> None:
    if len(_JOINT_STATE_OPENINGS) < _LAYOUT_LIMIT:
        _JOINT_STATE_OPENINGS.append((_opening(frame, names), frame, names))


class _StringsThenDoubles:
    """The layout cache of a message that is a stamp, strings (frame ids), then a fixed
    number of doubles (Imu, Odometry)."""

    def __init__(self, count: int) -> None:
        self.tail = struct.Struct(f"<{count}d")
        self.openings: dict[tuple[str, ...], bytes] = {}

    def opening(self, strings: tuple[str, ...]) -> bytes:
        """The strings' CDR and the padding before the doubles."""
        opening = self.openings.get(strings)
        if opening is None:
            w = CdrWriter()
            w.time(0)
            for text in strings:
                w.string(text)
            w.float64(0.0)  # aligns it; the double itself is cut off
            opening = w.getvalue()[_OPENING_AT:-8]
            if len(self.openings) < _LAYOUT_LIMIT:
                self.openings[strings] = opening
        return opening

    def encode(self, stamp_ns: int, strings: tuple[str, ...], *values: float) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        return b"".join((ENCAPSULATION, _STAMP.pack(sec, nanosec), self.opening(strings),
                         self.tail.pack(*values)))

    def decode(self, data: bytes | memoryview) -> tuple[int, tuple[str, ...], tuple[float, ...]] | None:
        """(stamp, strings, doubles) of bytes with a known opening; None: read field by field."""
        if not isinstance(data, bytes) or not data.startswith(_LITTLE_ENDIAN):
            return None
        for strings, opening in self.openings.items():
            if data.startswith(opening, _OPENING_AT):
                try:
                    values = self.tail.unpack_from(data, _OPENING_AT + len(opening))
                except struct.error:
                    return None  # truncated: the general reader says where
                sec, nanosec = _STAMP.unpack_from(data, 4)
                return sec * 1_000_000_000 + nanosec, strings, values
        return None


_IMU_LAYOUT = _StringsThenDoubles(4 + 9 + 3 + 9 + 3 + 9)
_ODOMETRY_LAYOUT = _StringsThenDoubles(3 + 4 + 36 + 3 + 3 + 36)


@dataclass(frozen=True)
class ImuMsg:
    """sensor_msgs/msg/Imu: orientation (x, y, z, w), rates in rad/s, accelerations m/s^2."""

    TYPE: ClassVar[str] = "sensor_msgs/msg/Imu"
    stamp_ns: int
    frame_id: str
    orientation: tuple[float, float, float, float]
    angular_velocity: tuple[float, float, float]
    orientation_covariance: tuple[float, ...] = (0.0,) * 9
    angular_velocity_covariance: tuple[float, ...] = (0.0,) * 9
    linear_acceleration: tuple[float, float, float] = (0.0, 0.0, 0.0)
    linear_acceleration_covariance: tuple[float, ...] = UNKNOWN_COVARIANCE

    def encode(self) -> bytes:
        return _IMU_LAYOUT.encode(
            self.stamp_ns, (self.frame_id,), *self.orientation, *self.orientation_covariance,
            *self.angular_velocity, *self.angular_velocity_covariance, *self.linear_acceleration,
            *self.linear_acceleration_covariance)

    def write(self, w: CdrWriter) -> None:
        w.time(self.stamp_ns)
        w.string(self.frame_id)
        w.float64_array(self.orientation)
        w.float64_array(self.orientation_covariance)
        w.float64_array(self.angular_velocity)
        w.float64_array(self.angular_velocity_covariance)
        w.float64_array(self.linear_acceleration)
        w.float64_array(self.linear_acceleration_covariance)

    @classmethod
    def decode(cls, data: bytes | memoryview) -> ImuMsg:
        known = _IMU_LAYOUT.decode(data)
        if known is not None:
            stamp, (frame,), v = known
            return cls(stamp, frame, (v[0], v[1], v[2], v[3]), (v[13], v[14], v[15]), v[4:13],
                       v[16:25], (v[25], v[26], v[27]), v[28:37])
        r = CdrReader(data)
        stamp, frame = r.time(), r.string()
        qx, qy, qz, qw = r.float64_array(4)
        orientation_cov = r.float64_array(9)
        wx, wy, wz = r.float64_array(3)
        rate_cov = r.float64_array(9)
        ax, ay, az = r.float64_array(3)
        acc_cov = r.float64_array(9)
        _IMU_LAYOUT.opening((frame,))
        return cls(stamp, frame, (qx, qy, qz, qw), (wx, wy, wz), orientation_cov, rate_cov,
                   (ax, ay, az), acc_cov)


@dataclass(frozen=True)
class OdometryMsg:
    """nav_msgs/msg/Odometry: pose in ``frame_id``, twist in ``child_frame_id`` (SI units)."""

    TYPE: ClassVar[str] = "nav_msgs/msg/Odometry"
    stamp_ns: int
    frame_id: str
    child_frame_id: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    pose_covariance: tuple[float, ...]
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]
    twist_covariance: tuple[float, ...]

    def encode(self) -> bytes:
        return _ODOMETRY_LAYOUT.encode(
            self.stamp_ns, (self.frame_id, self.child_frame_id), *self.position, *self.orientation,
            *self.pose_covariance, *self.linear, *self.angular, *self.twist_covariance)

    def write(self, w: CdrWriter) -> None:
        w.time(self.stamp_ns)
        w.string(self.frame_id)
        w.string(self.child_frame_id)
        w.float64_array(self.position)
        w.float64_array(self.orientation)
        w.float64_array(self.pose_covariance)
        w.float64_array(self.linear)
        w.float64_array(self.angular)
        w.float64_array(self.twist_covariance)

    @classmethod
    def decode(cls, data: bytes | memoryview) -> OdometryMsg:
        known = _ODOMETRY_LAYOUT.decode(data)
        if known is not None:
            stamp, (frame, child), v = known
            return cls(stamp, frame, child, (v[0], v[1], v[2]), (v[3], v[4], v[5], v[6]), v[7:43],
                       (v[43], v[44], v[45]), (v[46], v[47], v[48]), v[49:85])
        r = CdrReader(data)
        stamp, frame, child = r.time(), r.string(), r.string()
        x, y, z = r.float64_array(3)
        qx, qy, qz, qw = r.float64_array(4)
        pose_cov = r.float64_array(36)
        vx, vy, vz = r.float64_array(3)
        wx, wy, wz = r.float64_array(3)
        _ODOMETRY_LAYOUT.opening((frame, child))
        return cls(stamp, frame, child, (x, y, z), (qx, qy, qz, qw), pose_cov, (vx, vy, vz),
                   (wx, wy, wz), r.float64_array(36))


@dataclass(frozen=True)
class ClockMsg:
    """rosgraph_msgs/msg/Clock."""

    TYPE: ClassVar[str] = "rosgraph_msgs/msg/Clock"
    stamp_ns: int

    def encode(self) -> bytes:
        return ENCAPSULATION + _STAMP.pack(*divmod(self.stamp_ns, 1_000_000_000))

    def write(self, w: CdrWriter) -> None:
        w.time(self.stamp_ns)

    @classmethod
    def decode(cls, data: bytes | memoryview) -> ClockMsg:
        return cls(CdrReader(data).time())


@dataclass(frozen=True)
class StringMsg:
    """std_msgs/msg/String."""

    TYPE: ClassVar[str] = "std_msgs/msg/String"
    data: str

    def encode(self) -> bytes:
        w = CdrWriter()
        w.string(self.data)
        return w.getvalue()

    @classmethod
    def decode(cls, data: bytes | memoryview) -> StringMsg:
        return cls(CdrReader(data).string())


@dataclass(frozen=True)
class DiagnosticStatusMsg:
    """diagnostic_msgs/msg/DiagnosticStatus: level 0 OK, 1 WARN, 2 ERROR, 3 STALE."""

    OK: ClassVar[int] = 0
    WARN: ClassVar[int] = 1
    ERROR: ClassVar[int] = 2
    STALE: ClassVar[int] = 3
    level: int
    name: str
    message: str
    hardware_id: str = "rrrobot"
    values: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class DiagnosticArrayMsg:
    """diagnostic_msgs/msg/DiagnosticArray."""

    TYPE: ClassVar[str] = "diagnostic_msgs/msg/DiagnosticArray"
    stamp_ns: int
    status: tuple[DiagnosticStatusMsg, ...] = field(default_factory=tuple)
    frame_id: str = ""

    def encode(self) -> bytes:
        w = CdrWriter()
        w.time(self.stamp_ns)
        w.string(self.frame_id)
        w.uint32(len(self.status))
        for s in self.status:
            w.uint8(s.level)
            w.string(s.name)
            w.string(s.message)
            w.string(s.hardware_id)
            w.uint32(len(s.values))
            for key, value in s.values:
                w.string(key)
                w.string(value)
        return w.getvalue()

    @classmethod
    def decode(cls, data: bytes | memoryview) -> DiagnosticArrayMsg:
        r = CdrReader(data)
        stamp, frame = r.time(), r.string()
        statuses = []
        for _ in range(r.uint32()):
            level = r.uint8()
            name, message, hardware = r.string(), r.string(), r.string()
            values = tuple((r.string(), r.string()) for _ in range(r.uint32()))
            statuses.append(DiagnosticStatusMsg(level, name, message, hardware, values))
        return cls(stamp, tuple(statuses), frame)


Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]
ColorRGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class PoseStampedMsg:
    """geometry_msgs/msg/PoseStamped: position (m) and orientation (x, y, z, w) in ``frame_id``."""

    TYPE: ClassVar[str] = "geometry_msgs/msg/PoseStamped"
    stamp_ns: int
    frame_id: str
    position: Vector3
    orientation: Quaternion

    def encode(self) -> bytes:
        w = CdrWriter()
        w.time(self.stamp_ns)
        w.string(self.frame_id)
        w.float64_array(self.position)
        w.float64_array(self.orientation)
        return w.getvalue()

    @classmethod
    def decode(cls, data: bytes | memoryview) -> PoseStampedMsg:
        r = CdrReader(data)
        stamp, frame = r.time(), r.string()
        x, y, z = r.float64_array(3)
        qx, qy, qz, qw = r.float64_array(4)
        return cls(stamp, frame, (x, y, z), (qx, qy, qz, qw))


@dataclass(frozen=True)
class MarkerMsg:
    """visualization_msgs/msg/Marker, the fields RViz and Foxglove draw primitives from.

    Textures, UV coordinates and mesh files are written empty; decoding checks and skips them.
    ``points`` are in the marker's frame after ``pose`` (m); ``color`` is RGBA in 0..1.
    """

    ARROW: ClassVar[int] = 0
    SPHERE: ClassVar[int] = 2
    CYLINDER: ClassVar[int] = 3
    LINE_STRIP: ClassVar[int] = 4
    LINE_LIST: ClassVar[int] = 5
    TEXT_VIEW_FACING: ClassVar[int] = 9
    ADD: ClassVar[int] = 0
    DELETEALL: ClassVar[int] = 3
    stamp_ns: int
    frame_id: str
    ns: str
    id: int
    type: int
    action: int = 0
    position: Vector3 = (0.0, 0.0, 0.0)
    orientation: Quaternion = (0.0, 0.0, 0.0, 1.0)
    scale: Vector3 = (1.0, 1.0, 1.0)
    color: ColorRGBA = (1.0, 1.0, 1.0, 1.0)
    lifetime_ns: int = 0
    frame_locked: bool = False
    points: tuple[Vector3, ...] = ()
    colors: tuple[ColorRGBA, ...] = ()
    text: str = ""

    def write(self, w: CdrWriter) -> None:
        w.time(self.stamp_ns)
        w.string(self.frame_id)
        w.string(self.ns)
        w.int32(self.id)
        w.int32(self.type)
        w.int32(self.action)
        w.float64_array(self.position)
        w.float64_array(self.orientation)
        w.float64_array(self.scale)
        w.float32_array(self.color)
        w.time(self.lifetime_ns)
        w.uint8(int(self.frame_locked))
        # geometry_msgs/Point and std_msgs/ColorRGBA are runs of one primitive: a sequence of
        # them is one flat array after its count (the paths' thousands of points in one pack).
        w.uint32(len(self.points))
        w.float64_array([v for point in self.points for v in point])
        w.uint32(len(self.colors))
        w.float32_array([v for color in self.colors for v in color])
        w.string("")  # texture_resource
        w.time(0)  # texture: sensor_msgs/CompressedImage header, format, data
        w.string("")
        w.string("")
        w.uint32(0)
        w.uint32(0)  # uv_coordinates
        w.string(self.text)
        w.string("")  # mesh_resource
        w.string("")  # mesh_file: filename, data
        w.uint32(0)
        w.uint8(0)  # mesh_use_embedded_materials

    @classmethod
    def read(cls, r: CdrReader) -> MarkerMsg:
        stamp, frame, ns = r.time(), r.string(), r.string()
        marker_id, marker_type, action = r.int32(), r.int32(), r.int32()
        x, y, z = r.float64_array(3)
        qx, qy, qz, qw = r.float64_array(4)
        sx, sy, sz = r.float64_array(3)
        cr, cg, cb, ca = r.float32_array(4)
        lifetime = r.time()
        frame_locked = bool(r.uint8())
        flat = r.float64_array(3 * r.uint32())
        points = tuple(_vector3(flat[i:i + 3]) for i in range(0, len(flat), 3))
        flat = r.float32_array(4 * r.uint32())
        colors = tuple(_rgba(flat[i:i + 4]) for i in range(0, len(flat), 4))
        r.string()  # texture_resource
        r.time()
        r.string()
        r.string()
        r.uint8_sequence()
        for _ in range(r.uint32()):  # uv_coordinates
            r.float32_array(2)
        text = r.string()
        r.string()  # mesh_resource
        r.string()
        r.uint8_sequence()
        r.uint8()
        return cls(stamp, frame, ns, marker_id, marker_type, action, (x, y, z), (qx, qy, qz, qw),
                   (sx, sy, sz), (cr, cg, cb, ca), lifetime, frame_locked, points, colors, text)


def _vector3(values: tuple[float, ...]) -> Vector3:
    return (values[0], values[1], values[2])


def _rgba(values: tuple[float, ...]) -> ColorRGBA:
    return (values[0], values[1], values[2], values[3])


@dataclass(frozen=True)
class MarkerArrayMsg:
    """visualization_msgs/msg/MarkerArray."""

    TYPE: ClassVar[str] = "visualization_msgs/msg/MarkerArray"
    markers: tuple[MarkerMsg, ...]

    def encode(self) -> bytes:
        w = CdrWriter()
        w.uint32(len(self.markers))
        for marker in self.markers:
            marker.write(w)
        return w.getvalue()

    @classmethod
    def decode(cls, data: bytes | memoryview) -> MarkerArrayMsg:
        r = CdrReader(data)
        return cls(tuple(MarkerMsg.read(r) for _ in range(r.uint32())))


MESSAGE_CLASSES: dict[str, type] = {
    cls.TYPE: cls
    for cls in (JointStateMsg, ImuMsg, OdometryMsg, ClockMsg, StringMsg, DiagnosticArrayMsg,
                PoseStampedMsg, MarkerArrayMsg)
}
"""Message type name -> dataclass with ``decode``."""


def decode(type_name: str, data: bytes | memoryview) -> object:
    """Decode ``data`` as ``type_name``.

    Raises
    ------
    CdrError
        For an unsupported type or bytes that do not decode.
    """
    cls = MESSAGE_CLASSES.get(type_name)
    if cls is None:
        raise CdrError(f"no decoder for message type {type_name!r}")
    try:
        return cls.decode(data)  # type: ignore[attr-defined]
    except (UnicodeDecodeError, ValueError) as exc:
        raise CdrError(f"cannot decode {type_name}: {exc}") from exc
