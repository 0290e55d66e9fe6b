"""The yaw model's Sec. 2.2 claims, derived symbolically and set beside the paper's equations.

The one-form normal to G2 is the differential of the conserved yaw momentum,
p_yaw = dT/d(yaw_rate) = m11 yaw_rate + m12 phi1_rate + m13 phi2_rate: p_yaw is constant
along every motion (f and both g_i annihilate dp_yaw), and since the Lie derivative along
[X, Y] is the commutator of the Lie derivatives along X and Y, dp_yaw annihilates every
bracket of every degree. So N(x) = dp_yaw(x) / (m_l b l) (the factor gives the paper's scale,
fifth entry sin phi1), and N(x) . x_dot = 0 is dp_yaw/dt = 0: row 1 of eq. (1).

The paper's eq. (3) and its last display are transcribed here only to be compared: the
dynamics never come from them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from rrrobot_sim.analysis.systems import fixed_base_equations, parameter_values
from rrrobot_sim.derive.fixed_base import b, l, m_l, m_m
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters


@dataclass(frozen=True)
class SymbolicYaw:
    """The yaw model's control-affine form, symbolic in x and the parameters.

    Attributes
    ----------
    state:
        x = (yaw, phi1, phi2, yaw_rate, phi1_rate, phi2_rate).
    drift, inputs:
        f and (g1, g2) as 6x1 matrices (M^-1 unsimplified: cheap to build and differentiate).
    momentum:
        p_yaw(x), N m s.
    """

    state: tuple[sp.Symbol, ...]
    drift: sp.Matrix
    inputs: tuple[sp.Matrix, sp.Matrix]
    momentum: sp.Expr

    def bracket(self, first: sp.Matrix, second: sp.Matrix) -> sp.Matrix:
        """[X, Y] = DY X - DX Y."""
        x = sp.Matrix(self.state)
        return second.jacobian(x) * first - first.jacobian(x) * second

    def normal(self) -> sp.Matrix:
        """N(x) = dp_yaw / (m_l b l), the one-form normal to G2 at the paper's scale."""
        gradient = sp.Matrix([sp.diff(self.momentum, s) for s in self.state]) / (m_l * b * l)
        return gradient.applyfunc(lambda e: sp.simplify(sp.expand_trig(e)))


@functools.cache
def symbolic_yaw() -> SymbolicYaw:
    q, qd, mass, bias = fixed_base_equations(False)
    # adjugate / determinant: sympy's default (Gauss) inverse takes seconds longer here.
    inverse = mass.adjugate() / mass.det(method="berkowitz")
    drift = sp.Matrix([*qd, *(-inverse * bias)])
    inputs = tuple(sp.Matrix([0, 0, 0, *inverse[:, leg]]) for leg in (1, 2))
    momentum = sp.expand((mass[0, :] * sp.Matrix(qd))[0, 0])
    return SymbolicYaw((*q, *qd), drift, (inputs[0], inputs[1]), momentum)


@functools.cache
def numeric_normal(printed: bool = False) -> Callable[[Sequence[float]], np.ndarray]:
    """x -> N(x) at the default parameters: derived, or eq. (3) as printed."""
    symbolic = symbolic_yaw()
    normal = paper_normal() if printed else symbolic.normal()
    function = sp.lambdify(symbolic.state, list(normal.subs(parameter_values(RobotParameters()))), "math")

    def evaluate(x: Sequence[float]) -> np.ndarray:
        return np.array(function(*x), dtype=float)

    return evaluate


def yaw_rate_at_zero_momentum(x: Sequence[float]) -> float:
    """The yaw rate at which p_yaw = m11 yaw_rate + m12 phi1_rate + m13 phi2_rate is zero."""
    mass = Model("yaw").mass_matrix(x[:3])
    return float(-(mass[0, 1] * x[4] + mass[0, 2] * x[5]) / mass[0, 0])


def paper_normal() -> sp.Matrix:
    """Eq. (3) as printed, with its m_1 read as m_l (the paper has no other m_1)."""
    _yaw, phi1, phi2, yaw_rate, phi1_rate, phi2_rate = symbolic_yaw().state
    m1 = m_l
    return sp.Matrix([
        0,
        -l / b * yaw_rate * sp.sin(2 * phi1) - phi1_rate * sp.sin(2 * phi1),
        -l / b * yaw_rate * sp.sin(2 * phi2) + phi2_rate * sp.sin(2 * phi2),
        (m1 * l**2 * (sp.cos(2 * phi1) + sp.cos(2 * phi2)) + 2 * m1 * l**2 + 4 * b**2 * (m1 + m_m))
        / (2 * m1 * l * b),
        sp.sin(phi1),
        -sp.sin(phi2),
    ])


def paper_normal_legs_horizontal_at_rest() -> sp.Matrix:
    """The last display of Sec. 2.2 as printed (its m read as m_l)."""
    return sp.Matrix([0, 0, 0, (2 * m_l * l**2 + 2 * b**2 * (m_l + m_m)) / (m_l * b), 0, 0])


@dataclass(frozen=True)
class EntryComparison:
    """One entry of N: derived, printed, and their difference (all simplified)."""

    index: int
    coordinate: str
    derived: sp.Expr
    printed: sp.Expr
    difference: sp.Expr

    @property
    def agrees(self) -> bool:
        return bool(self.difference == 0)


def compare_normals(derived: sp.Matrix, printed: sp.Matrix) -> list[EntryComparison]:
    names = [f"d/d{s}" for s in symbolic_yaw().state]
    rows = []
    for k, (ours, theirs) in enumerate(zip(derived, printed, strict=True)):
        difference = sp.simplify(sp.expand_trig(ours - theirs))
        rows.append(EntryComparison(k + 1, names[k], sp.simplify(ours), theirs, difference))
    return rows


def at_legs_horizontal_and_rest(normal: sp.Matrix) -> sp.Matrix:
    """N at phi1 = phi2 = 0 with every rate zero (yaw itself does not enter N)."""
    state = symbolic_yaw().state
    return normal.subs({s: 0 for s in state[1:]}).applyfunc(sp.simplify)


@dataclass(frozen=True)
class SymbolicChecks:
    """Identities proven symbolically (each expression simplifies to exactly zero).

    Attributes
    ----------
    inputs_commute:
        [g1, g2] == 0 entry by entry.
    normal_annihilates_generators:
        N . f, N . g1, N . g2 == 0, hence N annihilates every bracket (see module docstring).
    """

    inputs_commute: bool
    normal_annihilates_generators: bool


@functools.cache
def symbolic_checks() -> SymbolicChecks:
    system = symbolic_yaw()
    g1, g2 = system.inputs
    commutator = system.bracket(g1, g2).applyfunc(sp.simplify)
    normal = system.normal()
    products = [sp.simplify(sp.expand_trig(normal.dot(v)))
                for v in (system.drift, g1, g2)]
    return SymbolicChecks(bool(all(e == 0 for e in commutator)), bool(all(e == 0 for e in products)))
