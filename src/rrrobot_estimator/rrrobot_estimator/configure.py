"""The odometry's ROS parameters and messages mapped to its core, in one place for the node
and the offline runner: parameter values -> :class:`Odometry`, sensor_msgs/Imu ->
:class:`ImuSample`, an estimate -> nav_msgs/Odometry."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rrrobot_estimator.odometry import ImuSample, Odometry
from rrrobot_estimator.rolling import RollingState
from rrrobot_estimator.unicycle import OdometryState
from rrrobot_msgs_py import conversions, imu_noise, names
from rrrobot_msgs_py.messages import ImuMsg, OdometryMsg

NANOSECONDS = 1_000_000_000


def odometry(values: Mapping[str, Any]) -> Odometry:
    """The core for the ``odometry`` parameters (``rrrobot_msgs_py.parameters.ODOMETRY``)."""
    return Odometry(values["method"], attitude=values["attitude"], radius=float(values["radius"]),
                    imu=imu_noise.from_parameters(values), gravity=float(values["gravity"]),
                    rest=_window(values["rest_window"]))


def _window(values: Sequence[float]) -> tuple[float, float]:
    return (float(values[0]), float(values[1])) if values else (0.0, 0.0)


def sample(msg: ImuMsg) -> ImuSample:
    """The message's values; a field flagged not provided (covariance[0] = -1) becomes None."""
    return ImuSample(
        time=msg.stamp_ns / NANOSECONDS,
        orientation=None if msg.orientation_covariance[0] < 0.0 else msg.orientation,
        angular_velocity=msg.angular_velocity,
        specific_force=None if msg.linear_acceleration_covariance[0] < 0.0 else msg.linear_acceleration,
        orientation_variance=_per_axis(msg.orientation_covariance),
        angular_velocity_variance=_per_axis(msg.angular_velocity_covariance),
        linear_acceleration_variance=_per_axis(msg.linear_acceleration_covariance),
    )


def _per_axis(covariance: Sequence[float]) -> float:
    """Per-axis variance of a row-major 3 x 3 covariance (the diagonal's mean; 0 if flagged)."""
    return max(0.0, (covariance[0] + covariance[4] + covariance[8]) / 3.0)


def message(stamp_ns: int, state: OdometryState | RollingState, angular_velocity: Sequence[float],
            odom_frame: str = names.ODOM_FRAME, base_frame: str = names.BASE_FRAME) -> OdometryMsg:
    """``odom`` for an estimate: eq. (5)'s planar pose (twist: the IMU's ``angular_velocity``)
    or the rolling pose with its full covariance (twist: the bias-corrected rates)."""
    if isinstance(state, RollingState):
        return conversions.odometry_estimate(stamp_ns, state.position, state.orientation,
                                             state.linear_velocity, state.angular_velocity,
                                             state.pose_covariance, odom_frame, base_frame)
    return conversions.odometry(stamp_ns, state.x, state.y, state.roll, state.yaw, state.velocity,
                                angular_velocity, state.position_variance, state.yaw_variance,
                                odom_frame, base_frame)
