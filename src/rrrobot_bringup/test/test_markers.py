"""The markers against the state they show, by an independent route: rotation matrices built
from docs/interface.md's R = Rz(yaw)·Ry(pitch)·Rx(roll), not the quaternions the markers carry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rrrobot_bringup.markers import (
    BodyState,
    GeometryError,
    RobotGeometry,
    RobotMarkers,
    Track,
    scene,
)
from rrrobot_msgs_py import conversions
from rrrobot_msgs_py.messages import JointStateMsg, MarkerArrayMsg, MarkerMsg, OdometryMsg

GEOMETRY = RobotGeometry(hip_offset=0.2, leg_length=0.1, hull_radius=0.25)


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def by_ns(array: MarkerArrayMsg) -> dict[tuple[str, int], MarkerMsg]:
    return {(m.ns, m.id): m for m in array.markers}


STATES = [
    BodyState((0.0, 0.0, 0.25), 0.0, 0.0, 0.0, (0.0, math.pi / 2)),
    BodyState((1.0, -0.5, 0.25), 0.4, -0.3, 2.5, (0.7, -1.9)),
    BodyState((-2.0, 3.0, 0.25), -1.2, 0.9, -3.0, (math.pi, 0.2)),
]


@pytest.mark.parametrize("state", STATES)
def test_marker_poses_match_the_state(state: BodyState) -> None:
    markers = by_ns(scene(GEOMETRY, state, 5))
    rot = rotation(state.roll, state.pitch, state.yaw)
    centre = np.array(state.position)
    b, length = GEOMETRY.hip_offset, GEOMETRY.leg_length

    hull = markers[("hull", 0)]
    assert hull.type == MarkerMsg.SPHERE and hull.frame_id == "odom" and hull.stamp_ns == 5
    np.testing.assert_allclose(hull.position, centre, atol=1e-12)
    np.testing.assert_allclose(matrix(hull.orientation), rot, atol=1e-12)
    np.testing.assert_allclose(hull.scale, [2 * GEOMETRY.hull_radius] * 3)

    # Arrows point along their own x axis: each body axis is a column of R.
    for axis in range(3):
        arrow = markers[("body_axes", axis)]
        np.testing.assert_allclose(arrow.position, centre, atol=1e-12)
        np.testing.assert_allclose(matrix(arrow.orientation)[:, 0], rot[:, axis], atol=1e-12)

    for index, (side, phi) in enumerate(zip((b, -b), state.legs, strict=True)):
        hip = centre + rot @ np.array([0.0, side, 0.0])
        mass = hip + rot @ (length * np.array([math.cos(phi), 0.0, math.sin(phi)]))
        leg = markers[("legs", index)]
        np.testing.assert_allclose(leg.position, hip, atol=1e-12)
        direction = matrix(leg.orientation)[:, 0]
        np.testing.assert_allclose(np.array(leg.position) + leg.scale[0] * direction, mass, atol=1e-12)
        np.testing.assert_allclose(markers[("leg_masses", index)].position, mass, atol=1e-12)

    axle = markers[("axle", 0)]
    np.testing.assert_allclose(matrix(axle.orientation)[:, 2], rot[:, 1], atol=1e-12)
    assert axle.scale[2] == pytest.approx(2 * b)


def test_a_pose_worked_by_hand() -> None:
    """Rolled a quarter turn about x (left side up), leg 1 forward: its hip (0, b, 0) goes to
    (0, 0, b) above B, its mass l further along x."""
    state = BodyState((0.0, 0.0, 0.25), math.pi / 2, 0.0, 0.0, (0.0, 0.0))
    markers = by_ns(scene(GEOMETRY, state, 0))
    assert markers[("legs", 0)].position == pytest.approx((0.0, 0.0, 0.45), abs=1e-12)
    assert markers[("leg_masses", 0)].position == pytest.approx((0.1, 0.0, 0.45), abs=1e-12)
    assert markers[("leg_masses", 1)].position == pytest.approx((0.1, 0.0, 0.05), abs=1e-12)


def _roll_yaw_state(stamp_ns: int, roll: float, yaw: float) -> JointStateMsg:
    return conversions.joint_state(stamp_ns, "roll_yaw", (0.3, -0.4), (0.0, 0.0), (0.0, 0.0),
                                   roll, yaw, 0.0, 0.0)


def test_fixed_base_model_rocks_in_place_at_the_marker_rate() -> None:
    view = RobotMarkers(GEOMETRY, rate=30.0)
    step = 5_000_000  # 200 Hz
    frames = {}
    for k in range(200):
        frame = view.on_joint_state(_roll_yaw_state(k * step, 0.01 * k, -0.02 * k))
        if frame is not None:
            frames[k * step] = frame
    stamps = sorted(frames)
    # One frame per 1/30 s period of sim time, from the period's first sample.
    assert stamps == [k * step for k in range(200)
                      if k == 0 or (k * step) // view.period_ns != ((k - 1) * step) // view.period_ns]
    assert len(stamps) == 30
    last = stamps[-1]
    k = last // step
    hull = by_ns(frames[last])[("hull", 0)]
    assert hull.position == (0.0, 0.0, GEOMETRY.hull_radius)  # in place, touching the floor
    np.testing.assert_allclose(matrix(hull.orientation), rotation(0.01 * k, 0.0, -0.02 * k), atol=1e-12)
    assert frames[last].markers[0].stamp_ns == last


def _pose(stamp_ns: int, x: float, y: float) -> OdometryMsg:
    return OdometryMsg(stamp_ns, "world", "base_link", (x, y, 0.25), (0.0, 0.0, 0.0, 1.0),
                       (0.0,) * 36, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 36)


def test_rolling_model_frames_pair_attitude_and_position_of_one_stamp() -> None:
    view = RobotMarkers(GEOMETRY, rate=30.0, namespace="/robot2")
    names = ("leg1_joint", "leg2_joint", "body_roll_joint", "body_pitch_joint", "body_yaw_joint")
    frames = []
    for k in range(40):
        stamp = k * 5_000_000
        joints = JointStateMsg(stamp, names, (0.1, 0.2, 0.05, -0.1, 0.01 * k))
        assert view.on_joint_state(joints) is None or k == 0  # before any ground truth: in place
        view.on_odom(_pose(stamp, 0.009 * k, 0.0))
        frame = view.on_ground_truth(_pose(stamp, 0.01 * k, 0.002 * k))
        if frame is not None:
            frames.append((k, frame))
    k, frame = frames[-1]
    markers = by_ns(frame)
    assert markers[("robot2/hull", 0)].position == pytest.approx((0.01 * k, 0.002 * k, 0.25))
    np.testing.assert_allclose(matrix(markers[("robot2/hull", 0)].orientation),
                               rotation(0.05, -0.1, 0.01 * k), atol=1e-12)
    track = markers[("robot2/ground_truth_path", 0)]
    assert track.type == MarkerMsg.LINE_STRIP
    assert track.points[-1] == pytest.approx((0.01 * k, 0.002 * k, 0.0))  # on the floor
    assert all(p[2] == 0.0 for p in track.points)
    assert markers[("robot2/odom_path", 0)].points[-1][0] == pytest.approx(0.009 * k)


def test_streams_are_decimated_alike_and_a_lost_sample_costs_one_frame() -> None:
    view = RobotMarkers(GEOMETRY, rate=30.0)
    step = 5_000_000
    joint_stamps = [k * step for k in range(100) if view.wants("joint_states", k * step)]
    truth_stamps = [k * step for k in range(100) if k != 7 and view.wants("ground_truth", k * step)]
    assert joint_stamps[:2] == [0, 35_000_000] and truth_stamps[:2] == [0, 40_000_000]
    assert joint_stamps[2:] == truth_stamps[2:]  # back in step from the next period on
    assert view.wants("joint_states", 0)  # the clock jumped back: a replayed bag starts again


def test_track_is_decimated_and_bounded() -> None:
    track = Track(spacing=0.01, max_points=100)
    for k in range(10_000):
        track.add(0.001 * k, 0.0)  # 1 mm steps: one point in ten is kept
    assert 50 <= len(track.points) <= 100
    assert track.points[-1][0] == pytest.approx(9.99, abs=0.011)
    assert track.points[0] == (0.0, 0.0, 0.0)
    xs = [p[0] for p in track.points]
    assert xs == sorted(xs)


def test_bad_input_draws_nothing_and_bad_geometry_is_refused() -> None:
    view = RobotMarkers(GEOMETRY)
    assert view.on_joint_state(_roll_yaw_state(0, math.nan, 0.0)) is None
    assert view.on_joint_state(JointStateMsg(0, ("body_yaw_joint",), (0.1,))) is None
    with pytest.raises(GeometryError, match="leg_length"):
        RobotGeometry.from_parameters({"leg_length": -1.0})
    with pytest.raises(GeometryError, match="hip_offset"):
        RobotGeometry.from_parameters({"hip_offset": "wide"})
    with pytest.raises(ValueError, match="rate"):
        RobotMarkers(GEOMETRY, rate=0.0)
    assert RobotGeometry.from_parameters({"hip_offset": 0.3}).hull_radius == 0.3


def test_markers_survive_the_codec() -> None:
    frame = scene(GEOMETRY, STATES[1], 42, tracks={"odom_path": ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))})
    again = MarkerArrayMsg.decode(frame.encode())
    assert again.encode() == frame.encode()  # colours are float32 on the wire
    assert [(m.ns, m.position, m.orientation, m.scale, m.points) for m in again.markers] == \
        [(m.ns, m.position, m.orientation, m.scale, m.points) for m in frame.markers]


def test_yaw_model_turns_in_place_about_the_vertical() -> None:
    """The yaw model publishes only body_yaw_joint: roll and pitch are drawn at 0."""
    view = RobotMarkers(GEOMETRY)
    msg = conversions.joint_state(0, "yaw", (0.2, 1.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.8, 0.0, 0.0)
    assert msg.name == ("leg1_joint", "leg2_joint", "body_yaw_joint")
    frame = view.on_joint_state(msg)
    assert frame is not None
    hull = by_ns(frame)[("hull", 0)]
    np.testing.assert_allclose(matrix(hull.orientation), rotation(0.0, 0.0, 0.8), atol=1e-12)
    mass = by_ns(frame)[("leg_masses", 1)].position
    expected = np.array(hull.position) + rotation(0.0, 0.0, 0.8) @ np.array([0.1 * math.cos(1.0), -0.2,
                                                                             0.1 * math.sin(1.0)])
    np.testing.assert_allclose(mass, expected, atol=1e-12)
