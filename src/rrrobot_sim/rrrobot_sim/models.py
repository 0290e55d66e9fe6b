"""The yaw and roll-yaw models of RRRobot: M(q) q_ddot + h(q, q_dot) = Q.

The equations come from ``_generated_dynamics`` (Lagrange on the point-mass kinetic energy,
see ``tools/generate_dynamics.py``). Generalized coordinates, in order:

- ``yaw``: (yaw, phi1, phi2); the body turns about a pin at B with the world z axis.
- ``roll_yaw``: (roll, yaw, phi1, phi2); a universal joint at B, R = Rz(yaw) Rx(roll).

Generalized forces are Q = (-c_roll roll_rate, -c_yaw yaw_rate, tau1, tau2): the legs are
the only actuated joints. The leg block of M is m_l l^2 times the identity (the derivation
shows it; the tests check it), which lets the generated acceleration solve M by a Schur
complement on the body block with plain float arithmetic, the integrator's hot path.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py.names import PINNED_MODELS
from rrrobot_sim import _generated_dynamics as gen
from rrrobot_sim.parameters import ParameterError, RobotParameters

FloatArray = NDArray[np.float64]
Vector = Sequence[float] | FloatArray
"""A coordinate-ordered vector: a sequence of floats or a 1-D array."""


DrivenSteps = Callable[..., tuple[tuple[float, ...], float, float]]
"""RK4 steps of a model with its legs driven: (state after the steps, delivered torque sums)."""


@dataclass(frozen=True)
class ModelSpec:
    name: str
    coordinates: tuple[str, ...]
    mass_matrix: Callable[..., tuple[float, ...]]
    bias: Callable[..., tuple[float, ...]]
    acceleration_factory: Callable[..., Callable[..., tuple[float, ...]]]
    rk4_factory: Callable[..., DrivenSteps]


_SPECS = {
    "yaw": ModelSpec(
        "yaw", ("yaw", "phi1", "phi2"),
        gen.yaw_mass_matrix, gen.yaw_bias, gen.yaw_acceleration_function, gen.yaw_rk4_function,
    ),
    "roll_yaw": ModelSpec(
        "roll_yaw", ("roll", "yaw", "phi1", "phi2"),
        gen.roll_yaw_mass_matrix, gen.roll_yaw_bias,
        gen.roll_yaw_acceleration_function, gen.roll_yaw_rk4_function,
    ),
}
if set(_SPECS) != set(PINNED_MODELS):
    raise ImportError("rrrobot_sim models and the contract's PINNED_MODELS disagree")


class Model:
    """One of the paper's constrained models with fixed parameters.

    Parameters
    ----------
    name:
        ``"yaw"`` or ``"roll_yaw"``.
    parameters:
        Masses, lengths and damping.
    """

    def __init__(self, name: str, parameters: RobotParameters | None = None, *,
                 compiled: bool = True) -> None:
        if name not in _SPECS:
            raise ParameterError(f"unknown model {name!r}; valid models: {', '.join(PINNED_MODELS)}")
        self.spec = _SPECS[name]
        self.name = name
        self.parameters = parameters or RobotParameters()
        p = self.parameters
        self._mass_args = (p.body_mass, p.leg_mass, p.leg_length, p.hip_offset)
        self.dof = len(self.spec.coordinates)
        self.body_dof = self.dof - 2
        self._has_roll = name == "roll_yaw"
        damping = (p.roll_damping, p.yaw_damping) if self._has_roll else (p.yaw_damping,)
        self.acceleration_function = self.spec.acceleration_factory(*self._mass_args, *damping)
        """q_ddot(*q, *q_dot, tau1, tau2): the integrator's hot path, plain floats."""
        self.rk4_steps = self.spec.rk4_factory(self.acceleration_function)
        """rk4_steps(x, tau1, tau2, h, count, torque_limit, max_speed, damping, coulomb,
        smoothing) -> (x after ``count`` RK4 steps of ``h`` s, delivered torque sums): the legs
        driven through :class:`rrrobot_sim.actuator.LegDrive`'s model."""
        self.compiled = compiled
        """Whether :class:`rrrobot_sim.simulation.Simulation` steps with the compiled kernel
        (``_generated_dynamics_numba``, the same equations) or with :attr:`rk4_steps`."""
        self._damping = damping

    @functools.cached_property
    def kernel_parameters(self) -> FloatArray:
        """The ``parameters`` array of the compiled kernels (rrrobot_sim.kernels), made at
        first use: its generated module imports numba, which a simulator stepping on the
        Python model while the kernel loads must not wait for."""
        return _compiled_parameters(self.name, *self._mass_args, *self._damping)

    # -- matrix form, for analysis and tests -------------------------------------------------

    def mass_matrix(self, q: Vector) -> FloatArray:
        """M(q), kg m^2 (symmetric positive definite)."""
        values = self.spec.mass_matrix(*q, *self._mass_args)
        return np.array(values, dtype=float).reshape(self.dof, self.dof)

    def bias(self, q: Vector, qd: Vector) -> FloatArray:
        """h(q, q_dot) = C(q, q_dot) q_dot, the Coriolis and centrifugal terms, N m."""
        return np.array(self.spec.bias(*q, *qd, *self._mass_args), dtype=float)

    def generalized_forces(self, qd: Vector, torques: Vector) -> FloatArray:
        """Q: damping on the passive body joints, motor torques on the legs."""
        p = self.parameters
        body = [-p.yaw_damping * qd[0]] if not self._has_roll else [
            -p.roll_damping * qd[0], -p.yaw_damping * qd[1]]
        return np.array([*body, torques[0], torques[1]], dtype=float)

    def kinetic_energy(self, q: Vector, qd: Vector) -> float:
        """T = 1/2 q_dot^T M q_dot, J (the only energy: there is no gravity in these models)."""
        v = np.asarray(qd, dtype=float)
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def yaw_momentum(self, q: Vector, qd: Vector) -> float:
        """p_yaw = dT/d(yaw_rate): angular momentum about the world z axis through B, N m s.

        Yaw is cyclic and unactuated, so p_yaw is conserved without yaw damping.
        """
        row = self.body_dof - 1
        return float(self.mass_matrix(q)[row] @ np.asarray(qd, dtype=float))

    # -- fast path for the integrator --------------------------------------------------------

    def acceleration(
        self, q: Sequence[float], qd: Sequence[float], tau1: float, tau2: float
    ) -> tuple[float, ...]:
        """q_ddot for joint torques (tau1, tau2), N m."""
        return self.acceleration_function(*q, *qd, tau1, tau2)

    # -- attitude ----------------------------------------------------------------------------

    def roll_yaw(self, q: Sequence[float]) -> tuple[float, float]:
        """(roll, yaw) of the body, rad."""
        return (q[0], q[1]) if self._has_roll else (0.0, q[0])

    def roll_yaw_rates(self, qd: Sequence[float]) -> tuple[float, float]:
        return (qd[0], qd[1]) if self._has_roll else (0.0, qd[0])

    def legs(self, x: Sequence[float]) -> tuple[float, float]:
        """The two leg entries of a coordinate-ordered vector (angles, rates or accelerations)."""
        return (x[self.body_dof], x[self.body_dof + 1])


def _compiled_parameters(name: str, *values: float) -> FloatArray:
    # The kernels' constants, computed by the reference's own expressions (the same bits).
    from rrrobot_sim import _generated_dynamics_numba as compiled

    function = compiled.yaw_parameters if name == "yaw" else compiled.roll_yaw_parameters
    return np.asarray(function(*values), dtype=np.float64)


def body_angular_velocity(
    roll: float, roll_rate: float, yaw_rate: float
) -> tuple[float, float, float]:
    """Angular velocity of R = Rz(yaw) Rx(roll) in the body frame (base_link), rad/s."""
    return (roll_rate, yaw_rate * math.sin(roll), yaw_rate * math.cos(roll))
