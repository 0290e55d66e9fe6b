"""Plots of runs (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from rrrobot_bringup.offline import RunResult


def plot_run(result: RunResult, path: Path, title: str | None = None) -> Path:
    """Legs, attitude, the roll-yaw loop and the eq.-(5) path of one run, as a PNG."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    t = result.time
    ax = axes[0, 0]
    ax.plot(t, result.legs[:, 0], label=r"$\phi_1$")
    ax.plot(t, result.legs[:, 1], label=r"$\phi_2$")
    ax.plot(t, result.reference[:, 0], "k:", lw=0.8, label="reference")
    ax.plot(t, result.reference[:, 1], "k:", lw=0.8)
    ax.set(xlabel="time [s]", ylabel="leg angle [rad]", title="Legs")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[0, 1]
    ax.plot(t, result.roll * 1e3, label=r"roll $\theta_1$")
    ax.plot(t, result.yaw * 1e3, label=r"yaw $\theta_2$")
    ax.set(xlabel="time [s]", ylabel="attitude [mrad]", title="Body attitude")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    ax.plot(result.roll * 1e3, result.yaw * 1e3, lw=0.8)
    ax.plot(result.roll[:1] * 1e3, result.yaw[:1] * 1e3, "go", label="start")
    ax.plot(result.roll[-1:] * 1e3, result.yaw[-1:] * 1e3, "rs", label="end")
    ax.set(xlabel="roll [mrad]", ylabel="yaw [mrad]", title="Roll-yaw space")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ax.plot(result.odom[:, 0] * 1e3, result.odom[:, 1] * 1e3, lw=0.8)
    ax.plot([0.0], [0.0], "go")
    ax.set(xlabel="X [mm]", ylabel="Y [mm]", title="Translation, eq. (5)", aspect="equal")
    ax.ticklabel_format(useOffset=False)
    cfg = result.config
    fig.suptitle(title or f"{cfg.gait['gait']} on the {cfg.simulator['model']} model")
    return save_figure(fig, path)


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write as PNG and free a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

