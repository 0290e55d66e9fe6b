"""The IMU noise model against its definition: Allan deviation of the white noise, variance
growth of the bias random walk, spread of the turn-on bias, determinism (fixed seeds; each
statistical tolerance is stated where it is checked)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rrrobot_msgs_py import imu_noise
from rrrobot_msgs_py.imu_noise import PRESETS, ImuNoiseSpec
from rrrobot_sim.imu import ImuNoise, ImuSensor

RATE = 200.0


def readings(noise: ImuNoise, n: int) -> np.ndarray:  # type: ignore[type-arg]
    rows = [noise.sample((0.1, -0.2, 0.3), (0.0, 0.0, 9.81)) for _ in range(n)]
    return np.array([(*g, *a) for g, a in rows]) - (0.1, -0.2, 0.3, 0.0, 0.0, 9.81)


def allan_deviation(x: np.ndarray, m: int) -> np.ndarray:  # type: ignore[type-arg]
    """Non-overlapping Allan deviation of rate samples x at cluster size m (per column)."""
    clusters = x[: len(x) // m * m].reshape(-1, m, x.shape[1]).mean(axis=1)
    return np.sqrt(0.5 * np.mean(np.diff(clusters, axis=0) ** 2, axis=0))


def test_consumer_preset_figures() -> None:
    c = PRESETS["consumer"]
    assert (c.gyro_noise_density, c.gyro_random_walk, c.gyro_turn_on) == (2.4e-4, 1e-5, 1e-4)
    assert (c.accel_noise_density, c.accel_random_walk, c.accel_turn_on) == (1.7e-3, 1e-4, 0.02)
    assert PRESETS["ideal"] == ImuNoiseSpec()


def test_ideal_is_exact() -> None:
    assert np.all(readings(ImuNoise(PRESETS["ideal"], RATE, 3), 100) == 0.0)


def test_white_noise_allan_deviation_at_one_second_is_the_density() -> None:
    """White noise of density N: sigma_A(tau) = N / sqrt(tau); 600 s of samples at 50 Hz, 1 s
    clusters, 599 differences per axis: within 10 % (about 3.5 standard errors)."""
    spec = ImuNoiseSpec(gyro_noise_density=2.4e-4, accel_noise_density=1.7e-3)
    errors = readings(ImuNoise(spec, 50.0, 11, gyro_bias=(0, 0, 0), accel_bias=(0, 0, 0)), 600 * 50)
    np.testing.assert_allclose(allan_deviation(errors, 50), [2.4e-4] * 3 + [1.7e-3] * 3, rtol=0.1)
    # One sample: density * sqrt(rate), and what the message's covariance says.
    noise = ImuNoise(spec, 50.0, 0)
    np.testing.assert_allclose(errors.std(axis=0), np.sqrt([noise.angular_velocity_variance] * 3
                                                           + [noise.linear_acceleration_variance] * 3),
                               rtol=0.02)


def test_bias_random_walk_variance_grows_linearly() -> None:
    """Var(b(T) - b(0)) = K^2 T whatever the rate: 1000 walks (seeds) of 10 s at 10 Hz, 3000
    axis samples per sensor (standard error 2.6 %), 10 %."""
    spec = ImuNoiseSpec(gyro_random_walk=1e-5, accel_random_walk=1e-4)
    steps = []
    for seed in range(1000):
        noise = ImuNoise(spec, 10.0, seed)
        start = noise.gyro_bias + noise.accel_bias
        for _ in range(100):
            noise.sample((0, 0, 0), (0, 0, 0))
        steps.append(np.subtract(noise.gyro_bias + noise.accel_bias, start))
    var = np.var(np.array(steps), axis=0)
    np.testing.assert_allclose(var[:3].mean(), 1e-10 * 10.0, rtol=0.1)
    np.testing.assert_allclose(var[3:].mean(), 1e-8 * 10.0, rtol=0.1)


def test_turn_on_bias_spread_and_override() -> None:
    """Turn-on biases over 2000 seeds (6000 axis draws): standard deviation within 5 %."""
    spec = PRESETS["consumer"]
    draws = np.array([ImuNoise(spec, RATE, s).gyro_bias + ImuNoise(spec, RATE, s).accel_bias
                      for s in range(2000)])
    np.testing.assert_allclose(draws[:, :3].std(), 1e-4, rtol=0.05)
    np.testing.assert_allclose(draws[:, 3:].std(), 0.02, rtol=0.05)
    given = ImuNoise(spec, RATE, 5, gyro_bias=(1e-3, 0.0, -1e-3))
    assert given.gyro_bias == (1e-3, 0.0, -1e-3)
    assert given.accel_bias == ImuNoise(spec, RATE, 5).accel_bias


def test_same_seed_same_samples_reset_replays() -> None:
    a, b = ImuNoise(PRESETS["consumer"], RATE, 42), ImuNoise(PRESETS["consumer"], RATE, 42)
    first = readings(a, 50)
    assert np.array_equal(first, readings(b, 50))
    assert not np.array_equal(first, readings(ImuNoise(PRESETS["consumer"], RATE, 43), 50))
    a.reset()
    assert np.array_equal(first, readings(a, 50))


def test_explicit_parameters_override_the_preset() -> None:
    values = {"imu_preset": "consumer", "imu_gyro_noise_density": 1e-3, "imu_gyro_random_walk": 0.0,
              "imu_accel_noise_density": 0.0, "imu_accel_random_walk": 2e-4}
    spec = imu_noise.from_parameters(values)
    assert spec.gyro_noise_density == 1e-3 and spec.accel_random_walk == 2e-4
    assert spec.gyro_random_walk == 1e-5 and spec.accel_noise_density == 1.7e-3


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_bad_figures_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="gyro_noise_density"):
        ImuNoiseSpec(gyro_noise_density=bad)
    with pytest.raises(ValueError, match="rate"):
        ImuNoise(ImuNoiseSpec(), bad, 0)


def test_sensor_from_the_simulator_parameters() -> None:
    """Defaults: exact, with the true attitude; a raw consumer IMU with a given gyro bias."""
    from rrrobot_msgs_py.parameters import resolve

    sim = resolve([])["simulator"]
    exact = ImuSensor.from_values(sim).read((0.1, -0.35, 0.2), (0.1, -0.2, 0.3), (0.0, 0.0, 9.81))
    assert exact.orientation_provided and exact.attitude == (0.1, -0.35, 0.2)
    assert exact.angular_velocity == (0.1, -0.2, 0.3)
    assert exact.specific_force == (0.0, 0.0, 9.81) and exact.angular_velocity_variance == 0.0
    sim = resolve([("imu_preset", "consumer"), ("imu_orientation", "none"), ("method", "rolling"),
                   ("imu_gyro_bias", [0.01, 0.0, 0.0]), ("publish_rate", 100.0), ("control_rate", 100.0),
                   ("imu_seed", 9)])["simulator"]
    sensor = ImuSensor.from_values(sim)
    assert sensor.noise.gyro_bias == (0.01, 0.0, 0.0) and sensor.noise.seed == 9
    raw = sensor.read((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)
    assert not raw.orientation_provided and raw.specific_force is None
    np.testing.assert_allclose(raw.angular_velocity_variance, 2.4e-4 ** 2 * 100.0)


@pytest.mark.parametrize("preset", ["ideal", "consumer"])
def test_many_samples_at_once_are_the_samples_one_by_one(preset: str) -> None:
    rng = np.random.default_rng(5)
    omega, force = rng.normal(size=(300, 3)), rng.normal(size=(300, 3))
    one, many = ImuNoise(PRESETS[preset], RATE, 11), ImuNoise(PRESETS[preset], RATE, 11)
    rows = [one.sample(tuple(w), tuple(f)) for w, f in zip(omega, force, strict=True)]
    gyro, accel = many.sample_many(omega[:200], force[:200])
    gyro2, accel2 = many.sample_many(omega[200:], force[200:])  # and it goes on from there
    np.testing.assert_array_equal(np.vstack([gyro, gyro2]), [g for g, _ in rows])
    np.testing.assert_array_equal(np.vstack([accel, accel2]), [a for _, a in rows])
    assert one.gyro_bias == many.gyro_bias
