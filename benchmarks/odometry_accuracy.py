#!/usr/bin/env python3
"""Odometry against ground truth on the rolling model (issue 11's targets).

For each gait and damping case, one offline run of the rolling model with an ideal IMU is
recorded (``rrrobot simulate``'s loop, ``run_offline``), with the rolling odometry on ``odom``;
``rrrobot evaluate``'s code then scores it and eq. (5) recomputed from the same IMU. The IMU
does not act on the physics, so the noisy cases replay that run's exact IMU samples through
the simulator's own IMU model (``ImuSensor``, the consumer preset, one seed each) into the
odometry core exactly as the node gets them, instead of re-simulating the physics per seed
(seed 0 is checked against a full re-simulation of the headline case).

Targets (Gait 3, 80 cycles, damping 1 N m s/rad on roll, pitch and yaw):
1. ideal IMU: the rolling final error <= 1 µm, while eq. (5)'s is of the order of a millimetre;
2. consumer IMU, ``imu_orientation: none``: the rolling ATE <= 10 % of eq. (5)'s on the same
   run (eq. (5) given the consumer gyro and the true orientation, which it needs);
3. over 20 seeds, the true final position inside the reported 95 % ellipse in >= 17.

Run: ``.venv/bin/python benchmarks/odometry_accuracy.py [--seeds 20] [--table]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from rrrobot_bags import BagReader, BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.evaluate import CHI2_2DOF_95, EQ5_FROM_IMU, Track, evaluate, read_tracks
from rrrobot_bringup.offline import default_duration, run_offline
from rrrobot_estimator import configure as estimator_configure
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.messages import ImuMsg
from rrrobot_sim.imu import ImuSensor

GAITS = ("yaw_bracket", "gait1", "gait1_prime", "gait2", "gait2_prime", "gait3", "translate")
CYCLES = {"gait3": 80, "translate": 1}
"""Gait 3 runs the paper's 80 cycles; the square gaits 10, translate its one sequence."""


def physics_run(gait: str, damping: float, directory: Path, extra: dict[str, Any] | None = None) -> Path:
    """One recorded rolling run, ideal IMU unless ``extra`` says otherwise; returns the bag."""
    overrides = {"model": "rolling", "gait": gait, "cycles": CYCLES.get(gait, 10),
                 "roll_damping": damping, "pitch_damping": damping, "yaw_damping": damping,
                 "method": "rolling", **(extra or {})}
    config = RunConfig.from_cli([], [], overrides)
    path = directory / f"{gait}-{damping:g}-{len(list(directory.iterdir()))}.mcap"
    with BagWriter(path, run_metadata=config.flat()) as bag:
        result = run_offline(config, default_duration(config, 1.0), bag=bag)
    if result.stopped:
        print(f"    {gait}, damping {damping:g}: the run stopped early: {result.stopped}")
    return path


def exact_imu(path: Path) -> list[tuple[int, tuple[float, float, float], ImuMsg]]:
    """(stamp, true attitude, message) of every ideal IMU sample of a bag."""
    samples = []
    for message in BagReader(path).messages([names.resolve(names.IMU)]):
        msg = ImuMsg.decode(message.data)
        x, y, z, w = msg.orientation
        attitude = (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                    math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
                    math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        samples.append((msg.stamp_ns, attitude, msg))
    return samples


def replay(samples: list[tuple[int, tuple[float, float, float], ImuMsg]], path: Path,
           assignments: dict[str, Any], name: str) -> Track:
    """The odometry of ``assignments`` on the run's IMU as the simulator with them would
    publish it (its ImuSensor on the exact values), sample by sample."""
    config = RunConfig.from_cli([], [], {**RunConfig.metadata_parameters(
        BagReader(path).info.run_parameters), **assignments})
    sensor = ImuSensor.from_values(config.simulator)
    odometry = estimator_configure.odometry(config.odometry)
    stamps, xy, cov = [], [], []
    for stamp, (roll, pitch, yaw), exact in samples:
        r = sensor.read((roll, pitch, yaw), exact.angular_velocity, exact.linear_acceleration)
        msg = conversions.imu(stamp, roll, yaw, r.angular_velocity, pitch=pitch,
                              specific_force=r.specific_force, orientation_provided=r.orientation_provided,
                              angular_velocity_variance=r.angular_velocity_variance,
                              linear_acceleration_variance=r.linear_acceleration_variance)
        odom = estimator_configure.message(stamp, odometry.update(estimator_configure.sample(msg)),
                                           msg.angular_velocity)
        stamps.append(stamp)
        xy.append(odom.position[:2])
        c = odom.pose_covariance
        cov.append(((c[0], c[1]), (c[6], c[7])))
    return Track(name, np.array(stamps, dtype=np.int64), np.array(xy), np.array(cov))


CONSUMER_RAW = {"imu_preset": "consumer", "imu_orientation": "none", "method": "rolling"}
CONSUMER_EQ5 = {"imu_preset": "consumer", "imu_orientation": "true", "method": "unicycle"}


def case(gait: str, damping: float, directory: Path) -> dict[str, Any]:
    path = physics_run(gait, damping, directory)
    truth, estimates = read_tracks(path)
    by_name = {e.name: evaluate(truth, e) for e in estimates}
    samples = exact_imu(path)
    raw = evaluate(truth, replay(samples, path, {**CONSUMER_RAW, "imu_seed": 0}, "rolling, consumer raw"))
    eq5 = evaluate(truth, replay(samples, path, {**CONSUMER_EQ5, "imu_seed": 0}, "eq. (5), consumer"))
    return {"gait": gait, "damping": damping, "ideal": by_name["/odom (rolling)"],
            "eq5_ideal": by_name[EQ5_FROM_IMU], "raw": raw, "eq5": eq5, "truth": truth, "path": path,
            "samples": samples}


def consistency(result: dict[str, Any], seeds: int) -> Iterator[tuple[int, float, bool]]:
    """(seed, final error, inside the final 95 % ellipse) of the consumer raw IMU per seed."""
    truth = result["truth"]
    for seed in range(seeds):
        track = replay(result["samples"], result["path"], {**CONSUMER_RAW, "imu_seed": seed}, f"seed {seed}")
        _, i, j = np.intersect1d(truth.stamp_ns, track.stamp_ns, return_indices=True)
        e = track.position[j[-1]] - truth.position[i[-1]]
        nees = float(e @ np.linalg.solve(track.covariance[j[-1]], e))
        yield seed, float(np.hypot(*e)), nees <= CHI2_2DOF_95


def row(r: dict[str, Any]) -> str:
    ideal, eq5_ideal, raw, eq5 = (r[k] for k in ("ideal", "eq5_ideal", "raw", "eq5"))
    return (f"| {r['gait']} | {r['damping']:g} | {ideal.final_error:.2e} | {eq5_ideal.final_error:.2e} | "
            f"{eq5_ideal.ate_rmse:.2e} | {raw.ate_rmse:.2e} | {eq5.ate_rmse:.2e} | "
            f"{raw.ate_rmse / eq5.ate_rmse * 100:.1f} % | {raw.inside_95 * 100:.0f} % |")


HEADER = ("| gait | damping [N m s/rad] | ideal: rolling final [m] | ideal: eq. (5) final [m] | "
          "ideal: eq. (5) ATE [m] | consumer raw: rolling ATE [m] | consumer: eq. (5) ATE [m] | "
          "ratio | rolling in 95 % |\n|---|---|---|---|---|---|---|---|---|")


def check(ok: bool, text: str) -> bool:
    print(f"  [{'ok' if ok else 'FAIL'}] {text}")
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--table", action="store_true", help="also every gait, damping 0 and 1")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rrrobot-odometry-") as tmp:
        directory = Path(tmp)
        head = case("gait3", 1.0, directory)
        ideal, eq5_ideal, raw, eq5 = (head[k] for k in ("ideal", "eq5_ideal", "raw", "eq5"))
        # The replay against a full re-simulation with the noisy IMU, seed 0.
        full_path = physics_run("gait3", 1.0, directory, {**CONSUMER_RAW, "imu_seed": 0})
        truth, estimates = read_tracks(full_path)
        full = evaluate(truth, estimates[0])
        print("Gait 3, 80 cycles, damping 1 N m s/rad on roll, pitch and yaw:")
        passed = [
            check(ideal.final_error <= 1e-6, f"ideal IMU: rolling final error {ideal.final_error:.3e} m "
                  f"<= 1 µm (eq. (5): {eq5_ideal.final_error:.3e} m, ATE {eq5_ideal.ate_rmse:.3e} m)"),
            check(raw.ate_rmse <= 0.1 * eq5.ate_rmse, f"consumer, imu_orientation none: rolling ATE "
                  f"{raw.ate_rmse:.3e} m <= 10 % of eq. (5)'s {eq5.ate_rmse:.3e} m "
                  f"({raw.ate_rmse / eq5.ate_rmse * 100:.1f} %)"),
            check(abs(full.ate_rmse - raw.ate_rmse) <= 1e-3 * raw.ate_rmse,
                  f"replayed IMU = re-simulated run with the noisy IMU: ATE {raw.ate_rmse:.6e} m vs "
                  f"{full.ate_rmse:.6e} m"),
        ]
        inside = 0
        for seed, error, ok in consistency(head, args.seeds):
            inside += ok
            where = "inside" if ok else "OUTSIDE"
            print(f"    seed {seed:2d}: final error {error:.3e} m {where} the 95 % ellipse")
        passed.append(check(inside >= math.ceil(0.85 * args.seeds),
                            f"consistency: {inside}/{args.seeds} inside the 95 % ellipse (>= 17 of 20)"))
        rows = [head]
        if args.table:
            for damping in (0.0, 1.0):
                for gait in GAITS:
                    if (gait, damping) != ("gait3", 1.0):
                        rows.append(case(gait, damping, directory))
                        print(f"    {gait}, damping {damping:g} done")
        print()
        print(HEADER)
        for r in sorted(rows, key=lambda r: (r["damping"], GAITS.index(r["gait"]))):
            print(row(r))
    print(f"\n({time.perf_counter() - start:.0f} s)")
    return 0 if all(passed) else 1


if __name__ == "__main__":
    sys.exit(main())
