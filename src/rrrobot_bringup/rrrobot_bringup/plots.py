"""Plots of runs (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from rrrobot_bringup.offline import RunResult


def plot_run(result: RunResult, path: Path, title: str | None = None) -> Path:
    """Legs, attitude, the roll-yaw loop and the eq.-(5) path of one run, as a PNG (the rolling
    model: :func:`plot_rolling_run`)."""
    if result.position is not None:
        return plot_rolling_run(result, path, title)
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


def plot_rolling_run(result: RunResult, path: Path, title: str | None = None) -> Path:
    """The rolling model's run: legs, roll and yaw, pitch, the roll-yaw loop, where B went (true,
    rest-equivalent, eq. (5)), and the rest-equivalent path against eq. (5) alone."""
    position, rest, pitch = result.position, result.rest_position, result.pitch
    assert position is not None and rest is not None and pitch is not None
    fig, axes = plt.subplots(2, 3, figsize=(15.5, 8))
    t = result.time
    ax = axes[0, 0]
    ax.plot(t, result.legs[:, 0], lw=0.6, label=r"$\phi_1$")
    ax.plot(t, result.legs[:, 1], lw=0.6, label=r"$\phi_2$")
    ax.set(xlabel="time [s]", ylabel="leg angle [rad]", title="Legs")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[0, 1]
    ax.plot(t, result.roll * 1e3, lw=0.6, label="roll")
    ax.plot(t, result.yaw * 1e3, lw=0.8, label="yaw")
    ax.set(xlabel="time [s]", ylabel="attitude [mrad]", title="Roll and yaw")
    ax.legend(fontsize=8)
    ax = axes[0, 2]
    ax.plot(t, (pitch - pitch[0]) * 1e3, lw=0.6)
    ax.set(xlabel="time [s]", ylabel="pitch - pitch(0) [mrad]",
           title=f"Pitch (pitch(0) = {pitch[0]:.4f} rad, the static equilibrium)")
    ax = axes[1, 0]
    ax.plot(result.roll * 1e3, result.yaw * 1e3, lw=0.5)
    ax.plot(result.roll[:1] * 1e3, result.yaw[:1] * 1e3, "go", label="start")
    ax.plot(result.roll[-1:] * 1e3, result.yaw[-1:] * 1e3, "rs", label="end")
    ax.set(xlabel="roll [mrad]", ylabel="yaw [mrad]", title="Roll-yaw space")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ax.plot(position[:, 0] * 1e3, position[:, 1] * 1e3, lw=0.3, label="true B (rocking)")
    ax.plot(rest[:, 0] * 1e3, rest[:, 1] * 1e3, lw=1.2, label="rest-equivalent")
    ax.plot(result.odom[:, 0] * 1e3, result.odom[:, 1] * 1e3, "--", lw=1.0, label="eq. (5)")
    ax.plot([0.0], [0.0], "go")
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="Where B went (world)")
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    ax.plot(rest[:, 0] * 1e3, rest[:, 1] * 1e3, lw=1.0, color="C1", label="rest-equivalent")
    ax.plot(result.odom[:, 0] * 1e3, result.odom[:, 1] * 1e3, "--", lw=1.0, color="C2", label="eq. (5)")
    ax.plot(rest[-1:, 0] * 1e3, rest[-1:, 1] * 1e3, "s", color="C1")
    ax.plot(result.odom[-1:, 0] * 1e3, result.odom[-1:, 1] * 1e3, "s", color="C2")
    ax.plot([0.0], [0.0], "go")
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="Net locomotion: rest-equivalent vs eq. (5)",
           aspect="equal")
    ax.legend(fontsize=8)
    cfg = result.config
    fig.suptitle(title or f"{cfg.gait['gait']} on the rolling model")
    return save_figure(fig, path)


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write as PNG and free a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

