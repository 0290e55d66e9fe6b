"""The hardware stand-in: a model integrated with fixed-step RK4, torques held per command.

Time is an argument, never read from a clock: the caller says how long each command is held
(zero-order hold, as a motor driver does between control ticks). Time is kept in integer
nanoseconds so that stamps derived from it never drift.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrrobot_msgs_py.parameters import SIMULATOR
from rrrobot_sim import rolling
from rrrobot_sim.actuator import LegDrive
from rrrobot_sim.models import Model, body_angular_velocity
from rrrobot_sim.rolling import AssumptionError, ContactReport, ContactWatch, RollingModel

MODEL_INDEX = {"yaw": 0, "roll_yaw": 1, "rolling": 2}
"""The ``model`` argument of the compiled kernels (rrrobot_sim.kernels)."""

__all__ = ["NANOSECONDS", "AssumptionError", "CommandError", "DivergenceError", "Simulation",
           "SimulationState"]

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
    pitch, pitch_rate:
        The rolling model's pitch (rad) and its rate (rad/s); 0 in the pinned models.
    position, linear_velocity:
        The rolling model's B in ``world`` (m) and its velocity in base_link (m/s); None in
        the pinned models, whose B does not move.
    specific_force:
        The rolling model's accelerometer reading at B in base_link, m/s^2, under the
        command being held.
    contact:
        The rolling model's watched assumptions (normal force, friction need, tilt,
        clearance) at this state.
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
    pitch: float = 0.0
    pitch_rate: float = 0.0
    position: tuple[float, float, float] | None = None
    linear_velocity: tuple[float, float, float] | None = None
    specific_force: tuple[float, float, float] | None = None
    contact: ContactReport | None = None

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return self.time_ns / NANOSECONDS

    @property
    def angular_velocity(self) -> tuple[float, float, float]:
        """Body angular velocity in base_link, rad/s."""
        if self.position is None:
            return body_angular_velocity(self.roll, self.roll_rate, self.yaw_rate)
        return rolling.body_angular_velocity(self.roll, self.pitch, self.roll_rate, self.pitch_rate,
                                             self.yaw_rate)


_compiled_rk4: Any = None
"""``rrrobot_sim.kernels.rk4_steps`` once :func:`load_compiled_rk4` has loaded it."""
_loader: threading.Thread | None = None


def load_compiled_rk4() -> Any:
    """The compiled RK4 of every model (``rrrobot_sim.kernels.rk4_steps``), imported and
    loaded by numba (from its cache, or compiled once per machine): zero steps of the yaw
    model, whose signature is every model's. Thread-safe (Python's import lock, numba's
    compile lock)."""
    global _compiled_rk4
    if _compiled_rk4 is None:
        from rrrobot_sim.kernels import rk4_steps

        rk4_steps(MODEL_INDEX["yaw"], np.zeros(6), 0.0, 0.0, 1.0, 0, 1.0, 1.0, 0.0, 0.0, 1.0,
                  np.zeros(6))
        _compiled_rk4 = rk4_steps
    return _compiled_rk4


def start_loading_compiled_rk4() -> None:
    """:func:`load_compiled_rk4` in a daemon thread (once per process): numba's import and
    cache load (0.8 s on a quiet machine, up to 2 s on a loaded one) do not stop the caller,
    though they share its interpreter (the import holds the GIL)."""
    global _loader
    if _loader is None and _compiled_rk4 is None:
        _loader = threading.Thread(target=load_compiled_rk4, name="load_compiled_rk4", daemon=True)
        _loader.start()


MAX_ANGLE_PER_STEP = 0.02
"""Largest angle any coordinate may turn in one RK4 step, rad. Normal runs stay far below it
at ``physics_rate`` (about 3 mrad per ms); faster motion is split into shorter steps, so RK4
keeps its accuracy whatever the rates."""
MAX_SUBSTEP_FACTOR = 64
"""At most this many times the nominal steps per command; needing more is a divergence."""
TIPPING_TILT = math.radians(60.0)
"""A rolling model that diverges beyond this tilt is falling onto its rim, rad."""
MAX_RATE = 1.0e4
"""Any rate beyond this (rad/s) is a diverged state, not motion a robot can have."""


class Simulation:
    """Integrates a :class:`Model` or :class:`RollingModel` with RK4 at ``physics_rate`` between
    torque commands.

    The rolling model's assumptions are checked after every hold (:class:`ContactWatch`): a
    state that lifts off, tips over the rim or puts a leg into the floor raises
    :class:`AssumptionError`, saying which and when, and the run is over (the state stays
    where it broke). A friction need above ``friction_coefficient`` is only flagged in the
    state's ``contact`` report.

    Parameters
    ----------
    model:
        The dynamics to integrate.
    physics_rate:
        Integration rate, Hz; each held command is split into equal RK4 steps no longer
        than ``1 / physics_rate`` (and shorter while the state moves fast, see
        :data:`MAX_ANGLE_PER_STEP`).
    drive:
        The legs' motors and joint friction (torque limit, torque-speed band, friction).
    initial_legs:
        (phi1, phi2) at rest at t = 0, rad. Body attitude starts at zero (the rolling model:
        pitch at its static equilibrium, see :meth:`RollingModel.rest_state`).
    wait_for_kernel:
        A compiled model's kernel is loaded now (True), or the holds run on the Python model
        until someone has loaded it (False; :func:`start_loading_compiled_rk4`: the simulator
        node does once a run is long enough to repay numba's load). The two agree to the last
        bit (src/rrrobot_sim/test/test_kernels.py), so when the switch happens does not
        change a run.
    """

    def __init__(
        self,
        model: Model | RollingModel,
        *,
        physics_rate: float = SIMULATOR["physics_rate"].default,
        drive: LegDrive | None = None,
        initial_legs: tuple[float, float] = (0.0, 0.0),
        wait_for_kernel: bool = True,
    ) -> None:
        _check_rate(physics_rate)
        if not all(math.isfinite(a) for a in initial_legs) or len(initial_legs) != 2:
            raise ValueError(f"initial_legs must be two finite angles, got {initial_legs}")
        self.model = model
        self.physics_rate = float(physics_rate)
        self.drive = drive or LegDrive()
        self.initial_legs = (float(initial_legs[0]), float(initial_legs[1]))
        self._kernel: Any = None
        self.wait_for_kernel = wait_for_kernel
        self.reset()
        if model.compiled:
            self._load_kernel()

    @property
    def torque_limit(self) -> float:
        """Limit on each leg torque, N m."""
        return self.drive.torque_limit

    def reconfigure(self, *, model: Model | RollingModel | None = None, physics_rate: float | None = None,
                    drive: LegDrive | None = None) -> None:
        """Change damping or masses (a new model of the same kind), rate or drive; keep the state."""
        if model is not None:
            if model.name != self.model.name:
                raise ValueError(f"cannot switch a running {self.model.name} simulation to {model.name}")
            self.model = model
            if isinstance(model, RollingModel):
                self._watch = ContactWatch(model)
            if model.compiled and self._kernel is None:
                self._load_kernel()
        if physics_rate is not None:
            _check_rate(physics_rate)
            self.physics_rate = float(physics_rate)
        if drive is not None:
            self.drive = drive

    def _load_kernel(self) -> None:
        """The compiled RK4, loaded now (:func:`load_compiled_rk4`), not in the first step."""
        if self.wait_for_kernel:
            self._kernel = load_compiled_rk4()

    def reset(self, *, keep_time: bool = False) -> None:
        """Back to rest at the initial pose; time restarts at zero unless ``keep_time``."""
        if not keep_time:
            self._time_ns = 0
        self._effort = (0.0, 0.0)
        if isinstance(self.model, RollingModel):
            self._x = list(self.model.rest_state(self.initial_legs))
            self._watch = ContactWatch(self.model)
            self._observe((0.0, 0.0), 1.0 / self.physics_rate)
        else:
            self._x = [0.0] * self.model.body_dof + list(self.initial_legs) + [0.0] * self.model.dof

    def _observe(self, command: tuple[float, float], h: float) -> None:
        """The rolling model's accelerations, accelerometer and contact at the current state,
        under ``command`` as the drive applies it there; raises AssumptionError."""
        model = self.model
        assert isinstance(model, RollingModel)
        d = self.drive
        inertia = model.parameters.leg_inertia
        applied = tuple(d.motor_torque(c, rate) + d.friction(rate, h, inertia)
                        for c, rate in zip(command, model.legs(self._x), strict=True))  # leg rates
        observation = model.observe(self._x, applied[0], applied[1])
        self._specific_force = observation.specific_force
        self._contact = self._watch.check(self._time_ns / NANOSECONDS, self._x, observation)

    @property
    def contact_watch(self) -> ContactWatch | None:
        """The rolling model's assumption watch (worst friction ratio, warnings), else None."""
        return self._watch if isinstance(self.model, RollingModel) else None

    @property
    def state(self) -> SimulationState:
        if isinstance(self.model, RollingModel):
            return self._rolling_state(self.model)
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

    def _rolling_state(self, model: RollingModel) -> SimulationState:
        x = self._x
        q, u = tuple(x[:model.dof]), tuple(x[model.dof:])
        vx, vy = model.velocity(x)
        return SimulationState(
            time_ns=self._time_ns, q=q, qd=u, legs=(q[5], q[6]), leg_rates=(u[3], u[4]),
            roll=q[2], yaw=q[4], roll_rate=u[0], yaw_rate=u[2], effort=self._effort,
            pitch=q[3], pitch_rate=u[1], position=(q[0], q[1], model.parameters.radius),
            linear_velocity=rolling.rotate_to_body(q[2], q[3], q[4], (vx, vy, 0.0)),
            specific_force=self._specific_force, contact=self._contact,
        )

    def limit(self, torques: tuple[float, float]) -> tuple[float, float]:
        """Torques after validation and the drive's current limit.

        Raises
        ------
        CommandError
            If there are not exactly two finite torques.
        """
        if len(torques) != 2:
            raise CommandError(f"expected 2 leg torques, got {len(torques)}")
        if not all(math.isfinite(t) for t in torques):
            raise CommandError(f"non-finite torque command {tuple(torques)}")
        return (self.drive.limit(torques[0]), self.drive.limit(torques[1]))

    def advance(self, torques: tuple[float, float], duration_ns: int) -> SimulationState:
        """Hold the command ``torques`` (N m) for ``duration_ns`` and return the new state.

        The motors deliver the command within their torque-speed band, re-evaluated at every
        RK4 step; the state's ``effort`` is the mean delivered motor torque over the hold.

        Raises
        ------
        CommandError
            On a rejected command; the state is left untouched.
        DivergenceError
            If the state would leave what the integrator can follow (non-finite, or rates
            beyond :data:`MAX_RATE`); the state is left at its last good value.
        AssumptionError
            If the rolling model no longer describes the robot at the new state.
        """
        if duration_ns <= 0:
            raise ValueError(f"duration must be positive, got {duration_ns} ns")
        command = self.limit(torques)
        try:
            steps = self._steps(duration_ns)
            h = duration_ns / NANOSECONDS / steps
            d = self.drive
            drive = (d.torque_limit, d.max_speed, d.damping, d.coulomb,
                     d.smoothing_speed(h, self.model.parameters.leg_inertia))
            x: Sequence[float]
            if self.model.compiled and self._kernel is None:
                self._kernel = _compiled_rk4  # still None while it loads
            if self.model.compiled and self._kernel is not None:
                array = np.array(self._x, dtype=np.float64)
                delivered1, delivered2 = self._kernel(MODEL_INDEX[self.model.name], array, command[0],
                                                      command[1], h, steps, *drive,
                                                      self.model.kernel_parameters)
                x = array.tolist()
            else:
                x, delivered1, delivered2 = self.model.rk4_steps(self._x, command[0], command[1], h,
                                                                 steps, *drive)
            self._check(x)
        except DivergenceError:
            tipping = tipping_over(self.model, self._x, self._time_ns)
            if tipping is not None:
                raise AssumptionError(tipping) from None
            raise
        self._x = list(x)
        self._time_ns += duration_ns
        self._effort = (delivered1 / steps, delivered2 / steps)
        if isinstance(self.model, RollingModel):
            self._observe(command, h)
        return self.state

    def nominal_steps(self, duration_ns: int) -> int:
        """RK4 steps for a hold of ``duration_ns`` by ``physics_rate`` alone."""
        return max(1, math.ceil(duration_ns / NANOSECONDS * self.physics_rate - 1e-9))

    @property
    def state_vector(self) -> tuple[float, ...]:
        """The model's state as integrated: (q, q_dot), or (q, u) for the rolling model."""
        return tuple(self._x)

    def _steps(self, duration_ns: int) -> int:
        """RK4 steps for a hold: by ``physics_rate``, more while the state moves fast."""
        seconds = duration_ns / NANOSECONDS
        nominal = self.nominal_steps(duration_ns)
        fastest = max(abs(v) for v in self._x[self.model.dof:])
        needed = max(nominal, math.ceil(seconds * fastest / MAX_ANGLE_PER_STEP - 1e-9))
        if needed > MAX_SUBSTEP_FACTOR * nominal:
            raise DivergenceError(too_fast(fastest, self._time_ns))
        return needed

    def _check(self, x: Sequence[float]) -> None:
        if not all(math.isfinite(v) for v in x):
            raise DivergenceError(not_finite(self._time_ns))
        fastest = max(abs(v) for v in x[self.model.dof:])
        if fastest > MAX_RATE:
            raise DivergenceError(rate_limit(fastest, self._time_ns))


# The divergences' words, for Simulation and the compiled closed loop alike.

def too_fast(fastest: float, time_ns: int) -> str:
    return (f"rates of {fastest:.3g} rad/s at t = {time_ns / NANOSECONDS:.6f} s "
            "are beyond what the integrator can follow")


def not_finite(time_ns: int) -> str:
    return f"state diverged at t = {time_ns / NANOSECONDS:.6f} s"


def rate_limit(fastest: float, time_ns: int) -> str:
    return f"rates reached {fastest:.3g} rad/s at t = {time_ns / NANOSECONDS:.6f} s"


def tipping_over(model: Model | RollingModel, x: Sequence[float], time_ns: int) -> str | None:
    """A rolling body falling onto its rim diverges within a hold (Euler rates grow without
    bound as pitch nears 90 deg): that is a tip-over, said as one; None otherwise."""
    if not isinstance(model, RollingModel):
        return None
    tilt = rolling.tilt(x[2], x[3])
    if tilt > TIPPING_TILT:
        return (f"tip-over at t = {time_ns / NANOSECONDS:.3f} s: tilt {math.degrees(tilt):.1f} deg and "
                "falling, the hull's rim reaches the floor")
    return None


def _check_rate(physics_rate: float) -> None:
    if not (math.isfinite(physics_rate) and physics_rate > 0.0):
        raise ValueError(f"physics_rate must be > 0 Hz, got {physics_rate}")
