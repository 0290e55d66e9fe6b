"""``rrrobot evaluate`` on a bag of an exact synthetic rolling run: its figures against the
arrays the bag was made from, and against evo's ``evo_ape`` reading the same bag."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rrrobot_bags import BagWriter
from rrrobot_bringup.evaluate import EQ5_FROM_IMU, evaluate, read_tracks
from rrrobot_estimator.rolling import RollingOdometry, RollingSettings
from rrrobot_estimator.synthetic import Rocking, trajectory
from rrrobot_msgs_py import names
from rrrobot_msgs_py.imu_noise import PRESETS
from rrrobot_msgs_py.messages import ImuMsg, OdometryMsg
from rrrobot_msgs_py.qos import TOPIC_QOS

RATE = 200.0
DIAGONAL = tuple(1e-12 if i % 7 == 0 else 0.0 for i in range(36))


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, np.ndarray]]:  # type: ignore[type-arg]
    """12 s of rocking; truth and imu at 200 Hz, the rolling estimate of a consumer raw IMU
    (fixed seed) at 100 Hz, so pairing by stamp is exercised."""
    tr = trajectory(Rocking(), 12.0, RATE)
    spec = PRESETS["consumer"]
    rng = np.random.default_rng(7)
    gyro = tr.angular_velocity + spec.gyro_noise_density * math.sqrt(RATE) * rng.standard_normal(
        tr.angular_velocity.shape) + 5e-5
    accel = tr.specific_force + spec.accel_noise_density * math.sqrt(RATE) * rng.standard_normal(
        tr.specific_force.shape)
    odo = RollingOdometry(RollingSettings(noise=spec, rest=(0.0, 2.0)))
    path = tmp_path_factory.mktemp("evaluate") / "run.mcap"
    estimate = []
    with BagWriter(path, run_metadata={"odometry.method": "rolling"}) as bag:
        for topic in (names.GROUND_TRUTH, names.ODOM, names.IMU):
            bag.add_topic(names.resolve(topic), names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
        for k, t in enumerate(tr.time):
            ns = round(t * 1e9)
            q = tuple(float(v) for v in tr.quaternion[k])
            bag.write(names.resolve(names.GROUND_TRUTH), ns, OdometryMsg(
                ns, "world", names.BASE_FRAME,
                tuple(float(v) for v in tr.position[k]), q, DIAGONAL, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                DIAGONAL).encode())
            bag.write(names.resolve(names.IMU), ns, ImuMsg(
                ns, names.BASE_FRAME, q, tuple(float(v) for v in tr.angular_velocity[k]),
                DIAGONAL[:9], DIAGONAL[:9], tuple(float(v) for v in tr.specific_force[k]), DIAGONAL[:9],
            ).encode())
            s = odo.update(t, gyro[k], specific_force=accel[k], gyro_variance=spec.gyro_sample_variance(RATE),
                           accel_variance=spec.accel_sample_variance(RATE))
            if k % 2 == 0:
                estimate.append(s.position)
                bag.write(names.resolve(names.ODOM), ns, OdometryMsg(
                    ns, names.ODOM_FRAME, names.BASE_FRAME, s.position, q, s.pose_covariance,
                    s.velocity, s.angular_velocity, DIAGONAL).encode())
    return path, {"truth": tr.position[::2, :2], "estimate": np.array(estimate)[:, :2]}


def test_figures_from_the_arrays(run_bag: tuple[Path, dict[str, np.ndarray]]) -> None:  # type: ignore[type-arg]
    path, arrays = run_bag
    truth, estimates = read_tracks(path)
    assert [e.name for e in estimates] == ["/odom (rolling)", EQ5_FROM_IMU]
    rolling = evaluate(truth, estimates[0])
    error = np.linalg.norm(arrays["estimate"] - arrays["truth"], axis=1)
    assert rolling.samples == len(error) == 1201
    np.testing.assert_allclose(rolling.ate_rmse, np.sqrt(np.mean(error ** 2)), rtol=1e-12)
    np.testing.assert_allclose((rolling.ate_max, rolling.final_error), (error.max(), error[-1]), rtol=1e-12)
    length = np.linalg.norm(np.diff(arrays["truth"], axis=0), axis=1).sum()
    np.testing.assert_allclose(rolling.drift_per_metre, error[-1] / length, rtol=1e-12)
    np.testing.assert_allclose(rolling.drift_per_minute, error[-1] / 12.0 * 60.0, rtol=1e-12)
    assert rolling.inside_95 > 0.8
    # eq. (5) misses the pitch: its error is of the order of the motion itself.
    eq5 = evaluate(truth, estimates[1])
    assert eq5.ate_rmse > 20 * rolling.ate_rmse


def test_agrees_with_evo_ape(run_bag: tuple[Path, dict[str, np.ndarray]], tmp_path: Path) -> None:  # type: ignore[type-arg]
    """evo reads the MCAP file directly (bag2, through rosbags): the same RMSE and maximum."""
    path, _ = run_bag
    results = tmp_path / "ape.zip"
    evo = Path(sys.executable).parent / "evo_ape"
    out = subprocess.run([str(evo), "bag2", str(path), "/ground_truth", "/odom", "-r", "trans_part",
                          "--project_to_plane", "xy", "--save_results", str(results), "--no_warnings"],
                         capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    with zipfile.ZipFile(results) as archive:
        stats = json.loads(archive.read("stats.json"))
    truth, estimates = read_tracks(path)
    ours = evaluate(truth, estimates[0])
    np.testing.assert_allclose((stats["rmse"], stats["max"]), (ours.ate_rmse, ours.ate_max), rtol=1e-9)


def test_cli_prints_the_table_and_plots(run_bag: tuple[Path, dict[str, np.ndarray]], tmp_path: Path) -> None:  # type: ignore[type-arg]
    path, _ = run_bag
    out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "evaluate", str(path),
                          "--plot", str(tmp_path / "eval.png")],
                         capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert "/odom (rolling)" in out.stdout and "ATE RMSE" in out.stdout
    assert (tmp_path / "eval.png").stat().st_size > 10_000


def test_a_bag_without_truth_is_one_line(tmp_path: Path) -> None:
    bag = tmp_path / "empty.mcap"
    with BagWriter(bag) as writer:
        writer.add_topic("/odom", names.TOPIC_TYPES[names.ODOM], TOPIC_QOS[names.ODOM])
    out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "evaluate", str(bag)],
                         capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "ground_truth" in out.stderr
