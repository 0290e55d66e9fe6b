"""Exact synthetic rolling trajectories, to test an estimator independently of the simulator.

An attitude history R(t) = Rz(yaw) Ry(pitch) Rx(roll) is given in closed form — at rest,
then rocking like a gait: sums of sinusoids under a C2 envelope around a nose-down pitch —
and everything else follows from the rolling kinematics exactly: the world angular velocity
and acceleration by differentiation, B's velocity v_B = ω_w × (r e_z) and acceleration
a_B = α_w × (r e_z), B's position by Simpson quadrature on a grid ten times finer than the
samples, and what an ideal IMU at B reads: ω in base_link and the specific force
R^T (a_B + g e_z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class Rocking:
    """The attitude history: angle_i(t) = centre_i + e(t) sum_j A_ij sin(w_j t + phase_ij).

    Attributes
    ----------
    centre:
        (roll, pitch, yaw) at rest, rad.
    amplitude, phase:
        Per angle (rows: roll, pitch, yaw), per frequency (columns), rad.
    frequency:
        Angular frequencies w_j, rad/s.
    rest:
        Seconds at rest before the envelope e starts.
    ramp:
        Seconds the envelope takes from 0 to 1 (a quintic smoothstep: C2).
    """

    centre: tuple[float, float, float] = (0.0, -0.35, 0.0)
    amplitude: tuple[tuple[float, ...], ...] = ((0.03, 0.004), (0.05, 0.006), (0.02, 0.015))
    phase: tuple[tuple[float, ...], ...] = ((0.0, 0.3), (1.2, 2.0), (2.1, 0.7))
    frequency: tuple[float, ...] = (5.0, 0.21)
    rest: float = 2.0
    ramp: float = 1.0

    def angles(self, t: Array) -> tuple[Array, Array, Array]:
        """Angles, rates and accelerations, each (len(t), 3): roll, pitch, yaw."""
        s = np.clip((t - self.rest) / self.ramp, 0.0, 1.0)
        e = s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)
        de = 30.0 * s ** 2 * (1.0 - s) ** 2 / self.ramp
        dde = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / self.ramp ** 2
        A, phi, w = np.array(self.amplitude), np.array(self.phase), np.array(self.frequency)
        arg = w[None, None, :] * t[:, None, None] + phi[None, :, :]
        S = (A * np.sin(arg)).sum(axis=2)
        dS = (A * w * np.cos(arg)).sum(axis=2)
        ddS = (-A * w ** 2 * np.sin(arg)).sum(axis=2)
        angle = np.array(self.centre) + e[:, None] * S
        rate = de[:, None] * S + e[:, None] * dS
        acc = dde[:, None] * S + 2.0 * de[:, None] * dS + e[:, None] * ddS
        return angle, rate, acc


@dataclass(frozen=True)
class Trajectory:
    """Samples of one synthetic run at the sample rate (SI units, world = odom at t = 0).

    Attributes
    ----------
    time:
        (N,), s.
    attitude:
        (N, 3) roll, pitch, yaw, rad.
    quaternion:
        (N, 4) x, y, z, w of R.
    position:
        (N, 3) B in the world, m (z is the radius).
    velocity:
        (N, 3) B's velocity in the world, m/s.
    angular_velocity:
        (N, 3) ω in base_link, rad/s: an ideal gyro.
    specific_force:
        (N, 3) R^T (a_B + g e_z) in base_link, m/s^2: an ideal accelerometer.
    """

    time: Array
    attitude: Array
    quaternion: Array
    position: Array
    velocity: Array
    angular_velocity: Array
    specific_force: Array


def trajectory(rocking: Rocking, duration: float, rate: float = 200.0, *, radius: float = 0.2,
               gravity: float = 9.81) -> Trajectory:
    """Sample ``rocking`` for ``duration`` s at ``rate`` Hz, rolling on a hull of ``radius``."""
    n = round(duration * rate)
    fine = 10
    t_fine = np.arange(n * fine + 1) / (rate * fine)
    angle, rate_e, acc_e = rocking.angles(t_fine)
    omega_w, alpha_w = _world_rates(angle, rate_e, acc_e)
    v = radius * np.stack([omega_w[:, 1], -omega_w[:, 0], np.zeros(len(t_fine))], axis=1)
    a = radius * np.stack([alpha_w[:, 1], -alpha_w[:, 0], np.zeros(len(t_fine))], axis=1)
    # Simpson over each pair of fine steps, accumulated at every sample.
    h = 1.0 / (rate * fine)
    pairs = (v[0:-1:2] + 4.0 * v[1::2] + v[2::2]) * h / 3.0
    cumulative = np.vstack([np.zeros((1, 3)), np.cumsum(pairs, axis=0)])
    position = cumulative[:: fine // 2] + np.array([0.0, 0.0, radius])
    k = np.arange(n + 1) * fine
    R = _rotations(angle[k])
    body = np.einsum("nji,nj->ni", R, omega_w[k])
    force = np.einsum("nji,nj->ni", R, a[k] + np.array([0.0, 0.0, gravity]))
    return Trajectory(time=t_fine[k], attitude=angle[k], quaternion=_quaternions(angle[k]),
                      position=position, velocity=v[k], angular_velocity=body, specific_force=force)


def _world_rates(angle: Array, rate: Array, acc: Array) -> tuple[Array, Array]:
    """ω_w = W(pitch, yaw) (roll, pitch, yaw rates) and its derivative α_w."""
    p, y = angle[:, 1], angle[:, 2]
    dr, dp, dy = rate.T
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    omega = np.stack([dr * cp * cy - dp * sy, dr * cp * sy + dp * cy, dy - dr * sp], axis=1)
    ddr, ddp, ddy = acc.T
    alpha = np.stack([
        ddr * cp * cy + dr * (-sp * dp * cy - cp * sy * dy) - ddp * sy - dp * cy * dy,
        ddr * cp * sy + dr * (-sp * dp * sy + cp * cy * dy) + ddp * cy - dp * sy * dy,
        ddy - ddr * sp - dr * cp * dp,
    ], axis=1)
    return omega, alpha


def _rotations(angle: Array) -> Array:
    cr, sr = np.cos(angle[:, 0]), np.sin(angle[:, 0])
    cp, sp = np.cos(angle[:, 1]), np.sin(angle[:, 1])
    cy, sy = np.cos(angle[:, 2]), np.sin(angle[:, 2])
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=1),
        np.stack([-sp, cp * sr, cp * cr], axis=1),
    ], axis=1)


def _quaternions(angle: Array) -> Array:
    cr, sr = np.cos(angle[:, 0] / 2), np.sin(angle[:, 0] / 2)
    cp, sp = np.cos(angle[:, 1] / 2), np.sin(angle[:, 1] / 2)
    cy, sy = np.cos(angle[:, 2] / 2), np.sin(angle[:, 2] / 2)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)
