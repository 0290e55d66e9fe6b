"""Rolling odometry against exact synthetic trajectories (rrrobot_estimator.synthetic): the
attitude history is closed-form, the position is the rolling kinematics integrated by Simpson
on a ten times finer grid, the IMU samples are exact; noise is added here with a fixed seed."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from rrrobot_estimator.rolling import OdometryError, RollingOdometry, RollingSettings, RollingState
from rrrobot_estimator.synthetic import Rocking, Trajectory, trajectory
from rrrobot_estimator.unicycle import UnicycleOdometry
from rrrobot_msgs_py.imu_noise import PRESETS, ImuNoiseSpec

RATE = 200.0
CHI2_2DOF_95 = 5.991


def run(odo: RollingOdometry, tr: Trajectory, *, raw: bool, gyro: np.ndarray | None = None,  # type: ignore[type-arg]
        accel: np.ndarray | None = None, spec: ImuNoiseSpec | None = None) -> list[RollingState]:  # type: ignore[type-arg]
    """Feed the samples as the odometry node does, with each sample's white-noise variance."""
    g = tr.angular_velocity if gyro is None else gyro
    f = tr.specific_force if accel is None else accel
    white = {} if spec is None else {"gyro_variance": spec.gyro_sample_variance(RATE),
                                     "accel_variance": spec.accel_sample_variance(RATE)}
    if raw:
        return [odo.update(t, g[k], specific_force=f[k], **white) for k, t in enumerate(tr.time)]
    return [odo.update(t, g[k], orientation=tr.quaternion[k], **white) for k, t in enumerate(tr.time)]


def noisy(tr: Trajectory, spec: ImuNoiseSpec, seed: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[type-arg]
    """White noise, bias walk and turn-on bias of ``spec``, drawn here (not by the simulator)."""
    rng = np.random.default_rng(seed)
    n = len(tr.time)
    out = []
    for signal, density, walk, turn_on in ((tr.angular_velocity, spec.gyro_noise_density,
                                            spec.gyro_random_walk, spec.gyro_turn_on),
                                           (tr.specific_force, spec.accel_noise_density,
                                            spec.accel_random_walk, spec.accel_turn_on)):
        bias = turn_on * rng.standard_normal(3) + np.cumsum(
            walk / math.sqrt(RATE) * rng.standard_normal((n, 3)), axis=0)
        out.append(signal + bias + density * math.sqrt(RATE) * rng.standard_normal((n, 3)))
    return out[0], out[1]


@pytest.fixture(scope="module")
def rocking() -> Trajectory:
    return trajectory(Rocking(), 20.0, RATE)


def test_synthetic_truth_is_rolling(rocking: Trajectory) -> None:
    """The generator itself: B's velocity is the derivative of its position (central
    differences, O(dt^2) ~ 1e-5 m/s here) and the accelerometer reads +g along the vertical."""
    dp = np.gradient(rocking.position[:, :2], rocking.time, axis=0)
    np.testing.assert_allclose(dp[1:-1], rocking.velocity[1:-1, :2], atol=2e-5)
    assert np.ptp(rocking.attitude[:, 1]) > 0.05 and abs(rocking.attitude[0, 1] + 0.35) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(rocking.specific_force[0]), 9.81, rtol=1e-12)


def test_exact_attitude_rolls_exactly(rocking: Trajectory) -> None:
    """Ideal IMU with its orientation: the whole path within 1e-9 m (second-order Magnus)."""
    states = run(RollingOdometry(), rocking, raw=False)
    error = np.array([s.position for s in states]) - rocking.position
    assert np.abs(error).max() < 1e-9
    np.testing.assert_allclose([s.attitude for s in states], rocking.attitude, atol=1e-12)
    np.testing.assert_allclose([s.orientation for s in states], rocking.quaternion, atol=1e-12)
    assert states[-1].distance > 0.01


def test_without_pitch_it_is_eq5() -> None:
    """Pitch ≡ 0: the rolling constraint is eq. (5) with nu = r roll_rate."""
    flat = Rocking(centre=(0.0, 0.0, 0.3), amplitude=((0.05, 0.01), (0.0, 0.0), (0.03, 0.02)))
    tr = trajectory(flat, 10.0, RATE)
    rolling = run(RollingOdometry(), tr, raw=False)[-1]
    unicycle = UnicycleOdometry(radius=0.2)
    for k, t in enumerate(tr.time):
        roll, _, yaw = tr.attitude[k]
        eq5 = unicycle.update(t, roll, yaw, tr.angular_velocity[k][0])
    np.testing.assert_allclose(rolling.position[:2], tr.position[-1, :2], atol=1e-9)
    np.testing.assert_allclose((eq5.x, eq5.y), tr.position[-1, :2], atol=1e-6)


def test_raw_ideal_imu_filter_tracks(rocking: Trajectory) -> None:
    """No orientation, ideal IMU: the filter's attitude and the path stay within 1e-5."""
    states = run(RollingOdometry(RollingSettings(rest=(0.0, 2.0))), rocking, raw=True)
    error = np.array([s.position for s in states]) - rocking.position
    assert np.abs(error).max() < 1e-5
    np.testing.assert_allclose(states[-1].attitude[:2], rocking.attitude[-1, :2], atol=1e-5)


def test_rest_calibrates_the_gyro_bias(rocking: Trajectory) -> None:
    """2 s at rest, consumer gyro: the bias's variance is the prior's combined with 400
    samples' mean (a Bayesian average), and the estimate lies within 3 sigma of the truth."""
    spec = PRESETS["consumer"]
    gyro, _ = noisy(rocking, spec, 3)
    states = run(RollingOdometry(RollingSettings(rest=(0.0, 2.0), noise=spec)), rocking, raw=False, gyro=gyro,
                 spec=spec)
    at_rest_end = states[400]
    expected = 1.0 / math.sqrt(1.0 / spec.gyro_turn_on ** 2 + 400 / spec.gyro_sample_variance(RATE))
    rng = np.random.default_rng(3)
    true_bias = spec.gyro_turn_on * rng.standard_normal(3)
    assert np.all(np.abs(np.array(at_rest_end.gyro_bias) - true_bias) < 3 * expected * 1.01)
    assert expected < 0.9 * spec.gyro_turn_on


def test_consumer_raw_imu_covariance_is_consistent() -> None:
    """Consumer IMU without orientation, 20 seeds of 8 s: the true final position lies in
    the reported 95 % ellipse in at least 17 (binomial: 18.9 expected), and the mean
    normalized error (chi-square, 2 dof, mean 2) is between 1 and 3.5: neither over- nor
    under-confident. The position is also better than the gyro's angle random walk alone
    would allow (r N sqrt(T)): the rolling constraint ties it to the gravity-referenced tilt."""
    spec = PRESETS["consumer"]
    tr = trajectory(Rocking(), 8.0, RATE)
    inside, nees = 0, []
    settings = RollingSettings(rest=(0.0, 2.0), noise=spec)
    for seed in range(20):
        gyro, accel = noisy(tr, spec, seed)
        final = run(RollingOdometry(settings), tr, raw=True, gyro=gyro, accel=accel, spec=spec)[-1]
        e = np.array(final.position[:2]) - tr.position[-1, :2]
        nees.append(float(e @ np.linalg.solve(final.position_covariance, e)))
        inside += nees[-1] <= CHI2_2DOF_95
    assert inside >= 17, nees
    assert 1.0 < np.mean(nees) < 3.5, nees
    assert np.sqrt(final.position_covariance[0, 0]) < 0.2 * spec.gyro_noise_density * math.sqrt(8.0)


def test_yaw_variance_grows_from_the_gyro_alone(rocking: Trajectory) -> None:
    spec = PRESETS["consumer"]
    gyro, accel = noisy(rocking, spec, 1)
    states = run(RollingOdometry(RollingSettings(noise=spec)), rocking, raw=True, gyro=gyro, accel=accel,
                 spec=spec)
    """Nothing references the heading: from the start of the rocking (the initial tilt's
    uncertainty aside) yaw's variance grows (at 2, 10 and 20 s), to well above the tilt's."""
    yaw_var = [np.array(states[k].pose_covariance).reshape(6, 6)[5, 5] for k in (400, 2000, 4000)]
    tilt_var = np.array(states[-1].pose_covariance).reshape(6, 6)[3, 3]
    assert yaw_var[0] < yaw_var[1] < yaw_var[2] / 2 and yaw_var[2] > 3 * tilt_var


def test_bad_samples_refused_state_kept() -> None:
    odo = RollingOdometry()
    q = (0.0, 0.0, 0.0, 1.0)
    odo.update(1.0, (0.0, 0.0, 0.0), orientation=q)
    before = odo.state
    for bad in [dict(time=2.0, angular_velocity=(math.nan, 0.0, 0.0), orientation=q),
                dict(time=0.5, angular_velocity=(0.0, 0.0, 0.0), orientation=q),
                dict(time=2.0, angular_velocity=(0.0, 0.0, 0.0), specific_force=(0.0, 0.0, 9.81)),
                dict(time=2.0, angular_velocity=(0.0, 0.0))]:
        with pytest.raises(OdometryError):
            odo.update(**bad)  # type: ignore[arg-type]
    assert odo.state == before
    with pytest.raises(OdometryError, match="neither orientation nor specific force"):
        RollingOdometry().update(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(OdometryError, match="radius"):
        RollingSettings(radius=0.0)
    with pytest.raises(OdometryError, match="rest window"):
        replace(RollingSettings(), rest=(2.0, 1.0))


def test_quaternion_of_any_rotation() -> None:
    """Every pivot of the matrix-to-quaternion conversion, against the Euler-angle formula."""
    from rrrobot_estimator.rolling import _euler_rotation, _quaternion
    from rrrobot_estimator.synthetic import _quaternions

    rng = np.random.default_rng(0)
    angles = np.vstack([rng.uniform(-3.1, 3.1, (200, 3)) * (1.0, 0.5, 1.0),
                        [[math.pi, 0.0, 0.0], [0.0, 0.0, math.pi], [math.pi, 0.0, math.pi / 2]]])
    for (roll, pitch, yaw), q in zip(angles, _quaternions(angles), strict=True):
        expected = q if q[3] >= 0 else -q
        got = _quaternion(_euler_rotation(roll, pitch, yaw))
        assert np.allclose(got, expected, atol=1e-12) or np.allclose(got, -expected, atol=1e-12)
