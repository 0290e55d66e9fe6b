"""The IMU's noise figures, shared by the simulator (which adds the noise) and the odometry
(which propagates its covariance from the same figures).

The model is the one of the Gazebo IMU sensor (gz-sensors ``GaussianNoiseModel``) and of
Kalibr's ``imu.yaml``: per axis, for the gyro and the accelerometer alike,

    measured = true + bias + white,   white ~ N(0, density^2 / dt) per sample,
    bias_k+1 = bias_k + N(0, random_walk^2 dt),   bias_0 ~ N(0, turn_on^2),

with the densities continuous-time figures (the square roots of the power spectral
densities) and dt the sample period.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any


@dataclass(frozen=True, kw_only=True)
class ImuNoiseSpec:
    """Continuous-time noise figures of one IMU, per axis.

    Attributes
    ----------
    gyro_noise_density:
        Gyro white noise, rad/s/sqrt(Hz) (the angle random walk).
    gyro_random_walk:
        Gyro bias random walk, rad/s^2/sqrt(Hz).
    gyro_turn_on:
        Standard deviation of the gyro's turn-on bias, rad/s.
    accel_noise_density:
        Accelerometer white noise, m/s^2/sqrt(Hz).
    accel_random_walk:
        Accelerometer bias random walk, m/s^3/sqrt(Hz).
    accel_turn_on:
        Standard deviation of the accelerometer's turn-on bias, m/s^2.
    """

    gyro_noise_density: float = 0.0
    gyro_random_walk: float = 0.0
    gyro_turn_on: float = 0.0
    accel_noise_density: float = 0.0
    accel_random_walk: float = 0.0
    accel_turn_on: float = 0.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"IMU {name} must be finite and >= 0, got {value}")

    def gyro_sample_variance(self, rate: float) -> float:
        """Variance of the gyro's white noise in one sample at ``rate`` Hz, (rad/s)^2."""
        return self.gyro_noise_density ** 2 * rate

    def accel_sample_variance(self, rate: float) -> float:
        """Variance of the accelerometer's white noise in one sample at ``rate`` Hz, (m/s^2)^2."""
        return self.accel_noise_density ** 2 * rate


PRESETS = {
    "ideal": ImuNoiseSpec(),
    # A consumer-grade MEMS IMU of the BMI088 class after an at-rest turn-on calibration.
    "consumer": ImuNoiseSpec(gyro_noise_density=2.4e-4, gyro_random_walk=1e-5, gyro_turn_on=1e-4,
                             accel_noise_density=1.7e-3, accel_random_walk=1e-4, accel_turn_on=0.02),
}
"""The ``imu_preset`` choices."""

PARAMETER_FIELDS = {"imu_gyro_noise_density": "gyro_noise_density",
                    "imu_gyro_random_walk": "gyro_random_walk",
                    "imu_accel_noise_density": "accel_noise_density",
                    "imu_accel_random_walk": "accel_random_walk"}
"""ROS parameter -> ImuNoiseSpec field; 0 keeps the preset's figure."""


def from_parameters(values: Mapping[str, Any]) -> ImuNoiseSpec:
    """The figures of ``imu_preset`` with every non-zero explicit figure in its place."""
    preset = PRESETS[values["imu_preset"]]
    explicit = {field: float(values[name]) for name, field in PARAMETER_FIELDS.items() if values[name]}
    return replace(preset, **explicit)
