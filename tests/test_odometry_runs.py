"""The IMU model and both estimators in whole offline runs of the rolling model: determinism
of the noisy IMU, a raw IMU's message, the estimators side by side in one bag, refusals."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from rrrobot_bags import BagReader, BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.evaluate import evaluate, read_tracks
from rrrobot_bringup.offline import run_offline
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import ImuMsg

ROLLING = {"model": "rolling", "gait": "gait3", "roll_damping": 1.0, "pitch_damping": 1.0,
           "yaw_damping": 1.0}


def record(path: Path, seconds: float, second: str | None = None, **overrides: object) -> Path:
    config = RunConfig.from_cli([], [], {**ROLLING, **overrides})
    with BagWriter(path, run_metadata=config.flat()) as bag:
        run_offline(config, seconds, bag=bag, second_odometry=second)
    return path


def imu_bytes(path: Path) -> list[bytes]:
    return [m.data for m in BagReader(path).messages([names.resolve(names.IMU)])]


def test_noisy_imu_is_deterministic_per_seed(tmp_path: Path) -> None:
    consumer = {"imu_preset": "consumer", "imu_orientation": "none", "method": "rolling"}
    a = imu_bytes(record(tmp_path / "a.mcap", 0.5, **consumer, imu_seed=4))
    b = imu_bytes(record(tmp_path / "b.mcap", 0.5, **consumer, imu_seed=4))
    c = imu_bytes(record(tmp_path / "c.mcap", 0.5, **consumer, imu_seed=5))
    assert a == b and a != c
    msg = ImuMsg.decode(a[0])
    assert msg.orientation_covariance[0] == -1.0
    np.testing.assert_allclose(msg.angular_velocity_covariance[0], 2.4e-4 ** 2 * 200.0)
    np.testing.assert_allclose(msg.linear_acceleration_covariance[4], 1.7e-3 ** 2 * 200.0)
    # At rest the accelerometer reads +g along the body's vertical, give or take its noise.
    assert abs(np.linalg.norm(msg.linear_acceleration) - 9.81) < 0.2


def test_both_estimators_in_one_bag(tmp_path: Path) -> None:
    """Ideal IMU, 3 s: the rolling odometry is the truth to 1e-9 m; eq. (5), side by side on
    odom_unicycle, misses the pitch's share of the motion by orders of magnitude more."""
    path = record(tmp_path / "both.mcap", 3.0, second="unicycle", method="rolling")
    truth, estimates = read_tracks(path)
    scores = {e.name: evaluate(truth, e) for e in estimates}
    assert set(scores) == {"/odom (rolling)", "/odom_unicycle (unicycle)"}
    assert scores["/odom (rolling)"].ate_max < 1e-9
    assert scores["/odom_unicycle (unicycle)"].ate_rmse > 1e-5


def test_refusals_are_one_line(tmp_path: Path) -> None:
    def simulate(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "simulate", "--model", "rolling",
                               "--duration", "0.1", "--no-record", "-q", *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=120, check=False)

    for args, reason in ((("-p", "imu_orientation:=none"), "use method:=rolling"),
                         (("-p", "method:=rolling", "--second-odometry", "rolling"), "own method already"),
                         (("-p", "imu_orientation:=none", "-p", "method:=rolling", "--second-odometry",
                           "unicycle"), "use method:=rolling"),
                         (("-p", "method:=kalman"), "method='kalman' is not valid")):
        out = simulate(*args)
        assert out.returncode == 2 and reason in out.stderr and out.stderr.count("\n") == 1, out.stderr


def test_gyro_bias_calibrated_at_rest_before_the_gait(tmp_path: Path) -> None:
    """start_delay 10 s: the legs held by their PD sag under gravity at first and the body
    rocks (damped); from 7 s on it is at rest to 2e-6 rad/s (the ideal gyro), a fiftieth of
    the turn-on bias. With rest_window [7, 10] the rolling odometry's bias estimate then holds
    the consumer gyro's bias within 3 sigma of what 3 s of its white noise and the prior allow."""
    from rrrobot_sim.imu import ImuSensor

    settings = {"start_delay": 10.0, "rest_window": [7.0, 10.0], "method": "rolling"}
    ideal = record(tmp_path / "ideal.mcap", 10.0, **settings)
    rest = [ImuMsg.decode(m).angular_velocity for m in imu_bytes(ideal)][1400:]
    assert np.abs(rest).max() < 2e-6
    noisy = {**settings, "imu_preset": "consumer", "imu_orientation": "none", "imu_seed": 2}
    config = RunConfig.from_cli([], [], {**ROLLING, **noisy})
    odometry = config.make_odometry()
    from rrrobot_estimator import configure

    for data in imu_bytes(record(tmp_path / "noisy.mcap", 10.0, **noisy)):
        state = odometry.update(configure.sample(ImuMsg.decode(data)))
    true_bias = ImuSensor.from_values(config.simulator).noise.gyro_bias
    sigma = 1.0 / np.sqrt(1.0 / 1e-4 ** 2 + 600 / (2.4e-4 ** 2 * 200.0))
    assert np.all(np.abs(np.subtract(state.gyro_bias, true_bias)) < 3 * sigma)  # type: ignore[union-attr]
