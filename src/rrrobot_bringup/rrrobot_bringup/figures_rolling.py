"""The rolling runs of ``rrrobot figures``: does the robot translate (the paper's Sec. 4)?

Each gait runs on the rolling model (10 cycles; ``translate`` one sequence; Gait 3 eighty
cycles) with three damping cases at 1 N m s/rad where damped: none, roll and yaw (the
paper's Table 3), roll, pitch and yaw. The PD gains are this model's, kp 20 N m/rad and
kd 0.4 N m s/rad: gravity loads the legs, and the fixed-base gains let them droop by 0.1 rad.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import RunResult, default_duration, run_offline
from rrrobot_bringup.plots import save_figure
from rrrobot_gaits.configure import controller as make_controller

ROLLING_GAINS = {"kp": 20.0, "kd": 0.4}
"""PD gains for the rolling model (the legs carry their weight)."""
ROLLING_GAITS = (("yaw_bracket", 10), ("gait1", 10), ("gait1_prime", 10), ("gait2", 10),
                 ("gait2_prime", 10), ("translate", 1), ("gait3", 80))
DAMPING_CASES = {"none": (0.0, 0.0, 0.0), "roll+yaw": (1.0, 0.0, 1.0),
                 "roll+pitch+yaw": (1.0, 1.0, 1.0)}
"""(roll, pitch, yaw) damping, N m s/rad."""
STEADY_FROM = 0.75
"""The steady translation per cycle is measured over the last quarter of the cycles (60-80)."""


def rolling_config(gait: str, cycles: int, damping: tuple[float, float, float]) -> RunConfig:
    return RunConfig.from_cli([], [], {"model": "rolling", "gait": gait, "cycles": cycles,
                                       "roll_damping": damping[0], "pitch_damping": damping[1],
                                       "yaw_damping": damping[2], **ROLLING_GAINS})


def rolling_run(gait: str, cycles: int, damping: tuple[float, float, float],
                settle: float = 1.0) -> RunResult:
    config = rolling_config(gait, cycles, damping)
    return run_offline(config, default_duration(config, settle))


@dataclass(frozen=True)
class SteadyTranslation:
    """Rest-equivalent translation per cycle over cycles [first, last], m, and the heading."""

    first: int
    last: int
    along: float
    across: float


def steady_translation(result: RunResult, cycles: int) -> SteadyTranslation:
    """Per-cycle displacement of the rest-equivalent position along and across the heading
    (mean yaw over the window; across is to the left)."""
    assert result.rest_position is not None
    controller = make_controller(result.config.gait)
    controller.select(result.config.gait["gait"], 0.0, result.config.initial_legs())
    gait = controller.gait
    assert gait is not None and gait.period is not None
    begin = -controller.gait_time(0.0)  # after the joining move, if any
    first = math.floor(STEADY_FROM * cycles)
    t0, t1 = begin + first * gait.period, begin + cycles * gait.period
    if t1 > result.time[-1] + 1e-9:  # the run stopped before the window ended
        return SteadyTranslation(first, cycles, math.nan, math.nan)
    i0, i1 = (int(np.searchsorted(result.time, t)) for t in (t0, t1))
    i1 = min(i1, result.time.size - 1)
    delta = result.rest_position[i1] - result.rest_position[i0]
    heading = float(np.mean(result.yaw[i0:i1 + 1]))
    along = delta[0] * math.cos(heading) + delta[1] * math.sin(heading)
    across = -delta[0] * math.sin(heading) + delta[1] * math.cos(heading)
    n = cycles - first
    return SteadyTranslation(first, cycles, along / n, across / n)


def _paths_figure(results: dict[str, RunResult], path: Path) -> Path:
    fig, axes = plt.subplots(1, len(results), figsize=(5.2 * len(results), 4.8), squeeze=False)
    for ax, (label, r) in zip(axes[0], results.items(), strict=True):
        assert r.position is not None and r.rest_position is not None
        ax.plot(r.position[:, 0] * 1e3, r.position[:, 1] * 1e3, lw=0.4, label="true B")
        ax.plot(r.rest_position[:, 0] * 1e3, r.rest_position[:, 1] * 1e3, lw=1.2, label="rest-equivalent")
        ax.plot(r.odom[:, 0] * 1e3, r.odom[:, 1] * 1e3, "--", lw=0.8, label="eq. (5)")
        ax.plot([0.0], [0.0], "go")
        ax.set(xlabel="x [mm]", ylabel="y [mm]", title=f"damping {label}", aspect="equal")
        ax.legend(fontsize=8)
    fig.suptitle("Gait 3, 80 cycles, rolling model: where the robot goes")
    return save_figure(fig, path)


def _attitude_figure(results: dict[str, RunResult], path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for label, r in results.items():
        assert r.pitch is not None
        axes[0].plot(r.time, r.roll * 1e3, lw=0.5, label=label)
        axes[1].plot(r.time, (r.pitch - r.pitch[0]) * 1e3, lw=0.5, label=label)
        axes[2].plot(r.time, r.yaw * 1e3, lw=0.8, label=label)
    axes[0].set(ylabel="roll [mrad]", title="Gait 3 on the rolling model, by damping case")
    axes[1].set(ylabel="pitch - pitch(0) [mrad]")
    axes[2].set(ylabel="yaw [mrad]", xlabel="time [s]")
    axes[2].legend(fontsize=8)
    return save_figure(fig, path)


def make_rolling_figures(out: Path, progress: Callable[[float, float], None] | None = None) -> list[Path]:
    """Run every gait and damping case; write the figures and ``rolling_results.{csv,md}``."""
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[tuple[str, str], RunResult] = {}
    total = len(ROLLING_GAITS) * len(DAMPING_CASES)
    for gait, cycles in ROLLING_GAITS:
        for label, damping in DAMPING_CASES.items():
            runs[(gait, label)] = rolling_run(gait, cycles, damping)
            if progress:
                progress(len(runs), total)
    gait3 = {label: runs[("gait3", label)] for label in DAMPING_CASES}
    written = [_paths_figure(gait3, out / "rolling_gait3_paths.png"),
               _attitude_figure(gait3, out / "rolling_gait3_attitude.png")]
    rows: list[dict[str, str | int | float]] = []
    lines = ["| gait | cycles | damping | true x, y [mm] | rest-equivalent x, y [mm] | "
             "eq. (5) x, y [mm] | eq. (5) error [mm] | steady per cycle along, across [um] | "
             "final yaw [mrad] | peak friction ratio | note |", "|" + "---|" * 11]
    for gait, cycles in ROLLING_GAITS:
        for label in DAMPING_CASES:
            r = runs[(gait, label)]
            assert r.position is not None and r.rest_position is not None
            true, rest, odom = r.position[-1], r.rest_position[-1], r.odom[-1]
            error = float(np.hypot(*(odom - true)))
            steady = steady_translation(r, cycles)
            rows.append({
                "gait": gait, "cycles": cycles, "damping": label,
                "true_x_m": float(true[0]), "true_y_m": float(true[1]),
                "rest_x_m": float(rest[0]), "rest_y_m": float(rest[1]),
                "eq5_x_m": float(odom[0]), "eq5_y_m": float(odom[1]), "eq5_error_m": error,
                "steady_along_m_per_cycle": steady.along, "steady_across_m_per_cycle": steady.across,
                "steady_cycles": f"{steady.first}-{steady.last}",
                "final_yaw_rad": float(r.yaw[-1]), "peak_friction_ratio": r.peak_friction_ratio,
                "stopped": r.stopped or "",
            })
            lines.append(
                f"| {gait} | {cycles} | {label} | {true[0] * 1e3:+.4f}, {true[1] * 1e3:+.4f} | "
                f"{rest[0] * 1e3:+.4f}, {rest[1] * 1e3:+.4f} | {odom[0] * 1e3:+.4f}, {odom[1] * 1e3:+.4f} | "
                f"{error * 1e3:.4f} | {steady.along * 1e6:+.3f}, {steady.across * 1e6:+.3f} "
                f"({steady.first}-{steady.last}) | {r.yaw[-1] * 1e3:+.3f} | {r.peak_friction_ratio:.4f} | "
                f"{'stopped: ' + r.stopped if r.stopped else ''} |")
    csv_path = out / "rolling_results.csv"
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    md_path = out / "rolling_results.md"
    md_path.write_text("\n".join(lines) + "\n")
    return [*written, csv_path, md_path]
