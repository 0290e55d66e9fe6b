"""Rolling-contact odometry: the no-slip kinematics of the sphere from the IMU.

The hull is a sphere of radius r centred at B rolling without slipping on the floor z = 0,
so B's velocity is fixed by the world angular velocity ω_w = R ω (docs/interface.md, "The rolling
model"):

    v_B = ω_w × (r e_z) = r (ω_w,y, -ω_w,x, 0),

the contact point being B - r e_z. With pitch ≡ 0 this is the paper's eq. (5). The gyro gives
ω in base_link; the attitude R comes either from the IMU's orientation field or, for a raw IMU
(orientation covariance[0] = -1), from the error-state Kalman filter below.

Attitude filter (raw IMU)
-------------------------
An error-state EKF over 14 error states: attitude δθ (3, world axes: R = Exp(δθ) R̂),
velocity δv (3, world), position δp (x, y), gyro bias (3) and accelerometer bias (3). It
propagates R̂ with the gyro and an inertial velocity with the accelerometer, and takes the
rolling constraint itself as its measurement: the inertial velocity must equal r S R̂ ω at
every sample. The rocking acceleration of B is therefore part of the model, not a
disturbance of the gravity direction (a complementary filter that reads gravity off the
accelerometer would see the rocking as tens of mrad of tilt), and tilt and the horizontal
gyro bias stay observable while the robot moves; imu_tools' steady-state bias update, which
waits for the robot to stop, never fires on a robot that always rocks. Within ``rest`` (a
window of time after the first sample, before the gait starts) the robot is taken to be at
rest: zero-rate updates estimate all three gyro biases. Nothing observes the heading: yaw
comes from the gyro alone and its variance grows without bound, as the reported covariance
says.

With the IMU's orientation the same error model runs over attitude (re-measured every sample,
with the message's variance), position and gyro bias only.

Every covariance is propagated from the IMU's noise: the white noise of each sample as its
message states it (sensor_msgs/Imu covariances), the bias random walks and turn-on spreads
from the noise figures (``rrrobot_msgs_py.imu_noise``), which a message cannot carry; a test
checks that the true error lies inside the reported ellipse as often as
its confidence says.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rrrobot_estimator.unicycle import OdometryError
from rrrobot_msgs_py.imu_noise import ImuNoiseSpec
from rrrobot_msgs_py.parameters import ODOMETRY, SIMULATOR

Array = NDArray[np.float64]

VARIANCE_FLOOR = 1e-12
"""Smallest variance of any state or measurement: an exact sensor is still not 0 (unknown)."""
VELOCITY_CONSTRAINT_FLOOR = 1e-12
"""Variance of the rolling constraint beyond the gyro noise, (m/s)^2 (slip the model denies)."""

# Error-state layout; WHITE is the current sample's gyro white noise, a state because the same
# noise enters the step behind, the constraint measurement now and the step ahead.
THETA, VEL, POS, BG, BA, WHITE = (slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 11), slice(11, 14),
                                  slice(14, 17))
N_STATES = 17
_S = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
"""ω_w -> ω_w × e_z."""
_E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, kw_only=True)
class RollingSettings:
    """What the estimator assumes of the robot and its IMU.

    Attributes
    ----------
    radius:
        Hull radius r, m.
    gravity:
        Gravitational acceleration, m/s^2 (the raw-IMU filter only).
    noise:
        The IMU's bias random walks and turn-on spreads (its white noise comes with each
        sample).
    rest:
        (begin, end), seconds after the first sample: while the robot is known to be at rest
        (gyro bias calibration); (0, 0) for never.
    """

    radius: float = ODOMETRY["radius"].default
    gravity: float = SIMULATOR["gravity"].default
    noise: ImuNoiseSpec = field(default_factory=ImuNoiseSpec)
    rest: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("radius", "gravity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise OdometryError(f"{name} must be > 0, got {value}")
        begin, end = self.rest
        if not (math.isfinite(begin) and math.isfinite(end) and 0.0 <= begin <= end):
            raise OdometryError(f"rest window must be 0 <= begin <= end s, got {self.rest}")


@dataclass(frozen=True)
class RollingState:
    """The estimate after one sample (SI units, ``odom`` frame, REP-103).

    Attributes
    ----------
    time:
        Time of the sample, s.
    position:
        B in ``odom``, m (z is the hull radius).
    attitude:
        (roll, pitch, yaw), rad, R = Rz(yaw) Ry(pitch) Rx(roll); yaw unwrapped.
    orientation:
        R as a quaternion (x, y, z, w).
    velocity:
        B's velocity in ``odom``, m/s.
    linear_velocity:
        B's velocity in base_link, m/s (R^T velocity).
    angular_velocity:
        Bias-corrected body angular velocity in base_link, rad/s.
    gyro_bias:
        Estimated gyro bias, rad/s.
    distance:
        Path length rolled, m.
    pose_covariance:
        6 x 6, row-major, over (x, y, z, roll, pitch, yaw) as nav_msgs/Odometry orders it.
    """

    time: float
    position: tuple[float, float, float]
    attitude: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    velocity: tuple[float, float, float]
    linear_velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]
    gyro_bias: tuple[float, float, float]
    distance: float
    pose_covariance: tuple[float, ...]

    @property
    def position_covariance(self) -> Array:
        """2 x 2 covariance of (x, y), m^2."""
        c = np.array(self.pose_covariance).reshape(6, 6)
        return c[:2, :2]


class RollingOdometry:
    """Integrates the rolling constraint between IMU samples (trapezoidal rule).

    Parameters
    ----------
    settings:
        Radius, gravity, bias figures and rest time.
    """

    def __init__(self, settings: RollingSettings | None = None) -> None:
        self.settings = settings or RollingSettings()
        self.reset()

    def reset(self) -> None:
        """Back to the origin; the next sample starts the estimate afresh."""
        self.state: RollingState | None = None
        self._R = np.eye(3)
        self._v = np.zeros(3)
        self._p = np.zeros(2)
        self._bg = np.zeros(3)
        self._ba = np.zeros(3)
        self._white = np.zeros(3)
        self._P = np.zeros((N_STATES, N_STATES))
        self._start = 0.0
        self._last: tuple[float, Array, Array | None] | None = None
        self._raw = False
        self._gyro_variance = self._accel_variance = VARIANCE_FLOOR
        self._orientation_variance = (VARIANCE_FLOOR, VARIANCE_FLOOR)
        self._yaw = 0.0
        self._distance = 0.0

    def _continuous_noise(self, dt: float) -> Array:
        """Power spectral densities of (gyro white, accel white, gyro walk, accel walk) over a
        step of ``dt``: a sample's white variance times its period is the density squared."""
        n = self.settings.noise
        return np.repeat([self._gyro_variance * dt, self._accel_variance * dt,
                          n.gyro_random_walk ** 2, n.accel_random_walk ** 2], 3) + VARIANCE_FLOOR

    def update(
        self,
        time: float,
        angular_velocity: Sequence[float],
        *,
        orientation: Sequence[float] | None = None,
        orientation_variance: float = VARIANCE_FLOOR,
        specific_force: Sequence[float] | None = None,
        gyro_variance: float = VARIANCE_FLOOR,
        accel_variance: float = VARIANCE_FLOOR,
    ) -> RollingState:
        """Integrate up to one IMU sample and return the estimate.

        Parameters
        ----------
        time:
            Sample time, s.
        angular_velocity:
            Gyro reading in base_link, rad/s.
        orientation:
            The IMU's attitude as a quaternion (x, y, z, w) of R, or None for a raw IMU.
        orientation_variance:
            Variance of the orientation's error per axis, rad^2 (white from sample to sample).
        specific_force:
            Accelerometer reading in base_link, m/s^2 (needed without ``orientation``).
        gyro_variance, accel_variance:
            Variance of this sample's white noise per axis, (rad/s)^2 and (m/s^2)^2: the
            density squared times the sample rate.

        Raises
        ------
        OdometryError
            For non-finite input, a time earlier than the previous sample, a raw IMU without
            a specific force, or an orientation that comes and goes; the estimate is kept.
        """
        omega = _finite("angular velocity", angular_velocity, 3)
        quat = None if orientation is None else _finite("orientation", orientation, 4)
        force = None if specific_force is None else _finite("specific force", specific_force, 3)
        variances = (orientation_variance, gyro_variance, accel_variance)
        if not math.isfinite(time) or not all(math.isfinite(v) and v >= 0.0 for v in variances):
            raise OdometryError(f"IMU time {time} or variances {variances} not finite and >= 0")
        if quat is None and force is None:
            raise OdometryError("the IMU gives neither orientation nor specific force: "
                                "no attitude to roll with")
        measured = None if quat is None else _rotation(quat)
        variance = max(orientation_variance, VARIANCE_FLOOR)
        self._gyro_variance = max(gyro_variance, VARIANCE_FLOOR)
        self._accel_variance = max(accel_variance, VARIANCE_FLOOR)
        if self._last is None:
            self._initialise(time, measured, force, variance)
        else:
            if self._raw != (measured is None):
                raise OdometryError("the IMU's orientation came and went: the estimate started "
                                    f"{'without' if self._raw else 'with'} it")
            dt = time - self._last[0]
            if dt < 0.0:
                raise OdometryError(f"IMU time went backwards: {time} s after {self._last[0]} s")
            self._propagate(dt, omega, measured, force)
            self._orientation_variance = (self._orientation_variance[0], variance)
        if self.settings.rest[0] <= time - self._start < self.settings.rest[1]:
            self._zero_rate_update(omega)
        if self._raw:
            self._constraint_update(omega)
        self._last = (time, omega, force)
        return self._publish(time, omega)

    def _initialise(self, time: float, measured: Array | None, force: Array | None,
                    variance: float) -> None:
        s, n = self.settings, self.settings.noise
        self._start = time
        self._raw = measured is None
        P = np.zeros((N_STATES, N_STATES))
        P[WHITE, WHITE] = np.eye(3) * self._gyro_variance
        P[BG, BG] = np.eye(3) * n.gyro_turn_on ** 2
        P[BA, BA] = np.eye(3) * n.accel_turn_on ** 2
        if measured is not None:
            self._R = measured
            self._orientation_variance = (variance, variance)
        else:
            assert force is not None
            # At rest: the accelerometer reads R^T g e_z + b_a + white; the heading defines odom.
            roll = math.atan2(force[1], force[2])
            pitch = math.atan2(-force[0], math.hypot(force[1], force[2]))
            self._R = _euler_rotation(roll, pitch, 0.0)
            # Tilt error from the accelerometer's error u = R (b_a + white): e_z × δθ = -u_h / g.
            A = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) @ self._R / s.gravity
            white = np.eye(3) * self._accel_variance
            P[THETA, THETA] = A @ (P[BA, BA] + white) @ A.T
            P[THETA, BA] = A @ P[BA, BA]
            P[BA, THETA] = P[THETA, BA].T
        self._P = P + np.eye(N_STATES) * VARIANCE_FLOOR
        self._yaw = _euler(self._R)[2]

    def _propagate(self, dt: float, omega: Array, measured: Array | None, force: Array | None) -> None:
        s = self.settings
        assert self._last is not None
        _, omega0, force0 = self._last
        R0 = self._R
        # The previous sample less the part of its white noise the update attributed to it.
        rate0, rate1 = omega0 - self._bg - self._white, omega - self._bg
        self._white = np.zeros(3)
        # Trapezoid plus the two-sample coning term (Savage, strapdown attitude algorithms).
        R1 = R0 @ _exp(0.5 * (rate0 + rate1) * dt + np.cross(rate0, rate1) * dt * dt / 12.0)
        if measured is not None:
            R1 = measured
        # ∫ ω_w dt over the step: the world rotation vector of R1 R0^T less the same coning term
        # (second-order Magnus), so rolling with an exact attitude is exact to O(dt^4) a step.
        w0, w1 = R0 @ rate0, R1 @ rate1
        turn = _log(R1 @ R0.T) + np.cross(w0, w1) * dt * dt / 12.0
        step = s.radius * (_S @ turn)[:2]
        self._p = self._p + step
        self._distance += float(np.linalg.norm(step))
        self._R = R1
        if measured is not None:
            # Rolling follows the measured attitude: p - p_0 = r S (θ - θ_0) to first order, so the
            # position's error is the attitude's now and at the start (_publish); only the gyro
            # bias (for the twist) is a state.
            self._P[BG, BG] += np.eye(3) * self._continuous_noise(dt)[6] * dt
            return
        assert force is not None and force0 is not None
        a0, a1 = R0 @ (force0 - self._ba), R1 @ (force - self._ba)
        self._v = self._v + dt * (0.5 * (a0 + a1) - s.gravity * _E_Z)
        # Error dynamics at the new sample. The gyro's white noise enters the trapezoid as
        # (n_k + n_k+1) dt / 2: the old sample's is the WHITE state, the new one's replaces it.
        F = np.zeros((N_STATES, N_STATES))
        G = np.zeros((N_STATES, 12))
        gyro = np.zeros((N_STATES, 3))
        F[THETA, BG] = -R1
        F[VEL, THETA] = -_skew(a1)
        F[VEL, BA] = -R1
        F[POS, THETA] = -s.radius * (_S @ _skew(w1))[:2]
        F[POS, BG] = -s.radius * (_S @ R1)[:2]
        gyro[THETA] = -R1
        gyro[POS] = -s.radius * (_S @ R1)[:2]
        G[VEL, 3:6] = -R1
        G[BG, 6:9] = np.eye(3)
        G[BA, 9:12] = np.eye(3)
        Phi = np.eye(N_STATES) + F * dt
        Phi[:, WHITE] += gyro * (0.5 * dt)
        Phi[WHITE, WHITE] = 0.0
        noise = self._continuous_noise(dt)
        noise[0:3] = 0.0
        half = gyro * (0.5 * dt)
        P = Phi @ self._P @ Phi.T + (G * noise) @ G.T * dt + half @ half.T * self._gyro_variance
        P[:, WHITE] = half * self._gyro_variance
        P[WHITE, :] = P[:, WHITE].T
        P[WHITE, WHITE] = np.eye(3) * self._gyro_variance
        self._P = 0.5 * (P + P.T)

    def _update(self, residual: Array, H: Array, noise: Array, index: NDArray[np.intp]) -> None:
        """Kalman update of the error states ``index`` (Joseph form), then injection."""
        P = self._P[np.ix_(index, index)]
        Hs = H[:, index]
        S = Hs @ P @ Hs.T + noise
        K = np.linalg.solve(S, Hs @ P).T
        dx = K @ residual
        I_KH = np.eye(len(index)) - K @ Hs
        self._P[np.ix_(index, index)] = I_KH @ P @ I_KH.T + K @ noise @ K.T
        full = np.zeros(N_STATES)
        full[index] = dx
        self._R = _exp(full[THETA]) @ self._R
        self._v = self._v + full[VEL]
        self._p = self._p + full[POS]
        self._bg = self._bg + full[BG]
        self._ba = self._ba + full[BA]
        self._white = self._white + full[WHITE]

    def _zero_rate_update(self, omega: Array) -> None:
        """At rest the gyro reads its bias plus white noise."""
        H = np.zeros((3, N_STATES))
        H[:, BG] = np.eye(3)
        if self._raw:
            H[:, WHITE] = np.eye(3)
            self._update(omega - self._bg - self._white, H, np.eye(3) * VARIANCE_FLOOR,
                         np.arange(N_STATES))
        else:
            self._update(omega - self._bg, H, np.eye(3) * self._gyro_variance, np.arange(N_STATES)[BG])

    def _constraint_update(self, omega: Array) -> None:
        """The inertial velocity must be the rolling velocity r S R ω."""
        r = self.settings.radius
        w_world = self._R @ (omega - self._bg - self._white)
        residual = r * (_S @ w_world) - self._v
        H = np.zeros((3, N_STATES))
        H[:, THETA] = r * _S @ _skew(w_world)
        H[:, VEL] = np.eye(3)
        H[:, BG] = r * _S @ self._R
        H[:, WHITE] = r * _S @ self._R
        self._update(residual, H, np.eye(3) * VELOCITY_CONSTRAINT_FLOOR, np.arange(N_STATES))

    def _pose_blocks(self) -> tuple[Array, Array, Array]:
        """Covariances of position (2 x 2), attitude error in world axes (3 x 3) and their
        cross term (2 x 3)."""
        if self._raw:
            return self._P[POS, POS], self._P[THETA, THETA], self._P[POS, THETA]
        first, now = self._orientation_variance
        r = self.settings.radius
        S2 = _S[:2]
        attitude = np.eye(3) * now
        position = r * r * (first + now) * (S2 @ S2.T)
        return position, attitude, r * S2 @ attitude

    def _publish(self, time: float, omega: Array) -> RollingState:
        s = self.settings
        roll, pitch, yaw = _euler(self._R)
        self._yaw += _wrap(yaw - self._yaw)
        rate = omega - self._bg
        velocity = s.radius * (_S @ (self._R @ rate))
        position, attitude, cross = self._pose_blocks()
        # Attitude error in world axes -> Euler angles: δ(roll, pitch, yaw) = W^-1 δθ.
        J = np.linalg.inv(_euler_rate_matrix(roll, pitch, yaw))
        cov = np.eye(6) * VARIANCE_FLOOR
        cov[:2, :2] = position
        cov[3:, 3:] = J @ attitude @ J.T
        cov[:2, 3:] = cross @ J.T
        cov[3:, :2] = cov[:2, 3:].T
        self.state = RollingState(
            time=time,
            position=(float(self._p[0]), float(self._p[1]), s.radius),
            attitude=(roll, pitch, self._yaw),
            orientation=_quaternion(self._R),
            velocity=(float(velocity[0]), float(velocity[1]), 0.0),
            linear_velocity=_vector(self._R.T @ velocity),
            angular_velocity=(float(rate[0]), float(rate[1]), float(rate[2])),
            gyro_bias=(float(self._bg[0]), float(self._bg[1]), float(self._bg[2])),
            distance=self._distance,
            pose_covariance=tuple(float(c) for c in cov.ravel()),
        )
        return self.state


def _finite(what: str, values: Sequence[float], n: int) -> Array:
    array = np.asarray(values, dtype=float)
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise OdometryError(f"{what} must be {n} finite numbers, got {tuple(values)}")
    return array


def _vector(v: Array) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _quaternion(R: Array) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix, w >= 0 (Shepperd's method: the largest pivot)."""
    trace = float(np.trace(R))
    pivots = [trace, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(pivots))
    if k == 0:
        w = 0.5 * math.sqrt(1.0 + trace)
        q = ((R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w)
    elif k == 1:
        x = 0.5 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = (x, (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x), (R[2, 1] - R[1, 2]) / (4 * x))
    elif k == 2:
        y = 0.5 * math.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        q = ((R[0, 1] + R[1, 0]) / (4 * y), y, (R[1, 2] + R[2, 1]) / (4 * y), (R[0, 2] - R[2, 0]) / (4 * y))
    else:
        z = 0.5 * math.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        q = ((R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z), z, (R[1, 0] - R[0, 1]) / (4 * z))
    sign = -1.0 if q[3] < 0.0 else 1.0
    return (sign * float(q[0]), sign * float(q[1]), sign * float(q[2]), sign * float(q[3]))


def _skew(v: Array) -> Array:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _exp(phi: Array) -> Array:
    """Rotation matrix of the rotation vector ``phi`` (Rodrigues)."""
    angle = float(np.linalg.norm(phi))
    K = _skew(phi)
    if angle < 1e-9:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(angle) / angle * K + (1.0 - math.cos(angle)) / angle ** 2 * K @ K


def _log(R: Array) -> Array:
    """Rotation vector of R (inverse of _exp, for angles below pi)."""
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(R)) - 1.0)))
    angle = math.acos(c)
    axial = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return axial if angle < 1e-9 else axial * (angle / math.sin(angle))


def _rotation(q: Array) -> Array:
    """R of a quaternion (x, y, z, w)."""
    norm = float(np.linalg.norm(q))
    if norm < 0.5:
        raise OdometryError(f"orientation quaternion {tuple(q)} is not a rotation")
    x, y, z, w = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _euler_rotation(roll: float, pitch: float, yaw: float) -> Array:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    R: Array = Rz @ Ry @ Rx
    return R


def _euler(R: Array) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return (math.atan2(R[2, 1], R[2, 2]), math.asin(max(-1.0, min(1.0, -R[2, 0]))),
            math.atan2(R[1, 0], R[0, 0]))


def _euler_rate_matrix(roll: float, pitch: float, yaw: float) -> Array:
    """W with ω_w = W (roll_rate, pitch_rate, yaw_rate)."""
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([[cp * cy, -sy, 0.0], [cp * sy, cy, 0.0], [-sp, 0.0, 1.0]])


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
