#!/usr/bin/env python3
"""Build the installed gait library (src/rrrobot_gaits/gaits/) and its pictures (docs/gaits/).

Three searches (``rrrobot optimize``'s, seeded): forward (+x), left (+y) and turning in place
(counter-clockwise). The other three gaits are their mirror images (docs/gait-design.md):
backward = forward turned half round (legs swapped and phi -> pi - phi), right = left with the
legs swapped, clockwise = counter-clockwise with the legs swapped. Every gait, mirrored or not, is
then re-simulated and carries its own measurement; the script checks each mirror image's
velocity against the prediction and prints the library's table beside Gait 3's.

    .venv/bin/python tools/build_gait_library.py [--quick]

``--quick`` uses small budgets (a check of the pipeline, not a library).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from rrrobot_bringup.gait_eval import Evaluator, Metrics, Window, base_config, evaluate
from rrrobot_bringup.optimize import (
    FourierSpace,
    Objective,
    Settings,
    optimize,
    report,
    verify,
)
from rrrobot_bringup.progress import ProgressBar
from rrrobot_gaits.library import GaitFile, export_gait_file
from rrrobot_gaits.periodic import FourierGait, mirrored

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "src" / "rrrobot_gaits" / "gaits"
PICTURES = ROOT / "docs" / "gaits"

SEARCHES = {
    # name: (objective, harmonics, population, generations, seed, winding allowed)
    "roll_forward": (Objective(kind="translate", direction=(1.0, 0.0)), 2, 12, 30, 1, True),
    "roll_left": (Objective(kind="translate", direction=(0.0, 1.0)), 2, 12, 30, 1, True),
    "turn_left": (Objective(kind="turn", sense=1.0), 2, 12, 60, 1, True),
}
MIRRORS = {
    # name: (source, swap_legs, reflect_x, objective, predicted (vx, vy, yaw) signs)
    "roll_backward": ("roll_forward", True, True, "translate -1 0", (-1, -1, 1)),
    "roll_right": ("roll_left", True, False, "translate 0 -1", (1, -1, -1)),
    "turn_right": ("turn_left", True, False, "turn -1", (1, -1, -1)),
}
DESCRIPTIONS = {
    "roll_forward": "translates forward (+x in base_link) on the rolling model",
    "roll_backward": "translates backward (-x); roll_forward turned half round (legs swapped, "
                     "phi -> pi - phi)",
    "roll_left": "translates left (+y in base_link) on the rolling model",
    "roll_right": "translates right (-y); roll_left with the legs swapped",
    "turn_left": "turns in place counter-clockwise (seen from above)",
    "turn_right": "turns in place clockwise; turn_left with the legs swapped",
}


def row(name: str, m: Metrics, gait3_speed: float) -> str:
    return (f"| `{name}` | {m.velocity[0] * 1e3:+.4f} | {m.velocity[1] * 1e3:+.4f} | "
            f"{m.speed * 1e3:.4f} | {m.speed / gait3_speed:.1f} | {m.yaw_rate * 1e3:+.3f} | "
            f"{m.peak_friction_ratio:.3f} | {m.peak_leg_speed:.2f} | {m.peak_torque:.2f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small budgets: a pipeline check")
    parser.add_argument("--only", nargs="+", choices=tuple(SEARCHES), help="run only these searches")
    args = parser.parse_args()
    config = base_config()
    gait3 = evaluate(export_gait_file("gait3"), config, Window(settle=6.0, measure=12.0))
    print(f"gait3: v = ({gait3.velocity[0] * 1e3:+.5f}, {gait3.velocity[1] * 1e3:+.5f}) mm/s, "
          f"speed {gait3.speed * 1e3:.5f} mm/s")
    verified = {}
    for name, (objective, harmonics, population, generations, seed, winding) in SEARCHES.items():
        if args.only and name not in args.only:
            continue
        if args.quick:
            population, generations = 4, 2
        settings = Settings(name=name, objective=objective, space=FourierSpace(harmonics=harmonics),
                            population=population, generations=generations, seed=seed,
                            winding=winding)
        bar = ProgressBar(name, unit="runs")
        start = time.perf_counter()
        outcome = optimize(settings, config, progress=bar.update)
        bar.close()
        wall = time.perf_counter() - start
        description = (f"{DESCRIPTIONS[name]}. rrrobot optimize --objective {objective.describe()}"
                       f"{'' if winding else ' --no-winding'}, {harmonics} harmonics, seed {seed}, "
                       f"population {population} x {generations} generations")
        v = verify(GaitFile(name, outcome.best.gait, description), outcome.best.metrics, config,
                   objective.describe())
        done = (f"this gait: {v.check.speed / gait3.speed:.1f} x" if objective.kind == "translate"
                else f"this gait turns at {v.check.yaw_rate * 1e3:+.3f} mrad/s")
        notes = (f"{outcome.evaluations} runs in {wall:.0f} s wall on this machine. Gait 3 on the "
                 f"same model: {gait3.speed * 1e3:.4f} mm/s; {done}.")
        report(v, PICTURES, outcome.history, notes)
        (PICTURES / f"{name}.yaml").replace(LIBRARY / f"{name}.yaml")
        verified[name] = v
        print(f"{name}: {v.check.velocity[0] * 1e3:+.4f} {v.check.velocity[1] * 1e3:+.4f} mm/s, "
              f"yaw {v.check.yaw_rate * 1e3:+.3f} mrad/s, rollouts vs single run {v.mismatch:.1e}, "
              f"settling {v.settling:.2f}")
    for name, (source, swap, reflect, objective_text, signs) in MIRRORS.items():
        if source not in verified:
            continue
        original = verified[source]
        assert isinstance(original.gait_file.gait, FourierGait)
        gait = mirrored(original.gait_file.gait, name, swap_legs=swap, reflect_x=reflect)
        description = f"{DESCRIPTIONS[name]}; measured, not copied"
        evaluator = Evaluator(config, Window())
        search = evaluator.map([GaitFile(name, gait)])[0]
        v = verify(GaitFile(name, gait, description), search, config, objective_text)
        o = original.check
        predicted = (signs[0] * o.velocity[0], signs[1] * o.velocity[1], signs[2] * o.yaw_rate)
        error = max(abs(a - b) for a, b in zip(predicted, (*v.check.velocity, v.check.yaw_rate),
                                               strict=True))
        notes = (f"The mirror image of `{source}` (swap legs: {swap}, phi -> pi - phi: {reflect}). "
                 f"Predicted (vx, vy, yaw rate) = ({predicted[0] * 1e3:+.5f} mm/s, "
                 f"{predicted[1] * 1e3:+.5f} mm/s, {predicted[2] * 1e3:+.4f} mrad/s); the "
                 f"simulation differs from it by at most {error:.2e} (SI units).")
        report(v, PICTURES, None, notes)
        (PICTURES / f"{name}.yaml").replace(LIBRARY / f"{name}.yaml")
        verified[name] = v
        if error > 1e-9 + 1e-6 * o.speed:
            print(f"{name}: the mirror image does not move as predicted ({error:.3g})", file=sys.stderr)
            return 1
    print("\n| gait | vx [mm/s] | vy [mm/s] | speed [mm/s] | x Gait 3 | yaw rate [mrad/s] | "
          "peak friction | peak leg speed [rad/s] | peak torque [N m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(row("gait3", gait3, gait3.speed))
    for name, v in verified.items():
        print(row(name, v.check, gait3.speed))
    for name, v in verified.items():
        if name.startswith("turn"):
            print(f"{name}: {v.check.yaw_rate * 1e3:+.3f} mrad/s "
                  f"({math.degrees(v.check.yaw_rate):+.3f} deg/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
