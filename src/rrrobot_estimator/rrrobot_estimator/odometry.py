"""The odometry node's core: one IMU sample in, one estimate out, by the selected method.

``unicycle`` is the paper's eq. (5) (:mod:`rrrobot_estimator.unicycle`); it needs the IMU's
orientation. ``rolling`` is the rolling-contact kinematics (:mod:`rrrobot_estimator.rolling`),
with the attitude from the IMU's orientation or from its own filter, as ``attitude`` says
(``names.ATTITUDE_SOURCES``). A sample the selected method cannot use is refused with the
reason and what to set instead.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from rrrobot_estimator.rolling import RollingOdometry, RollingSettings, RollingState
from rrrobot_estimator.unicycle import (
    NoiseModel,
    OdometryError,
    OdometryState,
    UnicycleOdometry,
    roll_yaw_rates,
)
from rrrobot_msgs_py.conversions import roll_yaw_from_quaternion
from rrrobot_msgs_py.imu_noise import ImuNoiseSpec
from rrrobot_msgs_py.names import ATTITUDE_SOURCES, ODOMETRY_METHODS
from rrrobot_msgs_py.parameters import ODOMETRY, SIMULATOR


@dataclass(frozen=True)
class ImuSample:
    """One sensor_msgs/Imu sample as plain values (SI units, base_link).

    ``orientation`` (x, y, z, w) and ``specific_force`` are None when the message flags them
    as not provided (covariance[0] = -1); the variances are per axis (the diagonal's mean).
    """

    time: float
    orientation: tuple[float, float, float, float] | None
    angular_velocity: tuple[float, float, float]
    specific_force: tuple[float, float, float] | None = None
    orientation_variance: float = 0.0
    angular_velocity_variance: float = 0.0
    linear_acceleration_variance: float = 0.0


class Odometry:
    """Eq. (5) or the rolling kinematics behind one ``update(sample)``.

    Parameters
    ----------
    method:
        ``unicycle`` or ``rolling``.
    attitude:
        ``auto``, ``imu`` or ``filter`` (the rolling method's attitude source).
    radius:
        Rolling radius, m.
    imu:
        The IMU's noise figures (bias walks and turn-on spreads; white noise comes with each
        sample).
    rest:
        (begin, end) s after the first sample: the robot at rest (gyro bias calibration;
        ``rolling`` only).
    gravity:
        m/s^2 (``rolling`` with its own filter).
    """

    def __init__(self, method: str = ODOMETRY["method"].default, *,
                 attitude: str = ODOMETRY["attitude"].default, radius: float = ODOMETRY["radius"].default,
                 imu: ImuNoiseSpec | None = None, rest: tuple[float, float] = (0.0, 0.0),
                 gravity: float = SIMULATOR["gravity"].default) -> None:
        if method not in ODOMETRY_METHODS:
            raise OdometryError(f"unknown odometry method {method!r}; "
                                f"use one of {', '.join(ODOMETRY_METHODS)}")
        if attitude not in ATTITUDE_SOURCES:
            raise OdometryError(f"unknown attitude source {attitude!r}; "
                                f"use one of {', '.join(ATTITUDE_SOURCES)}")
        self.method = method
        self.attitude = attitude
        spec = imu or ImuNoiseSpec()
        self.unicycle = UnicycleOdometry(radius=radius, noise=NoiseModel(imu=spec))
        self.rolling = RollingOdometry(RollingSettings(radius=radius, gravity=gravity, noise=spec,
                                                       rest=rest))

    def reset(self) -> None:
        self.unicycle.reset()
        self.rolling.reset()

    def set_radius(self, radius: float) -> None:
        """A new rolling radius (m) from the next sample on; the estimate so far is kept."""
        self.unicycle.radius = radius
        self.rolling.settings = replace(self.rolling.settings, radius=radius)

    def update(self, sample: ImuSample) -> OdometryState | RollingState:
        """Integrate one sample.

        Raises
        ------
        OdometryError
            For a sample the method cannot use (the reason says what to set) or bad values.
        """
        q = sample.orientation
        if self.method == "unicycle":
            if q is None:
                raise OdometryError("eq. (5) needs the IMU's orientation and this IMU gives none "
                                    "(orientation covariance[0] = -1): use method:=rolling")
            roll, yaw = roll_yaw_from_quaternion(q)
            roll_rate, yaw_rate = roll_yaw_rates(roll, sample.angular_velocity)
            return self.unicycle.update(sample.time, roll, yaw, roll_rate, yaw_rate,
                                        sample.angular_velocity_variance)
        if q is None and self.attitude == "imu":
            raise OdometryError("attitude:=imu but the IMU gives no orientation (covariance[0] = -1): "
                                "set attitude:=filter (or auto) to estimate it from gyro and accelerometer")
        if self.attitude == "filter" or q is None:
            if sample.specific_force is None:
                raise OdometryError("the attitude filter needs the accelerometer and this IMU gives no "
                                    "linear acceleration (covariance[0] = -1)")
            return self.rolling.update(sample.time, sample.angular_velocity,
                                       specific_force=sample.specific_force,
                                       gyro_variance=sample.angular_velocity_variance,
                                       accel_variance=sample.linear_acceleration_variance)
        return self.rolling.update(sample.time, sample.angular_velocity, orientation=q,
                                   orientation_variance=sample.orientation_variance,
                                   gyro_variance=sample.angular_velocity_variance)

