"""Figures and the Markdown report of an optimised gait (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrrobot_bringup.gait_eval import Metrics
from rrrobot_bringup.offline import RunResult
from rrrobot_gaits.library import GaitFile


def plot_gait(result: RunResult, gait_file: GaitFile, path: Path,
              steady_from: float, history: Sequence[float] | None = None) -> Path:
    """Shape-space loop, x-y path, attitude loops (and the search's progress) of one run."""
    panels = 6 if history is not None else 5
    fig, axes = plt.subplots(1, panels, figsize=(4.2 * panels, 4.0))
    t = result.time
    steady = t >= steady_from
    gait = gait_file.make(0)
    period = gait.period or 1.0
    loop_t = np.linspace(steady_from, steady_from + period, 400)
    ref = np.array([gait.reference(float(s)).position for s in loop_t])
    ax = axes[0]
    one = steady & (t <= steady_from + period)
    # Angles modulo a turn (the shape space is a torus): a winding gait's loop closes there.
    ax.plot(_wrapped(ref[:, 0]), _wrapped(ref[:, 1]), "k.", ms=1.0, label="reference")
    ax.plot(_wrapped(result.legs[one, 0]), _wrapped(result.legs[one, 1]), ".", ms=2.0,
            label="legs (one steady cycle)")
    ax.plot(_wrapped(ref[:1, 0]), _wrapped(ref[:1, 1]), "go")
    ax.set(xlabel=r"$\phi_1$ mod $2\pi$ [rad]", ylabel=r"$\phi_2$ mod $2\pi$ [rad]",
           title="Shape-space loop", xlim=(-math.pi, math.pi), ylim=(-math.pi, math.pi))
    ax.set_aspect("equal")
    ax.legend(fontsize=7)
    ax = axes[1]
    assert result.position is not None and result.pitch is not None
    rest = result.rest_position
    assert rest is not None
    ax.plot(result.position[:, 0] * 1e3, result.position[:, 1] * 1e3, lw=0.6, label="B (true)")
    ax.plot(rest[:, 0] * 1e3, rest[:, 1] * 1e3, lw=1.4, label="rest-equivalent")
    ax.plot([0], [0], "go")
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title=f"Path over {t[-1]:.1f} s")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    yaw = np.unwrap(result.yaw)
    trend = np.polyfit(t[steady], yaw[steady], 1) if np.count_nonzero(steady) > 2 else (0.0, 0.0)
    yaw_detrended = yaw - np.polyval(trend, t)
    for ax, (a, b, la, lb) in zip(axes[2:5], (
            (result.roll, result.pitch, "roll", "pitch"),
            (result.roll, yaw_detrended, "roll", "yaw - trend"),
            (result.pitch, yaw_detrended, "pitch", "yaw - trend")), strict=True):
        ax.plot(a * 1e3, b * 1e3, lw=0.4, color="0.7", label="whole run")
        ax.plot(a[steady] * 1e3, b[steady] * 1e3, lw=1.2, label="steady")
        ax.set(xlabel=f"{la} [mrad]", ylabel=f"{lb} [mrad]", title=f"Attitude loop {la}-{lb}")
        ax.legend(fontsize=7)
    if history is not None:
        ax = axes[5]
        ax.plot(np.arange(1, len(history) + 1), np.array(history) * 1e3, "o-", ms=3)
        ax.set(xlabel="generation", ylabel="best feasible score [mm/s]", title="CMA-ES")
    fig.suptitle(gait_file.name)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _wrapped(angles: np.ndarray) -> np.ndarray:
    """Angles in [-pi, pi)."""
    return np.asarray((angles + math.pi) % (2.0 * math.pi) - math.pi)


def metrics_table(rows: Mapping[str, Metrics]) -> str:
    """A Markdown table of metrics, one row per label."""
    lines = ["| run | vx [mm/s] | vy [mm/s] | speed [mm/s] | yaw rate [mrad/s] | peak friction | "
             "peak torque [N m] | peak leg speed [rad/s] | min clearance [mm] | note |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for label, m in rows.items():
        lines.append(f"| {label} | {m.velocity[0] * 1e3:+.4f} | {m.velocity[1] * 1e3:+.4f} | "
                     f"{m.speed * 1e3:.4f} | {m.yaw_rate * 1e3:+.3f} | {m.peak_friction_ratio:.3f} | "
                     f"{m.peak_torque:.3f} | {m.peak_leg_speed:.2f} | {m.min_leg_clearance * 1e3:.1f} | "
                     f"{m.stopped or ''} |")
    return "\n".join(lines)


def write_report(path: Path, gait_file: GaitFile, sections: Mapping[str, Any]) -> Path:
    """The report: a heading, then each section (text, or a metrics mapping as a table)."""
    out = [f"# Gait `{gait_file.name}`", "", gait_file.description, ""]
    for title, body in sections.items():
        out += [f"## {title}", ""]
        if isinstance(body, Mapping):
            out.append(metrics_table(body))
        else:
            out.append(str(body))
        out.append("")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(out))
    return path


def relative_difference(a: Metrics, b: Metrics) -> float:
    """|v_a - v_b| (with the yaw rate times 0.2 m) over the larger of the two, or 0 if both 0."""
    da = np.array([*a.velocity, 0.2 * a.yaw_rate])
    db = np.array([*b.velocity, 0.2 * b.yaw_rate])
    scale = max(float(np.linalg.norm(da)), float(np.linalg.norm(db)))
    if not math.isfinite(scale):
        return math.inf
    return 0.0 if scale == 0.0 else float(np.linalg.norm(da - db)) / scale
