#!/usr/bin/env python3
"""Go-to-goal on the rolling model (issue 14's target): from rest to a point 5 cm away.

Four runs, forward, backward, left and right of the start (in ``odom``), each ``rrrobot
simulate --goal X Y``'s loop (``run_offline``: the steering on the rolling odometry's estimate,
ideal IMU), damping 1 N m s/rad on roll, pitch and yaw, kp 20, kd 0.4 (the conditions the
library gaits' performance was measured in). For each: the sim time until the goal ended, how
it ended, the final error by ``ground_truth`` (target: within 5 mm), and beside it the anchor
measured from the same library: the time the fastest library gait along that direction would
need for the distance at its steady speed (no ramps, no turning, no settling).

Run: ``.venv/bin/python benchmarks/go_to_goal.py [--distance 0.05] [--gait-path DIR]``.
"""

from __future__ import annotations

import argparse
import math
import time

from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import run_offline
from rrrobot_gaits import configure as gait_configure

TARGET_ERROR = 5e-3
DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
CONDITIONS = ["model:=rolling", "gait:=hold", "method:=rolling", "roll_damping:=1.0",
              "pitch_damping:=1.0", "yaw_damping:=1.0", "kp:=20.0", "kd:=0.4"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--distance", type=float, default=0.05, help="metres to each goal (0.05)")
    parser.add_argument("--gait-path", default="", help="extra gait directories (gait_path)")
    parser.add_argument("--time-limit", type=float, default=3600.0, help="sim seconds per run at most")
    args = parser.parse_args()
    base = [*CONDITIONS, f"gait_path:={args.gait_path}"]
    library = gait_configure.library(RunConfig.from_cli(base, []).gait)
    motions = gait_configure.motions(library)
    print(f"library gaits with a measured motion: {', '.join(m.name for m in motions) or 'none'}")
    if not motions:
        print("nothing to steer with: the library has no gait with performance metadata")
        return 1
    failures = 0
    print(f"{'goal':<9} {'sim time s':>10} {'anchor s':>9} {'wall s':>7} {'error mm':>9}  outcome")
    for label, (ux, uy) in DIRECTIONS.items():
        goal = (args.distance * ux, args.distance * uy)
        config = RunConfig.from_cli([*base, f"goal:=[{goal[0]!r}, {goal[1]!r}]"], [])
        along = max((m.velocity[0] * ux + m.velocity[1] * uy for m in motions), default=0.0)
        anchor = args.distance / along if along > 0.0 else math.inf
        wall = time.perf_counter()
        result = run_offline(config, args.time_limit)
        wall = time.perf_counter() - wall
        assert result.position is not None
        error = math.hypot(result.position[-1, 0] - goal[0], result.position[-1, 1] - goal[1])
        failures += error > TARGET_ERROR
        print(f"{label:<9} {result.time[-1]:>10.1f} {anchor:>9.1f} {wall:>7.1f} {error * 1e3:>9.3f}  "
              f"{result.goal_outcome}")
    print(f"target: every final error <= {TARGET_ERROR * 1e3:g} mm by ground_truth: "
          f"{'met' if failures == 0 else f'missed in {failures} of 4'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
