"""Core values -> the stack's messages, in one place for the nodes and the offline runner.

Inputs are plain numbers (SI units, the conventions of docs/interface.md), so the core
packages need not know the message layer and this module needs no core package.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import UNKNOWN_COVARIANCE, ImuMsg, JointStateMsg, OdometryMsg

SIMULATED_SENSOR_VARIANCE = 1e-12
"""Variance reported for exact simulated measurements: tiny, but not 0 (0 means unknown)."""


def quaternion(roll: float, yaw: float, pitch: float = 0.0) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll) (pitch is 0 in the pinned models)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    if pitch == 0.0:  # the pinned models: the same bits as ever (no -0.0 from the pitch terms)
        return (sr * cy, sr * sy, cr * sy, cr * cy)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def roll_yaw_from_quaternion(q: Sequence[float]) -> tuple[float, float]:
    """(roll, yaw) of a quaternion (x, y, z, w) of the form Rz(yaw) Rx(roll) (pitch ignored)."""
    x, y, z, w = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, yaw


def attitude_from_quaternion(q: Sequence[float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    x, y, z, w = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def planar_pose(odometry: OdometryMsg) -> tuple[float, float, float, float, float, float]:
    """(x, y, roll, pitch, yaw, |ω|) of an odometry message: its pose (m, rad) and angular speed
    (rad/s)."""
    return (odometry.position[0], odometry.position[1], *attitude_from_quaternion(odometry.orientation),
            math.sqrt(sum(w * w for w in odometry.angular)))


FloatOrArray = TypeVar("FloatOrArray", float, NDArray[np.float64])


def rest_equivalent_xy(x: FloatOrArray, y: FloatOrArray, roll: FloatOrArray, pitch: FloatOrArray,
                       yaw: FloatOrArray, radius: float,
                       reference_pitch: float) -> tuple[FloatOrArray, FloatOrArray]:
    """Where B would be after rolling back, to first order, to roll 0 and ``reference_pitch``.

    x - R[(p - p0) cos(yaw) + roll sin(yaw) cos(p)], y - R[(p - p0) sin(yaw) - roll cos(yaw) cos(p)]:
    the reversible rocking stripped from the net locomotion, m (floats or arrays alike). The
    simulator's summary applies it to the truth, the steering to the odometry's estimate.
    """
    dp = pitch - reference_pitch
    c, s, cp = np.cos(yaw), np.sin(yaw), np.cos(pitch)
    return (x - radius * (dp * c + roll * s * cp), y - radius * (dp * s - roll * c * cp))


def _diagonal(values: Sequence[float]) -> tuple[float, ...]:
    n = len(values)
    matrix = [0.0] * (n * n)
    matrix[::n + 1] = values
    return tuple(matrix)


def odometry_estimate(
    stamp_ns: int,
    position: Sequence[float],
    orientation: Sequence[float],
    linear: Sequence[float],
    angular: Sequence[float],
    pose_covariance: Sequence[float],
    odom_frame: str = names.ODOM_FRAME,
    base_frame: str = names.BASE_FRAME,
) -> OdometryMsg:
    """An estimate with its full 6 x 6 pose covariance (row-major, x y z roll pitch yaw);
    ``orientation`` (x, y, z, w), twist in ``base_link`` (REP-105)."""
    return OdometryMsg(
        stamp_ns=stamp_ns, frame_id=odom_frame, child_frame_id=base_frame,
        position=(position[0], position[1], position[2]),
        orientation=(orientation[0], orientation[1], orientation[2], orientation[3]),
        pose_covariance=tuple(pose_covariance), linear=(linear[0], linear[1], linear[2]),
        angular=(angular[0], angular[1], angular[2]),
        twist_covariance=_diagonal([SIMULATED_SENSOR_VARIANCE] * 6),
    )


def legs_of(msg: JointStateMsg, field: str) -> tuple[float, float]:
    """(leg 1, leg 2) entries of ``field`` (position, velocity, effort), matched by joint name.

    Raises
    ------
    KeyError
        If either leg joint has no entry; the message names what is missing.
    """
    values = msg.by_name(field)
    missing = [joint for joint in names.LEG_JOINTS if joint not in values]
    if missing:
        raise KeyError(f"{field} lacks {missing}")
    return (values[names.LEG_JOINTS[0]], values[names.LEG_JOINTS[1]])


def joint_state(
    stamp_ns: int,
    model: str,
    legs: Sequence[float],
    leg_rates: Sequence[float],
    effort: Sequence[float],
    roll: float,
    yaw: float,
    roll_rate: float,
    yaw_rate: float,
    pitch: float = 0.0,
    pitch_rate: float = 0.0,
) -> JointStateMsg:
    """Legs first, then the model's passive body joints (effort 0: they are not driven)."""
    body = names.BODY_JOINTS[model]
    body_position, body_rate = {
        "yaw": ((yaw,), (yaw_rate,)),
        "roll_yaw": ((roll, yaw), (roll_rate, yaw_rate)),
        "rolling": ((roll, pitch, yaw), (roll_rate, pitch_rate, yaw_rate)),
    }[model]
    return JointStateMsg(
        stamp_ns=stamp_ns,
        name=names.LEG_JOINTS + body,
        position=(legs[0], legs[1], *body_position),
        velocity=(leg_rates[0], leg_rates[1], *body_rate),
        effort=(effort[0], effort[1], *(0.0 for _ in body)),
        frame_id=names.BASE_FRAME,
    )


def imu(stamp_ns: int, roll: float, yaw: float, angular_velocity: Sequence[float],
        frame_id: str = names.BASE_FRAME, *, pitch: float = 0.0,
        specific_force: Sequence[float] | None = None, orientation_provided: bool = True,
        angular_velocity_variance: float = 0.0, linear_acceleration_variance: float = 0.0) -> ImuMsg:
    """The simulated IMU: orientation unless not provided (a raw IMU: identity, covariance[0]
    = -1), body rates, and the specific force where the model has one (the rolling model: +g on
    z at rest and level), otherwise flagged not provided. The variances are per axis; an exact
    sensor's (0) is reported as SIMULATED_SENSOR_VARIANCE (0 would mean unknown)."""
    exact = _diagonal([SIMULATED_SENSOR_VARIANCE] * 3)
    gyro = _diagonal([max(angular_velocity_variance, SIMULATED_SENSOR_VARIANCE)] * 3)
    accel_cov = _diagonal([max(linear_acceleration_variance, SIMULATED_SENSOR_VARIANCE)] * 3)
    accel = (0.0, 0.0, 0.0) if specific_force is None else (
        specific_force[0], specific_force[1], specific_force[2])
    return ImuMsg(
        stamp_ns=stamp_ns, frame_id=frame_id,
        orientation=quaternion(roll, yaw, pitch) if orientation_provided else (0.0, 0.0, 0.0, 1.0),
        angular_velocity=(angular_velocity[0], angular_velocity[1], angular_velocity[2]),
        orientation_covariance=exact if orientation_provided else UNKNOWN_COVARIANCE,
        angular_velocity_covariance=gyro,
        linear_acceleration=accel,
        linear_acceleration_covariance=UNKNOWN_COVARIANCE if specific_force is None else accel_cov,
    )


def leg_command(stamp_ns: int, torques: Sequence[float]) -> JointStateMsg:
    """``joint_commands``: effort only, stamped with the time of the state it answers."""
    return JointStateMsg(stamp_ns=stamp_ns, name=names.LEG_JOINTS, effort=(torques[0], torques[1]))


def leg_reference(stamp_ns: int, position: Sequence[float], velocity: Sequence[float]) -> JointStateMsg:
    """``gait_reference``: the reference angles and rates being tracked."""
    return JointStateMsg(stamp_ns=stamp_ns, name=names.LEG_JOINTS,
                         position=(position[0], position[1]), velocity=(velocity[0], velocity[1]))


def odometry(
    stamp_ns: int,
    x: float,
    y: float,
    roll: float,
    yaw: float,
    velocity: Sequence[float],
    angular_velocity: Sequence[float],
    position_variance: float,
    yaw_variance: float,
    odom_frame: str = names.ODOM_FRAME,
    base_frame: str = names.BASE_FRAME,
) -> OdometryMsg:
    """Pose in ``odom``; twist in ``base_link`` (REP-105), so the world velocity is rotated in."""
    cr, sr, cy, sy = math.cos(roll), math.sin(roll), math.cos(yaw), math.sin(yaw)
    vx, vy = velocity[0], velocity[1]
    # R^T v with R = Rz(yaw) Rx(roll) and v = (vx, vy, 0).
    heading = (cy * vx + sy * vy, -sy * vx + cy * vy)
    linear = (heading[0], cr * heading[1], -sr * heading[1])
    tiny = SIMULATED_SENSOR_VARIANCE
    # z, roll and pitch are held by the model; x, y and yaw drift with the estimate.
    pose_cov = _diagonal([position_variance, position_variance, tiny, tiny, tiny, yaw_variance])
    twist_cov = _diagonal([tiny] * 6)
    return OdometryMsg(
        stamp_ns=stamp_ns, frame_id=odom_frame, child_frame_id=base_frame,
        position=(x, y, 0.0), orientation=quaternion(roll, yaw), pose_covariance=pose_cov,
        linear=linear, angular=(angular_velocity[0], angular_velocity[1], angular_velocity[2]),
        twist_covariance=twist_cov,
    )


def ground_truth(
    stamp_ns: int,
    position: Sequence[float],
    roll: float,
    pitch: float,
    yaw: float,
    linear: Sequence[float],
    angular_velocity: Sequence[float],
) -> OdometryMsg:
    """``ground_truth``: B's true pose in ``world`` and its twist in ``base_link`` (REP-105).

    ``linear`` is B's velocity already in base_link axes; the covariances are the exact
    simulation's (tiny, never zero).
    """
    cov = _diagonal([SIMULATED_SENSOR_VARIANCE] * 6)
    return OdometryMsg(
        stamp_ns=stamp_ns, frame_id=names.WORLD_FRAME, child_frame_id=names.BASE_FRAME,
        position=(position[0], position[1], position[2]), orientation=quaternion(roll, yaw, pitch),
        pose_covariance=cov, linear=(linear[0], linear[1], linear[2]),
        angular=(angular_velocity[0], angular_velocity[1], angular_velocity[2]), twist_covariance=cov,
    )
