"""The whole closed loop of a run whose control is a function of time only, compiled.

``rrrobot_bringup.offline.run_offline(stepwise=True)`` steps the cores in Python, one lockstep
period at a time: the gait controller's PD on the reference, :meth:`rrrobot_sim.simulation.Simulation.advance`
holding the command (zero-order hold) in RK4 steps split by
:data:`~rrrobot_sim.simulation.MAX_ANGLE_PER_STEP`, the drive's limit, and for the rolling
model the observation and contact checks after every hold. When the reference depends on time
alone (a gait, not a steering law reading the state), it is evaluated for the whole run at
once and :func:`closed_loop` does all the rest in one compiled call: the same operations in
the same order, so the same numbers (the tests compare whole runs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rrrobot_bringup.config import RunConfig
from rrrobot_gaits import configure as gait_configure
from rrrobot_gaits import pd
from rrrobot_gaits.gaits import GaitError
from rrrobot_gaits.library import GaitLibrary
from rrrobot_msgs_py.numba_cache import drop_stale, njit
from rrrobot_sim import configure as sim_configure
from rrrobot_sim import kernels, rolling
from rrrobot_sim import simulation as simulation_module
from rrrobot_sim.models import Model
from rrrobot_sim.rolling import RollingModel
from rrrobot_sim.simulation import (
    MAX_ANGLE_PER_STEP,
    MAX_RATE,
    MAX_SUBSTEP_FACTOR,
    MODEL_INDEX,
    NANOSECONDS,
    DivergenceError,
)

FINISHED = 0
TOO_FAST = 1
"""A hold needed more than MAX_SUBSTEP_FACTOR times its nominal steps (value: the rate)."""
NOT_FINITE = 2
RATE_LIMIT = 3
"""Rates beyond MAX_RATE after a hold (value: the rate)."""
ASSUMPTION = 4
"""The rolling model's contact assumptions broke at the returned sample."""

drop_stale(__file__, [*kernels.COMPILED_SOURCES, kernels.__file__, pd.__file__])
_pd_torque = njit(cache=True)(pd.pd_torque)


@njit(cache=True)
def closed_loop(model: int, dof: int, state: NDArray[np.float64], reference: NDArray[np.float64],
                gains: NDArray[np.float64], drive: NDArray[np.float64], hold: float, nominal: int,
                max_angle: float, max_substeps: int, max_rate: float, initial_step: float,
                leg_inertia: float, parameters: NDArray[np.float64], states: NDArray[np.float64],
                commands: NDArray[np.float64], efforts: NDArray[np.float64],
                specific_forces: NDArray[np.float64], friction_ratios: NDArray[np.float64],
                broken: NDArray[np.float64]) -> tuple[int, int, float]:
    """The lockstep closed loop over ``reference.shape[0]`` samples from ``state``.

    Sample k's state goes into ``states[k]`` and the command answering it into
    ``commands[k]``: the PD law on ``reference[k]`` = (position 1, 2, velocity 1, 2,
    acceleration 1, 2) with ``gains`` = (kp, kd, feed-forward inertia, PD torque limit), held
    for ``hold`` s, at least ``nominal`` RK4 steps. ``efforts[k]`` is the mean delivered
    torque over the hold before sample k. The rolling model also fills
    ``specific_forces[k]`` and ``friction_ratios[k]``, observed after each hold under the
    command held (sample 0: at rest under no torque, friction smoothed for ``initial_step``).
    ``drive`` = (torque limit, no-load speed, viscous damping, Coulomb friction).

    Returns (outcome, sample, value): FINISHED with the number of samples, or why and where
    the run stopped: the samples before ``sample`` are filled; ``value`` is the offending
    rate; for ASSUMPTION, ``broken`` holds the contact figures of
    :func:`rrrobot_sim.rolling.assumption_broken` (normal force, tilt, clearances).
    """
    samples = reference.shape[0]
    n = state.shape[0]
    kp, kd, feedforward, pd_limit = gains[0], gains[1], gains[2], gains[3]
    torque_limit, max_speed, damping, coulomb = drive[0], drive[1], drive[2], drive[3]
    rolling = model == kernels.ROLLING
    x = state.copy()
    trial = np.empty(n)
    efforts[0, 0] = 0.0
    efforts[0, 1] = 0.0
    if rolling:
        smoothing = kernels.smoothing_speed(coulomb, initial_step, leg_inertia)
        # Simulation.reset has already checked the contact at rest (it raises AssumptionError).
        figures = kernels.observe(x, 0.0, 0.0, drive, smoothing, parameters, specific_forces[0])
        friction_ratios[0] = figures[1] / figures[0]
    leg = 5 if rolling else dof - 2
    leg_rate = n - 2
    for k in range(samples):
        for i in range(n):
            states[k, i] = x[i]
        command1 = _pd_torque(kp, kd, feedforward, pd_limit, reference[k, 0], reference[k, 2],
                              reference[k, 4], x[leg], x[leg_rate])
        command2 = _pd_torque(kp, kd, feedforward, pd_limit, reference[k, 1], reference[k, 3],
                              reference[k, 5], x[leg + 1], x[leg_rate + 1])
        commands[k, 0] = command1
        commands[k, 1] = command2
        if k == samples - 1:
            break
        # Simulation.limit, Simulation._steps, Simulation.advance, Simulation._check.
        command1 = min(max(command1, -torque_limit), torque_limit)
        command2 = min(max(command2, -torque_limit), torque_limit)
        fastest = 0.0
        for i in range(dof, n):
            fastest = max(fastest, abs(x[i]))
        needed = max(nominal, math.ceil(hold * fastest / max_angle - 1e-9))
        if needed > max_substeps * nominal:
            return TOO_FAST, k, fastest
        h = hold / needed
        smoothing = kernels.smoothing_speed(coulomb, h, leg_inertia)
        trial[:] = x
        delivered1, delivered2 = kernels.rk4_steps(model, trial, command1, command2, h, needed,
                                                   torque_limit, max_speed, damping, coulomb,
                                                   smoothing, parameters)
        fastest = 0.0
        for i in range(n):
            if not math.isfinite(trial[i]):
                return NOT_FINITE, k, 0.0
            if i >= dof:
                fastest = max(fastest, abs(trial[i]))
        if fastest > max_rate:
            return RATE_LIMIT, k, fastest
        x[:] = trial
        efforts[k + 1, 0] = delivered1 / needed
        efforts[k + 1, 1] = delivered2 / needed
        if rolling:
            figures = kernels.observe(x, command1, command2, drive, smoothing, parameters,
                                      specific_forces[k + 1])
            if not kernels.contact_holds(figures):
                _keep(figures, broken)
                return ASSUMPTION, k + 1, 0.0
            friction_ratios[k + 1] = figures[1] / figures[0]
    return FINISHED, samples, 0.0


@njit(cache=True)
def _keep(figures: tuple[float, float, float, float, float], broken: NDArray[np.float64]) -> None:
    broken[0] = figures[0]
    broken[1] = figures[2]
    broken[2] = figures[3]
    broken[3] = figures[4]


@dataclass(frozen=True)
class Trajectory:
    """What :func:`simulate` computed: one row per lockstep sample (SI units).

    ``states`` are the model's (q, q_dot) or (q, u); ``commands`` the PD torques answering
    each state, ``efforts`` the mean delivered motor torques over the hold before it;
    ``reference`` rows as :data:`rrrobot_gaits.gaits.References`. The rolling model adds the
    accelerometer's exact ``specific_forces`` and the ``friction_ratios`` |F_t|/F_n.
    """

    model: Model | RollingModel
    time_ns: NDArray[np.int64]
    states: NDArray[np.float64]
    commands: NDArray[np.float64]
    efforts: NDArray[np.float64]
    reference: NDArray[np.float64]
    specific_forces: NDArray[np.float64] | None
    friction_ratios: NDArray[np.float64] | None
    stopped: str | None
    """Why the run ended early (the rolling model's assumptions broke: which and when)."""


def simulate(config: RunConfig, duration: float, gait_library: GaitLibrary | None = None) -> Trajectory:
    """The closed loop of ``config`` for ``duration`` sim seconds in one compiled call.

    Raises what the step-by-step run raises: DivergenceError for a state the integrator
    cannot follow, AssumptionError if the rolling model is broken at rest; an assumption
    broken later ends the run (``stopped`` says which and when). A run to a ``goal`` steers
    on the odometry's estimate, which this loop does not compute: GaitError (``run_offline``
    runs those step by step). A library gait comes from ``gait_library`` (default: the
    configured library).
    """
    if config.gait["goal"]:
        raise GaitError(f"the compiled loop runs gaits open loop; goal {list(config.gait['goal'])} "
                        "steers on the odometry: run it with run_offline (rrrobot simulate)")
    simulation = sim_configure.simulation(config.simulator, config.initial_legs(gait_library))
    model = simulation.model
    state = simulation.state
    controller = gait_configure.controller(config.gait, gait_library)
    controller.command(0.0, state.legs, state.leg_rates)  # starts the gait from the pose, as at t = 0
    step_ns = config.step_ns
    samples = round(duration * NANOSECONDS / step_ns) + 1
    time_ns = np.arange(samples, dtype=np.int64) * step_ns
    reference = controller.references(time_ns / NANOSECONDS)
    gains = controller.pd.gains
    drive = simulation.drive
    n = len(state.q) + len(state.qd)
    rolling_model = isinstance(model, RollingModel)
    states = np.empty((samples, n))
    commands = np.empty((samples, 2))
    efforts = np.empty((samples, 2))
    specific_forces = np.zeros((samples, 3))
    friction_ratios = np.zeros(samples)
    hold = step_ns / NANOSECONDS
    broken = np.zeros(4)
    outcome, sample, value = closed_loop(
        MODEL_INDEX[model.name], model.dof, np.array(simulation.state_vector), reference,
        np.array([gains.kp, gains.kd, gains.feedforward_inertia, gains.torque_limit]),
        np.array([drive.torque_limit, drive.max_speed, drive.damping, drive.coulomb]),
        hold, simulation.nominal_steps(step_ns), MAX_ANGLE_PER_STEP, MAX_SUBSTEP_FACTOR, MAX_RATE,
        1.0 / simulation.physics_rate, model.parameters.leg_inertia, model.kernel_parameters,
        states, commands, efforts, specific_forces, friction_ratios, broken)
    stopped = None
    if outcome == ASSUMPTION:  # broken by the hold that led to ``sample``: the run ends before it
        stopped = rolling.assumption_broken(int(time_ns[sample]) / NANOSECONDS, *broken.tolist())
        samples = sample
    elif outcome != FINISHED:  # the hold from ``sample`` diverged: Simulation.advance's words
        at = int(time_ns[sample])
        stopped = simulation_module.tipping_over(model, states[sample], at)
        if stopped is None:
            raise DivergenceError(simulation_module.too_fast(value, at) if outcome == TOO_FAST
                                  else simulation_module.rate_limit(value, at) if outcome == RATE_LIMIT
                                  else simulation_module.not_finite(at))
        samples = sample + 1
    return Trajectory(model=model, time_ns=time_ns[:samples], states=states[:samples],
                      commands=commands[:samples], efforts=efforts[:samples],
                      reference=reference[:samples],
                      specific_forces=specific_forces[:samples] if rolling_model else None,
                      friction_ratios=friction_ratios[:samples] if rolling_model else None,
                      stopped=stopped)

