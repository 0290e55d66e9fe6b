"""Plots of runs (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from rrrobot_bringup.offline import RunResult


def plot_run(result: RunResult, path: Path, title: str | None = None) -> Path:
    """Legs, attitude, the roll-yaw loop and the eq.-(5) path of one run, as a PNG; for the
    rolling model also pitch, the true path of B and its rest-equivalent path."""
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
    if result.pitch is not None:
        ax.plot(t, (result.pitch - result.pitch[0]) * 1e3, label="pitch - pitch(0)")
    ax.set(xlabel="time [s]", ylabel="attitude [mrad]", title="Body attitude")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    ax.plot(result.roll * 1e3, result.yaw * 1e3, lw=0.8)
    ax.plot(result.roll[:1] * 1e3, result.yaw[:1] * 1e3, "go", label="start")
    ax.plot(result.roll[-1:] * 1e3, result.yaw[-1:] * 1e3, "rs", label="end")
    ax.set(xlabel="roll [mrad]", ylabel="yaw [mrad]", title="Roll-yaw space")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    if result.position is not None and result.rest_position is not None:
        ax.plot(result.position[:, 0] * 1e3, result.position[:, 1] * 1e3, lw=0.4, label="true B")
        ax.plot(result.rest_position[:, 0] * 1e3, result.rest_position[:, 1] * 1e3, lw=1.2,
                label="rest-equivalent")
    ax.plot(result.odom[:, 0] * 1e3, result.odom[:, 1] * 1e3, "--" if result.position is not None else "-",
            lw=0.8, label="eq. (5)")
    ax.plot([0.0], [0.0], "go")
    ax.set(xlabel="X [mm]", ylabel="Y [mm]", aspect="equal",
           title="Translation" if result.position is not None else "Translation, eq. (5)")
    if result.position is not None:
        ax.legend(fontsize=8)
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

