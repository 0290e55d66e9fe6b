"""Unicycle odometry of the paper's eq. (5): the body rolls on the plane like a wheel.

With pitch negligible, roll plays the wheel's rotation and yaw its heading. The body centre
moves at nu = r roll_rate along the heading's right-hand normal, so in the fixed frame
``odom`` (REP-103: x forward, y left, z up):

    X_dot = nu sin(yaw),   Y_dot = -nu cos(yaw),

the paper's eq. (5) with r = b. Positive roll lifts the left side, so the body rolls to its
right (-y). Inputs are IMU samples (time, roll, yaw, roll rate); time is an argument.

The position's variance has two parts: a model term growing with the distance rolled (slip,
``NoiseModel``), and the roll-rate gyro's errors carried through nu = r roll_rate — each
sample's white noise (its variance as the sample states it), the turn-on bias and the bias
random walk of the IMU's figures — which grow as r^2 (q dt + sigma_b^2 t^2 + K^2 t^3 / 3).
What eq. (5) leaves out by its own assumption (the pitch of a rolling hull) is in neither:
``rrrobot evaluate`` shows how far that is from the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rrrobot_msgs_py.imu_noise import ImuNoiseSpec
from rrrobot_msgs_py.parameters import ODOMETRY

EXACT_VARIANCE = 1e-12
"""A sample variance at or below this marks an exact (simulated) measurement: no noise."""


class OdometryError(ValueError):
    """An IMU sample that cannot be integrated (non-finite, time going backwards)."""


@dataclass(frozen=True)
class OdometryState:
    """Pose and twist in ``odom``, and the pose uncertainty.

    Attributes
    ----------
    time:
        Time of the last integrated sample, s.
    x, y:
        Position of the body centre in ``odom``, m.
    roll, yaw:
        Attitude, rad (R = Rz(yaw) Rx(roll)).
    velocity:
        (X_dot, Y_dot) in ``odom``, m/s.
    yaw_rate, roll_rate:
        rad/s.
    distance:
        Path length rolled so far, m.
    position_variance:
        Variance of x and of y, m^2: grows linearly with distance travelled.
    yaw_variance:
        rad^2, grows linearly with time (gyro bias random walk).
    """

    time: float = 0.0
    x: float = 0.0
    y: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    velocity: tuple[float, float] = (0.0, 0.0)
    roll_rate: float = 0.0
    yaw_rate: float = 0.0
    distance: float = 0.0
    position_variance: float = 1e-12
    yaw_variance: float = 1e-12


@dataclass(frozen=True, kw_only=True)
class NoiseModel:
    """How the pose uncertainty grows.

    Attributes
    ----------
    position_per_metre:
        Position variance added per metre rolled, m^2/m (slip along the contact).
    yaw_per_second:
        Heading variance added per second, rad^2/s.
    floor:
        Initial variance of every pose component, so the covariance is never all zero.
    imu:
        The gyro's bias figures (turn-on spread, random walk), rad/s and rad/s^2/sqrt(Hz).
    """

    position_per_metre: float = 1e-4
    yaw_per_second: float = 1e-8
    floor: float = 1e-12
    imu: ImuNoiseSpec = field(default_factory=ImuNoiseSpec)


class UnicycleOdometry:
    """Integrates eq. (5) with the trapezoidal rule between IMU samples.

    Parameters
    ----------
    radius:
        Rolling radius r of nu = r roll_rate, m (the paper uses the hip offset b).
    noise:
        Growth of the reported covariance.
    """

    def __init__(self, radius: float = ODOMETRY["radius"].default, noise: NoiseModel | None = None) -> None:
        if not (math.isfinite(radius) and radius > 0.0):
            raise OdometryError(f"radius must be > 0 m, got {radius}")
        self.radius = radius
        self.noise = noise or NoiseModel()
        self.reset()

    def reset(self) -> None:
        """Back to the origin; the next sample only sets the initial attitude."""
        floor = self.noise.floor
        self.state = OdometryState(position_variance=floor, yaw_variance=floor)
        self._started = False
        self._start = 0.0
        self._slip_variance = floor
        self._white_variance = 0.0

    def update(self, time: float, roll: float, yaw: float, roll_rate: float,
               yaw_rate: float = 0.0, gyro_variance: float = 0.0) -> OdometryState:
        """Integrate up to one IMU sample (s, rad, rad, rad/s, rad/s) and return the state;
        ``gyro_variance`` is the variance of the sample's roll-rate white noise, (rad/s)^2.

        Raises
        ------
        OdometryError
            For non-finite input or a time earlier than the previous sample; the state is kept.
        """
        values = (time, roll, yaw, roll_rate, yaw_rate, gyro_variance)
        if not all(math.isfinite(v) for v in values) or gyro_variance < 0.0:
            raise OdometryError(f"non-finite IMU sample {values}")
        s = self.state
        if not self._started:
            self._started = True
            self._start = time
            self.state = OdometryState(
                time=time, x=s.x, y=s.y, roll=roll, yaw=yaw, roll_rate=roll_rate,
                yaw_rate=yaw_rate, velocity=self._velocity(roll_rate, yaw),
                position_variance=s.position_variance, yaw_variance=s.yaw_variance)
            return self.state
        if time - s.time < 0.0:
            raise OdometryError(f"IMU time went backwards: {time} s after {s.time} s")
        noise = self.noise
        (x, y, yaw_unwrapped, vx, vy, distance, self._slip_variance, self._white_variance,
         position_variance, yaw_variance) = unicycle_step(
            self.radius, noise.position_per_metre, noise.yaw_per_second, noise.imu.gyro_turn_on,
            noise.imu.gyro_random_walk, self._start, s.time, s.x, s.y, s.yaw, s.velocity[0],
            s.velocity[1], s.distance, self._slip_variance, self._white_variance, s.yaw_variance,
            time, yaw, roll_rate, gyro_variance)
        self.state = OdometryState(
            time=time, x=x, y=y, roll=roll, yaw=yaw_unwrapped, velocity=(vx, vy), roll_rate=roll_rate,
            yaw_rate=yaw_rate, distance=distance, position_variance=position_variance,
            yaw_variance=yaw_variance,
        )
        return self.state

    def _velocity(self, roll_rate: float, yaw: float) -> tuple[float, float]:
        return unicycle_velocity(self.radius, roll_rate, yaw)


# Eq. (5)'s arithmetic as plain functions of floats: UnicycleOdometry.update and the compiled
# pass over a whole run (rrrobot_estimator.batch) share them.

def unicycle_velocity(radius: float, roll_rate: float, yaw: float) -> tuple[float, float]:
    """(X_dot, Y_dot) in ``odom`` for nu = r roll_rate along the heading's right normal, m/s."""
    nu = radius * roll_rate
    return (nu * math.sin(yaw), -nu * math.cos(yaw))


def unicycle_step(radius: float, position_per_metre: float, yaw_per_second: float, gyro_turn_on: float,
                  gyro_random_walk: float, start: float, time0: float, x0: float, y0: float, yaw0: float,
                  vx0: float, vy0: float, distance0: float, slip_variance: float, white_variance: float,
                  yaw_variance: float, time: float, yaw: float, roll_rate: float,
                  gyro_variance: float) -> tuple[float, float, float, float, float, float, float, float,
                                                 float, float]:
    """One trapezoidal step of eq. (5) from the state at ``time0`` to the sample at ``time``:
    (x, y, unwrapped yaw, X_dot, Y_dot, distance, slip variance, white-noise variance,
    position variance, yaw variance), with the variance terms of the module docstring."""
    dt = time - time0
    yaw_unwrapped = yaw0 + math.atan2(math.sin(yaw - yaw0), math.cos(yaw - yaw0))
    nu = radius * roll_rate  # unicycle_velocity, spelled out: compiled code calls compiled code
    v1 = (nu * math.sin(yaw_unwrapped), -nu * math.cos(yaw_unwrapped))
    step = 0.5 * dt * math.hypot(vx0 + v1[0], vy0 + v1[1])
    slip_variance += position_per_metre * step
    if gyro_variance > EXACT_VARIANCE:
        white_variance += radius * radius * gyro_variance * dt * dt
    # The roll-rate bias's share: turn-on r sigma_b t and random walk r K t^(3/2) / sqrt(3).
    # Powers as products: compiled and interpreted, pow may round differently.
    t = time - start
    bias_variance = radius * radius * (gyro_turn_on * gyro_turn_on * t * t
                                       + gyro_random_walk * gyro_random_walk * t * t * t / 3.0)
    return (x0 + 0.5 * dt * (vx0 + v1[0]), y0 + 0.5 * dt * (vy0 + v1[1]), yaw_unwrapped, v1[0], v1[1],
            distance0 + step, slip_variance, white_variance,
            slip_variance + white_variance + bias_variance, yaw_variance + yaw_per_second * dt)


def roll_yaw_rates(roll: float, angular_velocity: tuple[float, float, float]) -> tuple[float, float]:
    """(roll rate, yaw rate) from the body angular velocity an IMU measures, rad/s.

    For R = Rz(yaw) Rx(roll) the body rates are (roll_rate, yaw_rate sin roll,
    yaw_rate cos roll), so the yaw rate is their projection on (0, sin roll, cos roll).
    """
    wx, wy, wz = angular_velocity
    return wx, wy * math.sin(roll) + wz * math.cos(roll)


