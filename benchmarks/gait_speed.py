#!/usr/bin/env python3
"""Gait library speeds on the rolling model beside Gait 3's, measured in the same run.

Every gait of the installed library and Gait 3 run in the step-by-step single-run simulator
(`rrrobot simulate`'s loop) on the issue's conditions — the rolling model, damping
1 N m s/rad on roll, pitch and yaw, kp 20, kd 0.4, torque_limit 1 N m — for ``--settle``
seconds after the envelope and ``--measure`` seconds of whole cycles. Prints each gait's
rest-equivalent velocity in base_link, speed, yaw rate and the ratio to Gait 3's speed.

Target (issue 14): translating gaits at least 10x Gait 3's speed, forward, backward, left and
right; a turning gait and its yaw rate. Run: ``.venv/bin/python benchmarks/gait_speed.py``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from rrrobot_bringup.gait_eval import Window, base_config, run_gait_file
from rrrobot_gaits.library import GaitLibrary, export_gait_file

TARGET = 10.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settle", type=float, default=6.0)
    parser.add_argument("--measure", type=float, default=12.0)
    args = parser.parse_args()
    window = Window(settle=args.settle, measure=args.measure)
    config = base_config()
    files = [export_gait_file("gait3"), *GaitLibrary.default().with_performance()]
    print(f"{'gait':<16} {'vx mm/s':>9} {'vy mm/s':>9} {'speed mm/s':>11} {'x gait3':>8} "
          f"{'yaw mrad/s':>11} {'deg/s':>7}")
    gait3_speed = math.nan
    missed = []
    with tempfile.TemporaryDirectory() as directory:
        for gait_file in files:
            m, _ = run_gait_file(gait_file, config, window, Path(directory))
            if gait_file.name == "gait3_exported":
                gait3_speed = m.speed
            ratio = m.speed / gait3_speed
            print(f"{gait_file.name:<16} {m.velocity[0] * 1e3:+9.4f} {m.velocity[1] * 1e3:+9.4f} "
                  f"{m.speed * 1e3:11.4f} {ratio:8.1f} {m.yaw_rate * 1e3:+11.3f} "
                  f"{math.degrees(m.yaw_rate):+7.3f}")
            if gait_file.name.startswith("roll_") and ratio < TARGET:
                missed.append(gait_file.name)
    print(f"target: translating gaits >= {TARGET:g} x gait3 ({TARGET * gait3_speed * 1e3:.4f} mm/s): "
          + ("met by every roll_* gait" if not missed else f"MISSED by {', '.join(missed)}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
