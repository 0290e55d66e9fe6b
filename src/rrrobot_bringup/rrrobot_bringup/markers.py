"""The robot as RViz/Foxglove markers: state in, ``visualization_msgs/MarkerArray`` out. No ROS.

Everything is drawn in one frame, ``odom``, so a viewer without tf2 shows the whole scene:
``world`` (ground truth) and ``odom`` coincide at t = 0 (docs/interface.md), and drawing both tracks in
the frame where odometry starts makes its drift visible as the gap between them.

- The hull is the sphere of radius R about the body centre B. The rolling model gives B's
  position (``ground_truth``); the fixed-base models pivot in place, drawn with B at (0, 0, R)
  so the hull touches the floor z = 0 at the origin (a sphere turning about its centre stays
  tangent to the floor, so the picture is the rolling robot held in place).
- Attitude comes from the body joints of ``joint_states`` (every model publishes its own:
  roll and yaw, or yaw only, or roll, pitch and yaw), R = Rz(yaw)·Ry(pitch)·Rx(roll).
- Legs are arrows from the hips (0, ±b, 0) to the leg masses at hip + l(cos φ, 0, sin φ).
- Body axes are arrows along base_link's x (red), y (green), z (blue).
- Tracks are drawn on the floor: the ground-truth one is the contact point's path (the contact
  point is right below B), the odometry one is odom's (x, y). Each keeps a point only after
  moving ``path_spacing``, and halves its resolution when it reaches ``max_path_points``.
- Sim time is cut into periods of 1/``rate`` s; each period gives at most one frame, from the
  first sample in it. :meth:`RobotMarkers.wants` applies the same rule to each input stream
  before anything is decoded, so a reader sees every stream's first sample of each period
  (the same stamps on every stream, and a lost sample costs one frame, not the pairing).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from rrrobot_msgs_py import names
from rrrobot_msgs_py.conversions import legs_of
from rrrobot_msgs_py.messages import (
    ColorRGBA,
    JointStateMsg,
    MarkerArrayMsg,
    MarkerMsg,
    OdometryMsg,
    Quaternion,
    Vector3,
)
from rrrobot_msgs_py.parameters import ROBOT_MARKERS, SIMULATOR

NANOSECONDS = 1_000_000_000
BODY_JOINTS = (names.ROLL_JOINT, names.PITCH_JOINT, names.YAW_JOINT)
"""The passive body joints by attitude angle; a model that lacks one holds that angle at 0."""

HULL_COLOR: ColorRGBA = (0.75, 0.75, 0.8, 0.35)
AXLE_COLOR: ColorRGBA = (0.3, 0.3, 0.35, 1.0)
LEG_COLORS: tuple[ColorRGBA, ColorRGBA] = ((1.0, 0.55, 0.0, 1.0), (0.6, 0.2, 0.9, 1.0))
AXIS_COLORS: tuple[ColorRGBA, ColorRGBA, ColorRGBA] = (
    (0.9, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0), (0.1, 0.3, 0.95, 1.0))
GROUND_TRUTH_PATH_COLOR: ColorRGBA = (0.1, 0.7, 0.2, 1.0)
ODOM_PATH_COLOR: ColorRGBA = (0.15, 0.4, 1.0, 1.0)


class GeometryError(ValueError):
    """Robot dimensions that cannot be drawn (not positive and finite)."""


@dataclass(frozen=True)
class RobotGeometry:
    """Dimensions of docs/interface.md: hip offset b (m), leg length l (m), hull radius R (m)."""

    hip_offset: float = SIMULATOR["hip_offset"].default
    leg_length: float = SIMULATOR["leg_length"].default
    hull_radius: float = SIMULATOR["hip_offset"].default  # the hull's default radius is b

    def __post_init__(self) -> None:
        for key in ("hip_offset", "leg_length", "hull_radius"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise GeometryError(f"{key} must be a positive length in m, got {value}")

    @classmethod
    def from_parameters(cls, values: Mapping[str, object]) -> RobotGeometry:
        """From simulator parameters (names of docs/interface.md); the hull radius defaults to b.

        Raises
        ------
        GeometryError
            For a value that is not a positive number.
        """
        def length(key: str, default: float) -> float:
            value = values.get(key, default)
            try:
                return float(value)  # type: ignore[arg-type]
            except (TypeError, ValueError) as exc:
                raise GeometryError(f"{key} must be a length in m, got {value!r}") from exc

        hip_offset = length("hip_offset", cls.hip_offset)
        radius = length("hull_radius", 0.0) or hip_offset
        return cls(hip_offset, length("leg_length", cls.leg_length), radius)


@dataclass(frozen=True)
class BodyState:
    """What one frame shows: B in odom (m), attitude (rad), leg angles φ1, φ2 (rad)."""

    position: Vector3
    roll: float
    pitch: float
    yaw: float
    legs: tuple[float, float]


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> Quaternion:
    """(x, y, z, w) of Rz(yaw)·Ry(pitch)·Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """The rotation a then b in body axes (a·b), quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotate(q: Quaternion, v: Vector3) -> Vector3:
    """v rotated by q."""
    x, y, z, w = q
    tx = 2 * (y * v[2] - z * v[1])
    ty = 2 * (z * v[0] - x * v[2])
    tz = 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty,
            v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


def _add(a: Vector3, b: Vector3) -> Vector3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


_X_TO_Y = quaternion_from_euler(0.0, 0.0, math.pi / 2)
_X_TO_Z = quaternion_from_euler(0.0, -math.pi / 2, 0.0)
_Z_TO_Y = quaternion_from_euler(-math.pi / 2, 0.0, 0.0)


def hip_positions(geometry: RobotGeometry, state: BodyState) -> tuple[Vector3, Vector3]:
    """Hips of leg 1 (0, +b, 0) and leg 2 (0, -b, 0) in odom."""
    q = quaternion_from_euler(state.roll, state.pitch, state.yaw)
    b = geometry.hip_offset
    return (_add(state.position, rotate(q, (0.0, b, 0.0))),
            _add(state.position, rotate(q, (0.0, -b, 0.0))))


def leg_mass_positions(geometry: RobotGeometry, state: BodyState) -> tuple[Vector3, Vector3]:
    """Leg masses at hip + l(cos φ, 0, sin φ) in base_link, expressed in odom."""
    q = quaternion_from_euler(state.roll, state.pitch, state.yaw)
    b, length = geometry.hip_offset, geometry.leg_length
    masses = []
    for side, phi in zip((b, -b), state.legs, strict=True):
        local = (length * math.cos(phi), side, length * math.sin(phi))
        masses.append(_add(state.position, rotate(q, local)))
    return masses[0], masses[1]


def scene(geometry: RobotGeometry, state: BodyState, stamp_ns: int, *, frame_id: str = names.ODOM_FRAME,
          prefix: str = "", tracks: Mapping[str, tuple[Vector3, ...]] | None = None) -> MarkerArrayMsg:
    """The markers of one frame. ``prefix`` (a robot's namespace and '/') keeps two robots'
    markers apart; ``tracks`` maps a track name to its floor points."""
    q = quaternion_from_euler(state.roll, state.pitch, state.yaw)
    radius, b, length = geometry.hull_radius, geometry.hip_offset, geometry.leg_length
    shaft = 0.1 * length

    def marker(ns: str, marker_id: int, kind: int, position: Vector3 = (0.0, 0.0, 0.0),
               orientation: Quaternion = (0.0, 0.0, 0.0, 1.0), scale: Vector3 = (1.0, 1.0, 1.0),
               color: ColorRGBA = (1.0, 1.0, 1.0, 1.0), points: tuple[Vector3, ...] = ()) -> MarkerMsg:
        return MarkerMsg(stamp_ns, frame_id, prefix + ns, marker_id, kind, MarkerMsg.ADD, position,
                         orientation, scale, color, points=points)

    markers = [
        marker("hull", 0, MarkerMsg.SPHERE, position=state.position, orientation=q,
               scale=(2 * radius, 2 * radius, 2 * radius), color=HULL_COLOR),
        marker("axle", 0, MarkerMsg.CYLINDER, position=state.position,
               orientation=multiply(q, _Z_TO_Y), scale=(shaft, shaft, 2 * b), color=AXLE_COLOR),
    ]
    for index, axis in enumerate(((0.0, 0.0, 0.0, 1.0), _X_TO_Y, _X_TO_Z)):
        markers.append(marker("body_axes", index, MarkerMsg.ARROW, position=state.position,
                              orientation=multiply(q, axis), scale=(1.5 * radius, shaft, 2 * shaft),
                              color=AXIS_COLORS[index]))
    hips = hip_positions(geometry, state)
    masses = leg_mass_positions(geometry, state)
    for index, phi in enumerate(state.legs):
        # The arrow points along its own x axis; Ry(-φ) turns x onto (cos φ, 0, sin φ).
        markers.append(marker("legs", index, MarkerMsg.ARROW, position=hips[index],
                              orientation=multiply(q, quaternion_from_euler(0.0, -phi, 0.0)),
                              scale=(length, shaft, 2 * shaft), color=LEG_COLORS[index]))
        markers.append(marker("leg_masses", index, MarkerMsg.SPHERE, position=masses[index],
                              scale=(3 * shaft, 3 * shaft, 3 * shaft), color=LEG_COLORS[index]))
    colors = {"ground_truth_path": GROUND_TRUTH_PATH_COLOR, "odom_path": ODOM_PATH_COLOR}
    for name, points in (tracks or {}).items():
        if len(points) >= 2:  # a line strip needs two points
            markers.append(marker(name, 0, MarkerMsg.LINE_STRIP, scale=(0.5 * shaft, 0.0, 0.0),
                                  color=colors.get(name, ODOM_PATH_COLOR), points=points))
    return MarkerArrayMsg(tuple(markers))


@dataclass
class Track:
    """A decimated path on the floor: a point is kept once it is ``spacing`` m from the last."""

    spacing: float = 0.005
    max_points: int = 2000
    points: list[Vector3] = field(default_factory=list)

    def add(self, x: float, y: float) -> None:
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        if self.points and math.hypot(x - self.points[-1][0], y - self.points[-1][1]) < self.spacing:
            return
        self.points.append((x, y, 0.0))
        if len(self.points) > self.max_points:
            # Halve the resolution, keeping the newest point: the whole run stays in view.
            self.points = self.points[-1::-2][::-1]


class RobotMarkers:
    """Turns the stack's messages into marker frames, decimated to ``rate`` per sim second.

    With ground truth (the rolling model) a frame is emitted when the ground truth of the
    latest joint state's stamp arrives, so position and attitude are of the same instant;
    without, on the joint state itself.
    """

    def __init__(self, geometry: RobotGeometry, *, rate: float = ROBOT_MARKERS["marker_rate"].default,
                 namespace: str = "", frame_id: str = names.ODOM_FRAME) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"marker rate must be > 0 Hz, got {rate}")
        self.geometry = geometry
        self.period_ns = round(NANOSECONDS / rate)
        self.prefix = f"{namespace.strip('/')}/" if namespace.strip("/") else ""
        self.frame_id = frame_id
        self.tracks = {"ground_truth_path": Track(), "odom_path": Track()}
        self._joints: JointStateMsg | None = None
        self._position: Vector3 | None = None
        self._last_ns: int | None = None
        self._wanted: dict[str, int] = {}
        self.drawing = True
        """False while nobody reads the frames: the tracks and the latest state are kept, no
        frame is built (drawing one costs more than everything else the node does)."""

    def _new_period(self, stamp_ns: int, last_ns: int | None) -> bool:
        """True for the first stamp of a period, and after the clock jumped back (a bag replayed)."""
        return last_ns is None or stamp_ns // self.period_ns != last_ns // self.period_ns \
            or stamp_ns < last_ns

    def wants(self, stream: str, stamp_ns: int) -> bool:
        """Whether a sample of ``stream`` stamped ``stamp_ns`` is worth decoding: the first of
        its period on that stream."""
        if not self._new_period(stamp_ns, self._wanted.get(stream)):
            return False
        self._wanted[stream] = stamp_ns
        return True

    def on_joint_state(self, msg: JointStateMsg) -> MarkerArrayMsg | None:
        self._joints = msg
        if self._position is not None:
            return None  # wait for the ground truth of this stamp
        return self._frame(msg.stamp_ns, (0.0, 0.0, self.geometry.hull_radius))

    def on_ground_truth(self, msg: OdometryMsg) -> MarkerArrayMsg | None:
        self._position = msg.position
        self.tracks["ground_truth_path"].add(msg.position[0], msg.position[1])
        if self._joints is None or self._joints.stamp_ns != msg.stamp_ns:
            return None
        return self._frame(msg.stamp_ns, msg.position)

    def on_odom(self, msg: OdometryMsg) -> None:
        self.tracks["odom_path"].add(msg.position[0], msg.position[1])

    def _frame(self, stamp_ns: int, position: Vector3) -> MarkerArrayMsg | None:
        if not self.drawing or not self._new_period(stamp_ns, self._last_ns):
            return None
        assert self._joints is not None
        try:
            legs = legs_of(self._joints, "position")
        except KeyError:
            return None  # a joint state without the legs shows nothing new
        body = self._joints.by_name("position")
        roll, pitch, yaw = (body.get(joint, 0.0) for joint in BODY_JOINTS)
        values = (*position, roll, pitch, yaw, *legs)
        if not all(math.isfinite(v) for v in values):
            return None
        self._last_ns = stamp_ns
        state = BodyState(position, roll, pitch, yaw, legs)
        tracks = {name: tuple(track.points) for name, track in self.tracks.items()}
        return scene(self.geometry, state, stamp_ns, frame_id=self.frame_id, prefix=self.prefix,
                     tracks=tracks)
