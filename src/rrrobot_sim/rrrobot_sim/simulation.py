"""The hardware stand-in: a model integrated with fixed-step RK4, torques held per command.

Time is an argument, never read from a clock: the caller says how long each command is held
(zero-order hold, as a motor driver does between control ticks). Time is kept in integer
nanoseconds so that stamps derived from it never drift.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rrrobot_sim.models import Model, body_angular_velocity

NANOSECONDS = 1_000_000_000


class CommandError(ValueError):
    """A torque command that must not be integrated (non-finite, wrong length)."""


class DivergenceError(RuntimeError):
    """The integrated state became non-finite."""


@dataclass(frozen=True)
class SimulationState:
    """One sample of the simulated robot.

    Attributes
    ----------
    time_ns:
        Simulation time, ns since the run started.
    q, qd:
        Generalized coordinates (rad) and rates (rad/s) in the model's coordinate order.
    legs, leg_rates:
        (phi1, phi2) in rad and their rates in rad/s.
    roll, yaw, roll_rate, yaw_rate:
        Body attitude (rad) and its rates (rad/s); roll is 0 in the yaw model.
    effort:
        Torques applied to (leg1, leg2) over the last step, after the limit, N m.
    """

    time_ns: int
    q: tuple[float, ...]
    qd: tuple[float, ...]
    legs: tuple[float, float]
    leg_rates: tuple[float, float]
    roll: float
    yaw: float
    roll_rate: float
    yaw_rate: float
    effort: tuple[float, float]

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return self.time_ns / NANOSECONDS

    @property
    def angular_velocity(self) -> tuple[float, float, float]:
        """Body angular velocity in base_link, rad/s."""
        return body_angular_velocity(self.roll, self.roll_rate, self.yaw_rate)


class Simulation:
    """Integrates a :class:`Model` with RK4 at ``physics_rate`` between torque commands.

    Parameters
    ----------
    model:
        The dynamics to integrate.
    physics_rate:
        Integration rate, Hz; each held command is split into equal RK4 steps no longer
        than ``1 / physics_rate``.
    torque_limit:
        Symmetric limit applied to each leg torque, N m.
    initial_legs:
        (phi1, phi2) at rest at t = 0, rad. Body attitude starts at zero.
    """

    def __init__(
        self,
        model: Model,
        *,
        physics_rate: float = 1000.0,
        torque_limit: float = 1.0,
        initial_legs: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        if not (math.isfinite(physics_rate) and physics_rate > 0.0):
            raise ValueError(f"physics_rate must be > 0 Hz, got {physics_rate}")
        if not (math.isfinite(torque_limit) and torque_limit > 0.0):
            raise ValueError(f"torque_limit must be > 0 N m, got {torque_limit}")
        if not all(math.isfinite(a) for a in initial_legs) or len(initial_legs) != 2:
            raise ValueError(f"initial_legs must be two finite angles, got {initial_legs}")
        self.model = model
        self.physics_rate = float(physics_rate)
        self.torque_limit = float(torque_limit)
        self.initial_legs = (float(initial_legs[0]), float(initial_legs[1]))
        self.reset()

    @classmethod
    def from_values(cls, values: Mapping[str, Any], initial_legs: tuple[float, float]) -> Simulation:
        """From the simulator's ROS parameters (model, masses, damping, rates, limit)."""
        from rrrobot_sim.parameters import RobotParameters

        return cls(Model(values["model"], RobotParameters.from_values(values)),
                   physics_rate=values["physics_rate"], torque_limit=values["torque_limit"],
                   initial_legs=initial_legs)

    def reconfigure(self, *, model: Model | None = None, physics_rate: float | None = None,
                    torque_limit: float | None = None) -> None:
        """Change damping or masses (a new model of the same kind), rate or limit; keep the state."""
        if model is not None:
            if model.name != self.model.name:
                raise ValueError(f"cannot switch a running {self.model.name} simulation to {model.name}")
            self.model = model
        if physics_rate is not None:
            if not (math.isfinite(physics_rate) and physics_rate > 0.0):
                raise ValueError(f"physics_rate must be > 0 Hz, got {physics_rate}")
            self.physics_rate = float(physics_rate)
        if torque_limit is not None:
            if not (math.isfinite(torque_limit) and torque_limit > 0.0):
                raise ValueError(f"torque_limit must be > 0 N m, got {torque_limit}")
            self.torque_limit = float(torque_limit)

    def reset(self, *, keep_time: bool = False) -> None:
        """Back to rest at the initial pose; time restarts at zero unless ``keep_time``."""
        self._x = [0.0] * self.model.body_dof + list(self.initial_legs) + [0.0] * self.model.dof
        if not keep_time:
            self._time_ns = 0
        self._effort = (0.0, 0.0)

    @property
    def state(self) -> SimulationState:
        n = self.model.dof
        q = tuple(self._x[:n])
        qd = tuple(self._x[n:])
        roll, yaw = self.model.roll_yaw(q)
        roll_rate, yaw_rate = self.model.roll_yaw_rates(qd)
        return SimulationState(
            time_ns=self._time_ns, q=q, qd=qd,
            legs=self.model.legs(q), leg_rates=self.model.legs(qd),
            roll=roll, yaw=yaw, roll_rate=roll_rate, yaw_rate=yaw_rate,
            effort=self._effort,
        )

    def limit(self, torques: tuple[float, float]) -> tuple[float, float]:
        """Torques after validation and the symmetric limit.

        Raises
        ------
        CommandError
            If there are not exactly two finite torques.
        """
        if len(torques) != 2:
            raise CommandError(f"expected 2 leg torques, got {len(torques)}")
        if not all(math.isfinite(t) for t in torques):
            raise CommandError(f"non-finite torque command {tuple(torques)}")
        lim = self.torque_limit
        return (min(max(torques[0], -lim), lim), min(max(torques[1], -lim), lim))

    def advance(self, torques: tuple[float, float], duration_ns: int) -> SimulationState:
        """Hold ``torques`` (N m, limited) for ``duration_ns`` and return the new state.

        Raises
        ------
        CommandError
            On a rejected command; the state is left untouched.
        DivergenceError
            If the state becomes non-finite (the state is left at the last finite value).
        """
        if duration_ns <= 0:
            raise ValueError(f"duration must be positive, got {duration_ns} ns")
        tau1, tau2 = self.limit(torques)
        steps = max(1, math.ceil(duration_ns * self.physics_rate / NANOSECONDS - 1e-9))
        h = duration_ns / NANOSECONDS / steps
        x = list(self.model.rk4_steps(self._x, tau1, tau2, h, steps))
        if not all(math.isfinite(v) for v in x):
            raise DivergenceError(f"state diverged at t = {self._time_ns / NANOSECONDS:.6f} s")
        self._x = x
        self._time_ns += duration_ns
        self._effort = (tau1, tau2)
        return self.state
