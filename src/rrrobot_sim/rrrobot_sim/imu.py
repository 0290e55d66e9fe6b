"""The simulated IMU's errors: white noise, bias random walk and turn-on bias, per axis, for
the gyro and the accelerometer (the model of ``rrrobot_msgs_py.imu_noise``).

One sample per call at a fixed rate, all draws from one seeded generator (numpy's PCG64), so
the same seed gives the same samples, bit for bit, on every run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py import imu_noise
from rrrobot_msgs_py.imu_noise import ImuNoiseSpec

Vector = tuple[float, float, float]


class ImuNoise:
    """Adds the errors of ``spec`` to exact IMU samples taken at ``rate`` Hz.

    Parameters
    ----------
    spec:
        Noise figures (densities, random walks, turn-on bias spreads).
    rate:
        Sample rate, Hz: the white noise per sample is density * sqrt(rate).
    seed:
        Seed of every draw.
    gyro_bias, accel_bias:
        The turn-on biases (rad/s, m/s^2), or None to draw them from the spec's spreads.
        The draws are made either way, so a given bias leaves the rest of the noise as it was.
    """

    def __init__(self, spec: ImuNoiseSpec, rate: float, seed: int, *,
                 gyro_bias: Sequence[float] | None = None,
                 accel_bias: Sequence[float] | None = None) -> None:
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"IMU rate must be > 0 Hz, got {rate}")
        self.spec = spec
        self.rate = float(rate)
        self.seed = seed
        self._explicit = (gyro_bias, accel_bias)
        self.reset()

    def reset(self) -> None:
        """Back to the turn-on state: the same seed, the same biases, the same samples again."""
        s = self.spec
        self._rng = np.random.default_rng(self.seed)
        drawn = self._rng.standard_normal(6) * np.repeat([s.gyro_turn_on, s.accel_turn_on], 3)
        gyro, accel = self._explicit
        self._bias = np.concatenate([drawn[:3] if gyro is None else np.asarray(gyro, float),
                                     drawn[3:] if accel is None else np.asarray(accel, float)])
        self._white = np.repeat([s.gyro_noise_density, s.accel_noise_density], 3) * math.sqrt(self.rate)
        self._walk = np.repeat([s.gyro_random_walk, s.accel_random_walk], 3) / math.sqrt(self.rate)
        self._exact = not (self._white.any() or self._walk.any() or self._bias.any())

    @property
    def gyro_bias(self) -> Vector:
        """The gyro bias now, rad/s."""
        return _vector(self._bias[:3])

    @property
    def accel_bias(self) -> Vector:
        """The accelerometer bias now, m/s^2."""
        return _vector(self._bias[3:])

    def sample(self, angular_velocity: Sequence[float],
               specific_force: Sequence[float]) -> tuple[Vector, Vector]:
        """(gyro, accelerometer) readings of one sample of the true ω (rad/s) and specific
        force (m/s^2), both in base_link; then the biases walk on by one sample period."""
        if self._exact:  # the values as they are (adding zeros would turn -0.0 into 0.0)
            return _vector(np.asarray(angular_velocity, float)), _vector(np.asarray(specific_force, float))
        draw = self._rng.standard_normal(12)
        exact = np.concatenate([np.asarray(angular_velocity, float), np.asarray(specific_force, float)])
        measured = exact + self._bias + self._white * draw[:6]
        self._bias = self._bias + self._walk * draw[6:]
        return _vector(measured[:3]), _vector(measured[3:])

    def sample_many(self, angular_velocity: NDArray[np.float64],
                    specific_force: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`sample` of each row of the true ω (n, 3) and specific force (n, 3), in one
        go: the same draws from the same stream, the same sums in the same order, so the same
        readings (n, 3) and (n, 3) as n calls, and the biases walked on as far."""
        exact = np.column_stack([np.asarray(angular_velocity, float), np.asarray(specific_force, float)])
        if self._exact:
            return exact[:, :3], exact[:, 3:]
        draws = self._rng.standard_normal((len(exact), 12))  # numpy draws 12 per row, in order
        # Row k of the cumulative sum is the bias at sample k (sequential sums, as sample adds).
        biases = np.cumsum(np.vstack([self._bias, self._walk * draws[:, 6:]]), axis=0)
        measured = (exact + biases[:-1]) + self._white * draws[:, :6]
        self._bias = biases[-1]
        return measured[:, :3], measured[:, 3:]

    @property
    def angular_velocity_variance(self) -> float:
        """Variance of one gyro sample's white noise per axis, (rad/s)^2."""
        return self.spec.gyro_sample_variance(self.rate)

    @property
    def linear_acceleration_variance(self) -> float:
        """Variance of one accelerometer sample's white noise per axis, (m/s^2)^2."""
        return self.spec.accel_sample_variance(self.rate)


def _vector(values: NDArray[np.float64]) -> Vector:
    return (float(values[0]), float(values[1]), float(values[2]))


@dataclass(frozen=True)
class ImuReading:
    """What the simulated IMU reports at one instant (SI units, base_link).

    ``attitude`` (roll, pitch, yaw) is the true one, reported only if ``orientation_provided``
    (a raw IMU's is not); ``specific_force`` is None where the model has none (the pinned
    models). The variances are per axis, per sample.
    """

    attitude: tuple[float, float, float]
    orientation_provided: bool
    angular_velocity: Vector
    specific_force: Vector | None
    angular_velocity_variance: float
    linear_acceleration_variance: float


class ImuSensor:
    """The simulator's IMU: exact values in, what the sensor reports out (``imu_*`` parameters).

    Parameters
    ----------
    noise:
        The noise model (its rate is the publish rate).
    orientation:
        Whether the orientation field carries the true attitude (``imu_orientation: true``).
    """

    def __init__(self, noise: ImuNoise, *, orientation: bool = True) -> None:
        self.noise = noise
        self.orientation = orientation

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ImuSensor:
        """From the simulator's parameters: the preset, explicit figures and biases, the seed."""
        gyro_bias, accel_bias = values["imu_gyro_bias"], values["imu_accel_bias"]
        noise = ImuNoise(imu_noise.from_parameters(values), float(values["publish_rate"]),
                         int(values["imu_seed"]), gyro_bias=gyro_bias or None, accel_bias=accel_bias or None)
        return cls(noise, orientation=values["imu_orientation"] == "true")

    def read(self, attitude: tuple[float, float, float], angular_velocity: Sequence[float],
             specific_force: Sequence[float] | None) -> ImuReading:
        """One sample of the true attitude (rad), ω (rad/s) and specific force (m/s^2)."""
        gyro, accel = self.noise.sample(angular_velocity, specific_force or (0.0, 0.0, 0.0))
        return ImuReading(
            attitude=attitude, orientation_provided=self.orientation,
            angular_velocity=gyro,
            specific_force=None if specific_force is None else accel,
            angular_velocity_variance=self.noise.angular_velocity_variance,
            linear_acceleration_variance=self.noise.linear_acceleration_variance,
        )
