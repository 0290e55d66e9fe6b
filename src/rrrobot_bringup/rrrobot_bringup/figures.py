"""``rrrobot figures``: the paper's Figs. 9, 10, 12, 13-17, curvature maps and a result table.

Every number comes from a closed-loop run (gait -> PD -> model), as in the paper, except
Fig. 12 (inertias straight from M(q)) and the perfect-tracking column of the table
(prescribed leg trajectories, which isolates the body dynamics from the controller).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrrobot_bringup.analysis_figures import analysis_figures
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.figures_rolling import DAMPING_CASES, ROLLING_GAITS, make_rolling_figures
from rrrobot_bringup.offline import RunResult, default_duration, run_offline
from rrrobot_bringup.plots import plot_run, save_figure
from rrrobot_gaits.gaits import make_gait
from rrrobot_sim.models import Model
from rrrobot_sim.prescribed import integrate_prescribed_shape

TABLE_RUNS = (
    # (gait, model, cycles, damping)
    ("yaw_bracket", "yaw", 10, 0.0),
    ("yaw_bracket", "roll_yaw", 10, 0.0),
    ("gait1", "roll_yaw", 10, 0.0),
    ("gait1_prime", "roll_yaw", 10, 0.0),
    ("gait2", "roll_yaw", 10, 0.0),
    ("gait2_prime", "roll_yaw", 10, 0.0),
    ("translate", "roll_yaw", 1, 0.0),
    ("gait3", "roll_yaw", 80, 1.0),
)


def closed_loop(gait: str, model: str, cycles: int, damping: float, settle: float = 1.0) -> RunResult:
    config = RunConfig.from_cli([], [], {"gait": gait, "model": model, "cycles": cycles,
                                         "roll_damping": damping, "yaw_damping": damping})
    return run_offline(config, default_duration(config, settle))


def perfect_tracking_net(gait: str, model: str, cycles: int) -> tuple[float, float]:
    """Net (roll, yaw) after ``cycles`` with the legs exactly on the reference (no damping)."""
    g = make_gait(gait, cycles=cycles)
    assert g.duration is not None

    def legs(t: float):  # type: ignore[no-untyped-def]
        r = g.reference(t)
        return r.position, r.velocity, r.acceleration

    kinks = tuple(float(k) for k in range(1, int(g.duration))) if gait != "gait3" else ()
    run = integrate_prescribed_shape(Model(model), legs, g.duration, samples=3, breakpoints=kinks)
    body = run.body[-1]
    return (0.0, float(body[0])) if model == "yaw" else (float(body[0]), float(body[1]))


def _legs_figure(result: RunResult, path: Path, title: str, seconds: float) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.2))
    keep = result.time <= seconds
    ax.plot(result.time[keep], result.legs[keep, 0], label=r"$\phi_1$ (leg 1)")
    ax.plot(result.time[keep], result.legs[keep, 1], "--", label=r"$\phi_2$ (leg 2)")
    ax.set(xlabel="time [s]", ylabel="leg angle [rad]", title=title)
    ax.legend()
    return save_figure(fig, path)


def _attitude_pair(results: dict[str, RunResult], path: Path, title: str) -> Path:
    fig, axes = plt.subplots(2, len(results), figsize=(5.5 * len(results), 6.5), squeeze=False)
    for col, (label, result) in enumerate(results.items()):
        ax = axes[0, col]
        ax.plot(result.time, result.roll * 1e3, label="roll")
        ax.plot(result.time, result.yaw * 1e3, label="yaw")
        ax.set(xlabel="time [s]", ylabel="attitude [mrad]",
               title=f"({'ab'[col]}) {label}: net roll {result.roll[-1] * 1e3:+.3f}, "
                     f"yaw {result.yaw[-1] * 1e3:+.3f} mrad")
        ax.legend(fontsize=8)
        ax = axes[1, col]
        ax.plot(result.roll * 1e3, result.yaw * 1e3, lw=0.8)
        ax.plot([0.0], [0.0], "go")
        ax.set(xlabel="roll [mrad]", ylabel="yaw [mrad]")
    fig.suptitle(title)
    return save_figure(fig, path)


def _inertia_figure(path: Path) -> Path:
    model = Model("roll_yaw")
    phi = np.linspace(-math.pi, math.pi, 121)
    roll_inertia = np.empty((phi.size, phi.size))
    yaw_inertia = np.empty_like(roll_inertia)
    for i, p1 in enumerate(phi):
        for j, p2 in enumerate(phi):
            m = model.mass_matrix([0.0, 0.0, p1, p2])
            roll_inertia[j, i], yaw_inertia[j, i] = m[0, 0], m[1, 1]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, data, name in ((axes[0], roll_inertia, "roll inertia $I_R$"),
                           (axes[1], yaw_inertia, "yaw inertia $I_Y$")):
        image = ax.contourf(phi, phi, data, 30, cmap="viridis")
        fig.colorbar(image, ax=ax, label=r"kg m$^2$")
        ax.set(xlabel=r"$\phi_1$ [rad]", ylabel=r"$\phi_2$ [rad]", title=f"{name} (roll = 0)")
    fig.suptitle("Fig. 12: inertias vary with leg configuration")
    return save_figure(fig, path)


def _gait3_figure(result: RunResult, path: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    axes[0].plot(result.legs[:, 0], result.legs[:, 1], lw=0.6)
    axes[0].set(xlabel=r"$\phi_1$ [rad]", ylabel=r"$\phi_2$ [rad]",
                title="(a) leg trajectories")
    axes[1].plot(result.roll * 1e3, result.yaw * 1e3, lw=0.5)
    axes[1].set(xlabel="roll [mrad]", ylabel="yaw [mrad]", title="(b) roll-yaw space")
    fig.suptitle("Fig. 17: Gait 3 over eighty cycles (roll and yaw damping 1 N m s/rad)")
    return save_figure(fig, path)


def _yaw_bracket_figure(result: RunResult, path: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    keep = result.time <= 8.0
    axes[0].plot(result.time[keep], result.legs[keep, 0], label=r"$\phi_1$")
    axes[0].plot(result.time[keep], result.legs[keep, 1], "--", label=r"$\phi_2$")
    axes[0].set(ylabel="leg angle [rad]", title="Fig. 10: Lie-bracket leg motions (yaw model)")
    axes[0].legend()
    axes[1].plot(result.time[keep], result.yaw[keep] * 1e3)
    axes[1].set(xlabel="time [s]", ylabel="yaw [mrad]")
    return save_figure(fig, path)


def make_figures(out: Path, progress: Callable[[float, float], None] | None = None) -> list[Path]:
    """Run everything and write the PNGs, ``results.csv`` and ``results.md`` into ``out``, then
    the rolling model's runs (:mod:`rrrobot_bringup.figures_rolling`)."""
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[tuple[str, str], RunResult] = {}
    total = len(TABLE_RUNS) + len(ROLLING_GAITS) * len(DAMPING_CASES)
    for k, (gait, model, cycles, damping) in enumerate(TABLE_RUNS):
        runs[(gait, model)] = closed_loop(gait, model, cycles, damping)
        if progress:
            progress(k + 1, total)
    written = [
        _yaw_bracket_figure(runs[("yaw_bracket", "yaw")], out / "fig10_yaw_bracket.png"),
        _inertia_figure(out / "fig12_inertias.png"),
        _legs_figure(runs[("gait1", "roll_yaw")], out / "fig13_gait1_legs.png",
                     "Fig. 13: Gait 1 leg motions", 8.0),
        _attitude_pair({"Gait 1": runs[("gait1", "roll_yaw")],
                        "Gait 1'": runs[("gait1_prime", "roll_yaw")]},
                       out / "fig14_gait1_attitude.png", "Fig. 14: Gait 1 and 1' over ten cycles"),
        _legs_figure(runs[("gait2", "roll_yaw")], out / "fig15_gait2_legs.png",
                     "Fig. 15: Gait 2 leg motions", 8.0),
        _attitude_pair({"Gait 2": runs[("gait2", "roll_yaw")],
                        "Gait 2'": runs[("gait2_prime", "roll_yaw")]},
                       out / "fig16_gait2_attitude.png", "Fig. 16: Gait 2 and 2' over ten cycles"),
        _gait3_figure(runs[("gait3", "roll_yaw")], out / "fig17_gait3.png"),
    ]
    written.append(plot_run(runs[("translate", "roll_yaw")], out / "fig5_translate.png",
                            "Fig. 5 / Table 1: the translate sequence"))
    written += analysis_figures(out)  # Fig. 9 and the curvature maps (Sec. 2.2)
    rows: list[dict[str, str | int | float]] = []
    lines = ["| gait | model | cycles | damping | net roll [mrad] | net yaw [mrad] | "
             "perfect tracking roll, yaw [mrad] | eq. (5) X, Y [mm] |", "|" + "---|" * 8]
    for gait, model, cycles, damping in TABLE_RUNS:
        result = runs[(gait, model)]
        # Perfect tracking is only defined here without damping (the paper's Gait 3 is damped).
        ideal = perfect_tracking_net(gait, model, cycles) if damping == 0.0 else None
        roll, yaw = float(result.roll[-1]), float(result.yaw[-1])
        x, y = float(result.odom[-1, 0]), float(result.odom[-1, 1])
        rows.append({
            "gait": gait, "model": model, "cycles": cycles, "damping_Nms_per_rad": damping,
            "net_roll_rad": roll, "net_yaw_rad": yaw,
            "perfect_tracking_roll_rad": ideal[0] if ideal else math.nan,
            "perfect_tracking_yaw_rad": ideal[1] if ideal else math.nan,
            "translation_x_m": x, "translation_y_m": y,
            "max_tracking_error_rad": result.tracking_error,
        })
        ideal_text = f"{ideal[0] * 1e3:+.4f}, {ideal[1] * 1e3:+.4f}" if ideal else "n/a (damped)"
        lines.append(f"| {gait} | {model} | {cycles} | {damping:g} | {roll * 1e3:+.4f} | "
                     f"{yaw * 1e3:+.4f} | {ideal_text} | {x * 1e3:+.4f}, {y * 1e3:+.4f} |")
    csv_path = out / "results.csv"
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    md_path = out / "results.md"
    md_path.write_text("\n".join(lines) + "\n")
    done = len(TABLE_RUNS)
    rolling = make_rolling_figures(
        out, progress=(lambda k, _n: progress(done + k, total)) if progress else None)
    return [*written, csv_path, md_path, *rolling]
