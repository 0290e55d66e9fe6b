"""Eq. (5) odometry against closed-form paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rrrobot_estimator.unicycle import NoiseModel, OdometryError, UnicycleOdometry
from rrrobot_msgs_py.imu_noise import ImuNoiseSpec


def integrate(odometry: UnicycleOdometry, roll_rate, yaw, seconds: float, dt: float = 1e-3):  # type: ignore[no-untyped-def]
    state = None
    for k in range(round(seconds / dt) + 1):
        t = k * dt
        state = odometry.update(t, roll_rate(t) * 0.0, yaw(t), roll_rate(t))
    return state


def test_positive_roll_moves_right() -> None:
    """Positive roll lifts the left side: the body rolls towards -y (eq. 5 at yaw 0)."""
    odo = UnicycleOdometry(radius=0.2)
    state = integrate(odo, lambda t: 0.5, lambda t: 0.0, 2.0)
    np.testing.assert_allclose((state.x, state.y), (0.0, -0.2 * 0.5 * 2.0), atol=1e-12)
    np.testing.assert_allclose(state.distance, 0.2, rtol=1e-12)


def test_heading_rotates_the_motion() -> None:
    odo = UnicycleOdometry(radius=0.1)
    state = integrate(odo, lambda t: 1.0, lambda t: math.pi / 2, 1.0)
    np.testing.assert_allclose((state.x, state.y), (0.1, 0.0), atol=1e-12)


def test_circle_with_constant_yaw_rate() -> None:
    """nu constant, yaw = w t: X = nu (1 - cos w t)/w, Y = -nu sin(w t)/w."""
    r, rate, w, seconds = 0.2, 0.3, 0.7, 5.0
    odo = UnicycleOdometry(radius=r)
    state = integrate(odo, lambda t: rate, lambda t: math.atan2(math.sin(w * t), math.cos(w * t)), seconds)
    nu = r * rate
    np.testing.assert_allclose(state.x, nu * (1 - math.cos(w * seconds)) / w, rtol=1e-6)
    np.testing.assert_allclose(state.y, -nu * math.sin(w * seconds) / w, rtol=1e-6)
    # yaw is unwrapped across +-pi
    np.testing.assert_allclose(state.yaw, w * seconds, rtol=1e-9)


def test_covariance_grows_and_is_never_zero() -> None:
    odo = UnicycleOdometry()
    first = odo.update(0.0, 0.0, 0.0, 0.0)
    assert first.position_variance > 0.0 and first.yaw_variance > 0.0
    state = integrate(odo, lambda t: 1.0, lambda t: 0.0, 1.0)
    assert state.position_variance > first.position_variance


def test_bad_samples_rejected_state_kept() -> None:
    odo = UnicycleOdometry()
    odo.update(1.0, 0.0, 0.0, 0.1)
    before = odo.state
    with pytest.raises(OdometryError):
        odo.update(2.0, math.nan, 0.0, 0.1)
    with pytest.raises(OdometryError):
        odo.update(0.5, 0.0, 0.0, 0.1)
    assert odo.state == before
    with pytest.raises(OdometryError):
        UnicycleOdometry(radius=0.0)


def test_gyro_noise_variance_matches_monte_carlo() -> None:
    """Straight roll at 0.5 rad/s for 10 s (100 Hz) with a noisy roll-rate gyro (white,
    turn-on bias, bias walk): over 300 seeds the y error's variance is the reported one
    within 20 % (the standard error of a variance from 300 draws is 8 %); x stays exact."""
    spec = ImuNoiseSpec(gyro_noise_density=2.4e-4, gyro_turn_on=1e-4, gyro_random_walk=1e-5)
    rate, seconds, r = 100.0, 10.0, 0.2
    variance = spec.gyro_sample_variance(rate)
    rng = np.random.default_rng(5)
    errors = []
    for _ in range(300):
        odo = UnicycleOdometry(radius=r, noise=NoiseModel(position_per_metre=0.0, imu=spec))
        bias = spec.gyro_turn_on * rng.standard_normal()
        n = round(seconds * rate)
        walk = np.cumsum(spec.gyro_random_walk / math.sqrt(rate) * rng.standard_normal(n + 1))
        white = math.sqrt(variance) * rng.standard_normal(n + 1)
        for k in range(n + 1):
            state = odo.update(k / rate, 0.0, 0.0, 0.5 + bias + walk[k] + white[k], gyro_variance=variance)
        errors.append(state.y + r * 0.5 * seconds)
    np.testing.assert_allclose(np.var(errors), state.position_variance, rtol=0.2)
    assert state.x == 0.0


def test_a_whole_run_at_once_is_the_run_sample_by_sample() -> None:
    """rrrobot_estimator.batch compiles eq. (5)'s step: the same estimates, bit for bit,
    with every variance term in play."""
    from rrrobot_estimator.batch import unicycle_track

    noise = NoiseModel(imu=ImuNoiseSpec(gyro_turn_on=1e-4, gyro_random_walk=1e-5))
    times = np.arange(2000) * 0.005
    yaw = np.angle(np.exp(1j * (0.8 * times + 0.3 * np.sin(0.7 * times))))  # turning, wrapped to +-pi
    roll_rate = 0.4 * np.cos(1.3 * times)
    odometry = UnicycleOdometry(radius=0.2, noise=noise)
    states = [odometry.update(t, 0.1, y, w, 0.0, 3e-6) for t, y, w in zip(times, yaw, roll_rate, strict=True)]
    track = unicycle_track(UnicycleOdometry(radius=0.2, noise=noise), times, yaw, roll_rate, 3e-6)
    expected = [(s.x, s.y, s.yaw, *s.velocity, s.position_variance, s.yaw_variance) for s in states]
    np.testing.assert_array_equal(track, expected)
    assert abs(track[-1, 2]) > math.pi  # unwrapped
