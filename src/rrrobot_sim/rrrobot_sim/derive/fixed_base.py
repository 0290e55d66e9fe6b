"""Lagrangian of the fixed-base models (``yaw``, ``roll_yaw``): M(q) q_ddot + h(q, q_dot) = Q.

The derivation follows docs/interface.md's geometry, not the paper's printed matrices (which carry
typos): point masses ``m_m`` at the body centre B and at (0, +-b, 0); leg masses ``m_l`` at
hip + l (cos phi, 0, sin phi) with the hips at (0, +-b, 0); attitude R = Rz(yaw) Rx(roll).
The body-frame angular velocity of R is (roll_rate, yaw_rate sin roll, yaw_rate cos roll).

From the kinetic energy T = 1/2 q_dot^T M(q) q_dot, Lagrange's equations give
M(q) q_ddot + h(q, q_dot) = Q with h = M_dot q_dot - dT/dq. ``tools/generate_dynamics.py``
turns the result into the simulator's code; ``rrrobot_sim.analysis`` builds the control-affine
form from it, so the simulator and the analysis share one derivation.
"""

from __future__ import annotations

import sympy as sp

m_m, m_l, l, b = sp.symbols("body_mass leg_mass leg_length hip_offset", positive=True)  # noqa: E741
PARAMETERS = (m_m, m_l, l, b)
"""The parameter symbols, in the order of RobotParameters' mass and geometry fields."""


def coordinate_names(with_roll: bool) -> list[str]:
    """Generalized coordinates of ``roll_yaw`` (with roll) or ``yaw``."""
    return ["roll", "yaw", "phi1", "phi2"] if with_roll else ["yaw", "phi1", "phi2"]


def kinetic_energy(q: list[sp.Symbol], qd: list[sp.Symbol], with_roll: bool) -> sp.Expr:
    """Kinetic energy of the point-mass model, expressed in the body frame."""
    if with_roll:
        roll, _yaw, phi1, phi2 = q
        roll_rate, yaw_rate, phi1_rate, phi2_rate = qd
    else:
        roll, roll_rate = sp.Integer(0), sp.Integer(0)
        _yaw, phi1, phi2 = q
        yaw_rate, phi1_rate, phi2_rate = qd
    omega = sp.Matrix([roll_rate, yaw_rate * sp.sin(roll), yaw_rate * sp.cos(roll)])

    def point(mass: sp.Expr, position: sp.Matrix, rate: sp.Matrix) -> sp.Expr:
        velocity = omega.cross(position) + rate
        return sp.Rational(1, 2) * mass * (velocity.T * velocity)[0, 0]

    zero = sp.zeros(3, 1)
    energy = point(m_m, sp.Matrix([0, b, 0]), zero) + point(m_m, sp.Matrix([0, -b, 0]), zero)
    for phi, phi_rate, side in ((phi1, phi1_rate, 1), (phi2, phi2_rate, -1)):
        leg = sp.Matrix([l * sp.cos(phi), side * b, l * sp.sin(phi)])
        leg_rate = sp.Matrix([-l * sp.sin(phi), 0, l * sp.cos(phi)]) * phi_rate
        energy += point(m_l, leg, leg_rate)
    return sp.expand(energy)


def equations(with_roll: bool) -> tuple[list[sp.Symbol], list[sp.Symbol], sp.Matrix, sp.Matrix]:
    """Return (q, q_dot, M, h) for one model."""
    names = coordinate_names(with_roll)
    q = list(sp.symbols(names))
    qd = list(sp.symbols([f"{n}_rate" for n in names]))
    energy = kinetic_energy(q, qd, with_roll)
    mass = sp.hessian(energy, qd).applyfunc(sp.trigsimp)
    momentum = mass * sp.Matrix(qd)
    mass_rate_times_qd = sp.Matrix(
        [sum(sp.diff(momentum[i], qj) * qdj for qj, qdj in zip(q, qd, strict=True))
         for i in range(len(q))]
    )
    grad_energy = sp.Matrix([sp.diff(energy, qi) for qi in q])
    bias = (mass_rate_times_qd - grad_energy).applyfunc(sp.expand)
    return q, qd, mass, bias
