"""Control-affine form x_dot = f(x) + g1(x) tau1 + g2(x) tau2 of the models, one interface.

Every model enters through the embedded form of its equations of motion, the one form the
derivations provide:

    q_dot = K(q) u,    M(q) u_dot = F(q, u, tau) = F0(q, u) + B(q) tau,

with u independent speeds (u = q_dot and K = I for the fixed-base models, where
F = Q - h(q, q_dot)). Then x = (q, u), f(x) = (K u, M^-1 F0) and g_i(x) = (0, M^-1 B e_i).
:func:`embedded_system` turns symbolic M, F0, B, K into numeric fields that accept floats,
arrays and dual numbers (so brackets of any depth are exact); each model registers a builder
in ``BUILDERS`` that calls it with its own derivation (``rolling``: rrrobot_sim.derive.rolling,
x = (q, u) with 7 coordinates and 5 independent speeds).

Conserved quantities are part of the interface: a conserved function c(x) has
dc . (f + g tau) = 0 for every tau, so its gradient annihilates every bracket and bounds the
accessibility rank by n - (number of independent conserved quantities).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from rrrobot_sim.analysis import jets
from rrrobot_sim.derive import fixed_base
from rrrobot_sim.parameters import ParameterError, RobotParameters

VectorField = Callable[[Sequence[Any]], list[Any]]
"""x -> field(x), coordinate-ordered; x and the result are floats, arrays or duals."""


@dataclass(frozen=True)
class ConservedQuantity:
    """A function of the state that every admissible motion keeps constant.

    Attributes
    ----------
    name:
        What it is, e.g. ``"p_yaw"``.
    description:
        Its physical meaning and why it is conserved.
    value, gradient:
        c(x) and dc/dx, coordinate-ordered.
    """

    name: str
    description: str
    value: Callable[[Sequence[Any]], Any]
    gradient: VectorField


@dataclass(frozen=True)
class ControlAffineSystem:
    """x_dot = drift(x) + sum_i inputs[i](x) tau_i, numeric.

    Attributes
    ----------
    name:
        The model's name.
    state_names:
        Names of the state coordinates (positions, then speeds).
    position_count:
        How many of them are positions (q); the rest are speeds (u).
    drift, inputs:
        f and (g1, g2).
    conserved:
        Quantities conserved for every input.
    rest_pose:
        positions -> the state at rest there (for a model whose rest needs more than zero
        speeds, e.g. the rolling body's static pitch); None: zero speeds.
    """

    name: str
    state_names: tuple[str, ...]
    position_count: int
    drift: VectorField
    inputs: tuple[VectorField, ...]
    conserved: tuple[ConservedQuantity, ...]
    rest_pose: Callable[[Sequence[float]], list[float]] | None = None

    @property
    def dimension(self) -> int:
        return len(self.state_names)

    def rest_state(self, positions: Sequence[float] | None = None) -> list[float]:
        """The state at rest with the given positions (zeros by default)."""
        n = self.position_count
        pos = [0.0] * n if positions is None else [float(v) for v in positions]
        if self.rest_pose is not None:
            return self.rest_pose(pos)
        return [*pos, *([0.0] * (self.dimension - n))]


def embedded_system(
    name: str,
    q: Sequence[sp.Symbol],
    u: Sequence[sp.Symbol],
    kinematics: sp.Matrix,
    mass: sp.Matrix,
    free_force: sp.Matrix,
    input_matrix: sp.Matrix,
    parameters: dict[sp.Symbol, float],
    conserved: Sequence[tuple[str, str, sp.Expr]] = (),
    rest_pose: Callable[[Sequence[float]], list[float]] | None = None,
) -> ControlAffineSystem:
    """Numeric control-affine fields from the embedded form q_dot = K u, M u_dot = F0 + B tau.

    ``parameters`` substitutes numbers for the model's parameter symbols; ``conserved`` lists
    (name, description, expression in q and u) of the model's conserved quantities;
    ``rest_pose`` as in :class:`ControlAffineSystem`.
    """
    state = [*q, *u]
    n_q, n_u = len(q), len(u)

    def numeric(expressions: sp.Matrix) -> Callable[..., list[Any]]:
        return jets.lambdify(state, [e.subs(parameters) for e in expressions])

    position_rates = numeric(kinematics * sp.Matrix(u))
    mass_entries = numeric(mass)
    force = numeric(free_force)
    inputs = [numeric(input_matrix[:, i]) for i in range(input_matrix.shape[1])]

    def mass_rows(x: Sequence[Any]) -> list[list[Any]]:
        entries = mass_entries(*x)
        return [entries[i * n_u:(i + 1) * n_u] for i in range(n_u)]

    def drift(x: Sequence[Any]) -> list[Any]:
        return [*position_rates(*x), *jets.solve(mass_rows(x), force(*x))]

    def input_field(column: Callable[..., list[Any]]) -> VectorField:
        def field(x: Sequence[Any]) -> list[Any]:
            return [*([0.0] * n_q), *jets.solve(mass_rows(x), column(*x))]

        return field

    quantities = [_conserved(state, quantity, description, expression.subs(parameters))
                  for quantity, description, expression in conserved]
    return ControlAffineSystem(name, tuple(str(s) for s in state), n_q, drift,
                               tuple(input_field(c) for c in inputs), tuple(quantities), rest_pose)


def _conserved(state: Sequence[sp.Symbol], name: str, description: str,
               expression: sp.Expr) -> ConservedQuantity:
    value = jets.lambdify(state, [expression])
    gradient = jets.lambdify(state, [sp.diff(expression, s) for s in state])

    def value_at(x: Sequence[Any]) -> Any:
        return value(*x)[0]

    def gradient_at(x: Sequence[Any]) -> list[Any]:
        return gradient(*x)

    return ConservedQuantity(name, description, value_at, gradient_at)


def parameter_values(parameters: RobotParameters) -> dict[sp.Symbol, float]:
    p = parameters
    return dict(zip(fixed_base.PARAMETERS,
                    (p.body_mass, p.leg_mass, p.leg_length, p.hip_offset), strict=True))


@functools.cache
def fixed_base_equations(with_roll: bool) -> tuple[list[sp.Symbol], list[sp.Symbol], sp.Matrix, sp.Matrix]:
    """(q, q_dot, M, h) of ``roll_yaw`` or ``yaw``, derived once per process."""
    return fixed_base.equations(with_roll)


YAW_MOMENTUM = ("p_yaw + c_yaw yaw", "yaw angular momentum about B (dT/d(yaw_rate)) plus the yaw damping "
                "times yaw: yaw is cyclic (T does not depend on it) and unactuated, so dp_yaw/dt is the "
                "damping torque -c_yaw yaw_rate alone (p_yaw itself without damping)")


def _fixed_base(name: str, parameters: RobotParameters) -> ControlAffineSystem:
    with_roll = name == "roll_yaw"
    q, qd, mass, bias = fixed_base_equations(with_roll)
    body = len(q) - 2
    damping = ([parameters.roll_damping, parameters.yaw_damping] if with_roll
               else [parameters.yaw_damping])
    free_force = sp.Matrix([*(-c * r for c, r in zip(damping, qd, strict=False)), 0, 0]) - bias
    input_matrix = sp.zeros(len(q), 2)
    input_matrix[body, 0] = input_matrix[body + 1, 1] = 1
    yaw_row = body - 1
    momentum = (mass[yaw_row, :] * sp.Matrix(qd))[0, 0] + parameters.yaw_damping * q[yaw_row]
    conserved = [(*YAW_MOMENTUM, momentum)]
    return embedded_system(name, q, qd, sp.eye(len(q)), mass, free_force, input_matrix,
                           parameter_values(parameters), conserved)


@functools.cache
def rolling_equations() -> Any:
    """The rolling model's embedded form (rrrobot_sim.derive.rolling), derived once per process."""
    from rrrobot_sim.derive import rolling

    return rolling.embedded()


def _rolling(name: str, parameters: RobotParameters) -> ControlAffineSystem:
    """The rolling model with ``parameters``' masses and damping and the default hull.

    No conserved quantity: the rolling constraint is nonholonomic (its symmetries in x, y and
    yaw give no momentum law), and gravity and the torques do work; the bound is dim x.
    """
    from rrrobot_sim.derive import rolling
    from rrrobot_sim.rolling import RollingModel, RollingParameters

    hull = RollingParameters(robot=parameters)
    equations = rolling_equations()
    values = dict(zip((*rolling.PARAMETERS, *rolling.DAMPING), hull.generated, strict=True))
    free_force = equations.forcing.subs(dict.fromkeys(rolling.TORQUES, 0))
    input_matrix = equations.forcing.jacobian(sp.Matrix(rolling.TORQUES))
    model = RollingModel(hull, compiled=False)  # only its static pitch is needed: no numba build

    def rest_pose(positions: Sequence[float]) -> list[float]:
        # At rest the body sits at the static pitch of its leg pose (the legs held by torques;
        # a constant torque offset in the drift changes no span of the filtration).
        return list(model.rest_state((positions[-2], positions[-1])))

    return embedded_system(name, rolling.COORDINATES, rolling.SPEEDS, equations.kinematics,
                           equations.mass_matrix, free_force, input_matrix, values, rest_pose=rest_pose)


BUILDERS: dict[str, Callable[[str, RobotParameters], ControlAffineSystem]] = {
    "yaw": _fixed_base,
    "roll_yaw": _fixed_base,
    "rolling": _rolling,
}


@functools.cache
def control_affine(name: str, parameters: RobotParameters | None = None) -> ControlAffineSystem:
    """The control-affine system of model ``name`` (lambdified once per name and parameters)."""
    if name not in BUILDERS:
        raise ParameterError(f"no control-affine form for model {name!r}; "
                             f"analysable models: {', '.join(BUILDERS)}")
    return BUILDERS[name](name, parameters or RobotParameters())


def evaluate(field: VectorField, x: Sequence[float]) -> np.ndarray:
    """field(x) as a float array."""
    return np.array([float(v) for v in field(list(x))])
