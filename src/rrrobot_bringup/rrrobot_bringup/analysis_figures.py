"""Figures of the controllability analysis: Fig. 9 (condition number of G2) and curvature maps."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrrobot_bringup.plots import save_figure
from rrrobot_sim.analysis import shape_space
from rrrobot_sim.analysis.filtration import condition_numbers, filtration_levels
from rrrobot_sim.analysis.systems import control_affine
from rrrobot_sim.models import Model

MOMENTA = (0.0, 1e-4, 1e-3, 1e-2)
"""Yaw momenta of Fig. 9's curves, N m s: 0 is every motion that starts from rest."""


def interleaved_motion(yaw_momentum: float, samples: int = 801) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 9(a): one cycle of the yaw_bracket loop (legs between 0 and pi/2 in turn) on the yaw
    model with yaw momentum ``yaw_momentum``. Returns (time, states (n, 6) = (q, q_dot)).

    p_yaw is conserved, so the yaw rate follows from the legs: yaw_rate = (p_yaw - m12 phi1_rate
    - m13 phi2_rate) / m11. Yaw itself is cyclic (no field depends on it) and is left at 0.
    """
    legs, duration, _ = shape_space.polygon_loop(shape_space.square(0.0, math.pi / 2))
    model = Model("yaw")
    time = np.linspace(0.0, duration, samples)
    states = []
    for t in time:
        position, rate, _ = legs(float(t))
        mass = model.mass_matrix([0.0, *position])
        yaw_rate = (yaw_momentum - mass[0, 1] * rate[0] - mass[0, 2] * rate[1]) / mass[0, 0]
        states.append([0.0, *position, yaw_rate, *rate])
    return time, np.array(states)


def figure9(path: Path) -> Path:
    """Fig. 9: interleaved leg motions and the condition number of G2 along them."""
    levels = filtration_levels(control_affine("yaw"), 2)
    fields = levels[0] + [f for f in levels[1] if f.name != "[g1, g2]"]  # [g1, g2] == 0
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for momentum in MOMENTA:
        time, states = interleaved_motion(momentum)
        condition = condition_numbers(fields, states)
        label = ("$p_{yaw}$ = 0 (from rest): rank 4, cond at rounding level" if momentum == 0.0
                 else f"$p_{{yaw}}$ = {momentum:g} N m s")
        axes[1].semilogy(time, np.where(np.isfinite(condition), condition, np.nan), label=label)
    axes[0].plot(time, states[:, 1], label=r"$\phi_1$")
    axes[0].plot(time, states[:, 2], "--", label=r"$\phi_2$")
    axes[0].set(ylabel="leg angle [rad]", title="(a) interleaved leg motions (yaw_bracket, one cycle)")
    axes[0].legend()
    axes[1].set(xlabel="time [s]", ylabel=r"cond $G_2$ (SI units)",
                title=r"(b) condition number of $[f, g_1, g_2, [g_1,f], [g_2,f]]$")
    axes[1].legend(fontsize=7)
    fig.suptitle("Fig. 9: G2 has rank 5 only where the yaw momentum is nonzero")
    return save_figure(fig, path)


def curvature_map(model: str, path: Path) -> Path:
    """Heat maps of the curvature over (phi1, phi2), with F = 0 and the best loops (yaw)."""
    conn = shape_space.connection(model)
    phi, grid = shape_space.curvature_grid(conn)
    fig, axes = plt.subplots(1, len(conn.body), figsize=(5.8 * len(conn.body), 5), squeeze=False)
    for axis, name in enumerate(conn.body):
        ax = axes[0, axis]
        values = grid[axis] * 1e3
        limit = float(np.max(np.abs(values)))
        image = ax.pcolormesh(phi, phi, values, cmap="RdBu_r", vmin=-limit, vmax=limit, shading="auto")
        fig.colorbar(image, ax=ax, label=r"$F$ [mrad / rad$^2$]")
        ax.contour(phi, phi, values, levels=[0.0], colors="k", linewidths=0.6)
        ax.plot([0, math.pi / 2, math.pi / 2, 0, 0], [0, 0, math.pi / 2, math.pi / 2, 0], "g-",
                lw=1.2, label="yaw_bracket loop")
        if conn.exact:
            square = shape_space.best_square(conn, axis)
            assert square.low is not None and square.high is not None
            (x0, y0), (x1, y1) = square.low, square.high
            ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], "m-", lw=1.2,
                    label=f"best square, {square.net * 1e3:+.3f} mrad")
            free, _ = shape_space.best_free_loop(conn, axis)
            assert free.region is not None
            ax.contour(phi, phi, free.region.astype(float), levels=[0.5], colors="orange", linewidths=1.5)
            ax.plot([], [], color="orange", label=f"best loop, {free.net * 1e3:+.3f} mrad")
        ax.set(xlabel=r"$\phi_1$ [rad]", ylabel=r"$\phi_2$ [rad]", aspect="equal",
               title=f"{name} curvature" + ("" if conn.exact else " (locked momentum)"))
        ax.legend(fontsize=7, loc="lower left")
    note = ("net yaw of a loop = integral of F over its area (counter-clockwise)" if conn.exact else
            "p_roll is not conserved: F is the locked-momentum part only")
    fig.suptitle(f"{model}: curvature of the connection at zero body momentum; {note}", fontsize=10)
    return save_figure(fig, path)


def analysis_figures(out: Path, model: str | None = None) -> list[Path]:
    """Fig. 9 (yaw) and the curvature maps, for one model or both."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if model in (None, "yaw"):
        written.append(figure9(out / "fig9_g2_condition.png"))
    for name in (shape_space.FIXED_BASE_MODELS if model is None else (model,)):
        if name in shape_space.FIXED_BASE_MODELS:  # the rolling model has no shape-space picture
            written.append(curvature_map(name, out / f"curvature_{name}.png"))
    return written
