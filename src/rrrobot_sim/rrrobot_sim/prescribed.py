"""Body motion under perfectly tracked leg trajectories ("prescribed shape").

With phi(t) imposed, the body rows of M(q) q_ddot + h = Q give the body accelerations:
A(q) theta_ddot = Q_body - h_body(q, q_dot) - B(q) phi_ddot, with A the body block of M and B
the body-leg block. Integrated with an adaptive high-order method this isolates the body
dynamics from the controller; the paper's Sec. 2.3 argument (net yaw is a line integral over
the shape loop) is a statement about exactly this system.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from scipy.integrate import solve_ivp

from rrrobot_sim.models import FloatArray, Model

LegTrajectory = Callable[[float], tuple[tuple[float, float], tuple[float, float], tuple[float, float]]]
"""t -> ((phi1, phi2), (phi1_dot, phi2_dot), (phi1_ddot, phi2_ddot))."""


@dataclass(frozen=True)
class PrescribedRun:
    """Result of :func:`integrate_prescribed_shape`.

    Attributes
    ----------
    time:
        Sample times, s, shape (n,).
    body:
        Body coordinates (yaw) or (roll, yaw), rad, shape (n, body_dof).
    body_rate:
        Their rates, rad/s, shape (n, body_dof).
    torque:
        The leg torques that realise the trajectory (inverse dynamics), N m, shape (n, 2).
    """

    time: FloatArray
    body: FloatArray
    body_rate: FloatArray
    torque: FloatArray


def integrate_prescribed_shape(
    model: Model,
    legs: LegTrajectory,
    duration: float,
    *,
    samples: int = 2001,
    rtol: float = 1e-11,
    atol: float = 1e-13,
    breakpoints: tuple[float, ...] = (),
) -> PrescribedRun:
    """Integrate the body from rest at attitude zero while the legs follow ``legs(t)``.

    ``breakpoints`` are times where the leg acceleration is discontinuous (the ends of cubic
    moves); integration restarts there so the adaptive steps do not straddle a kink.
    """
    nb = model.body_dof

    def leg_state(t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        pos, vel, acc = legs(t)
        return np.asarray(pos, float), np.asarray(vel, float), np.asarray(acc, float)

    def full(t: float, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        pos, vel, acc = leg_state(t)
        return np.concatenate([y[:nb], pos]), np.concatenate([y[nb:], vel]), acc

    def rhs(t: float, y: FloatArray) -> FloatArray:
        q, qd, leg_acc = full(t, y)
        mass = model.mass_matrix(q)
        forces = model.generalized_forces(qd, (0.0, 0.0)) - model.bias(q, qd)
        body_acc = np.linalg.solve(mass[:nb, :nb], forces[:nb] - mass[:nb, nb:] @ leg_acc)
        return np.concatenate([y[nb:], body_acc])

    edges = sorted({0.0, duration, *(b for b in breakpoints if 0.0 < b < duration)})
    times = np.linspace(0.0, duration, samples)
    y = np.zeros(2 * nb)
    chunks = []
    for begin, end in pairwise(edges):
        inside = times[(times >= begin) & (times < end)]
        sol = solve_ivp(rhs, (begin, end), y, method="DOP853", rtol=rtol, atol=atol,
                        t_eval=np.append(inside, end))
        if not sol.success:
            raise RuntimeError(f"prescribed-shape integration failed: {sol.message}")
        chunks.append(sol.y.T[:-1])
        y = sol.y[:, -1]
    chunks.append(y[None, :])
    states = np.concatenate(chunks)
    torque = np.array([_leg_torque(model, t, s, full, rhs) for t, s in zip(times, states, strict=True)])
    return PrescribedRun(times, states[:, :nb], states[:, nb:], torque)


def _leg_torque(model: Model, t: float, y: FloatArray,
                full: Callable[[float, FloatArray], tuple[FloatArray, FloatArray, FloatArray]],
                rhs: Callable[[float, FloatArray], FloatArray]) -> FloatArray:
    nb = model.body_dof
    q, qd, leg_acc = full(t, y)
    qdd = np.concatenate([rhs(t, y)[nb:], leg_acc])
    torque: FloatArray = (model.mass_matrix(q) @ qdd + model.bias(q, qd))[nb:]
    return torque
