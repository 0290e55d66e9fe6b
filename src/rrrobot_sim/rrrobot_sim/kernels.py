"""The simulator's compiled kernels: every model's RK4 steps behind one call, and the rolling
model's observation and contact checks after a hold.

The models' kernels are generated (``_generated_dynamics_numba``, ``_generated_rolling_numba``,
from the same SymPy derivations and emitter as the readable Python). Everything here is
``njit(cache=True)``: the first use on a machine compiles, later processes load the cache.
The closed loop of a whole run (``rrrobot_bringup.closed_loop``) is built on these.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py.numba_cache import drop_stale, njit
from rrrobot_sim import _generated_dynamics_numba, _generated_rolling_numba, actuator, rolling, simulation
from rrrobot_sim._generated_dynamics_numba import roll_yaw_rk4_steps, yaw_rk4_steps
from rrrobot_sim._generated_rolling_numba import rolling_observation, rolling_rk4_steps
from rrrobot_sim.simulation import MODEL_INDEX

COMPILED_SOURCES = [Path(m.__file__ or "") for m in (_generated_dynamics_numba, _generated_rolling_numba,
                                                     actuator, rolling, simulation)]
"""What this module's kernels are compiled from besides it (rrrobot_msgs_py.numba_cache)."""
drop_stale(__file__, COMPILED_SOURCES)

ROLLING = MODEL_INDEX["rolling"]

_motor_torque = njit(cache=True)(actuator.motor_torque)
_friction = njit(cache=True)(actuator.friction)
_contact_figures = njit(cache=True)(rolling.contact_figures)
smoothing_speed = njit(cache=True)(actuator.smoothing_speed)


@njit(cache=True)
def rk4_steps(model: int, state: NDArray[np.float64], tau1: float, tau2: float, h: float, count: int,
              torque_limit: float, max_speed: float, damping: float, coulomb: float, smoothing: float,
              parameters: NDArray[np.float64]) -> tuple[float, float]:
    """``count`` RK4 steps of model ``model`` (:data:`MODEL_INDEX`) on ``state`` in place;
    returns the sums of the delivered motor torques."""
    if model == 0:
        return yaw_rk4_steps(state, tau1, tau2, h, count, torque_limit, max_speed, damping, coulomb,
                             smoothing, parameters)
    if model == 1:
        return roll_yaw_rk4_steps(state, tau1, tau2, h, count, torque_limit, max_speed, damping,
                                  coulomb, smoothing, parameters)
    return rolling_rk4_steps(state, tau1, tau2, h, count, torque_limit, max_speed, damping, coulomb,
                             smoothing, parameters)


@njit(cache=True)
def observe(state: NDArray[np.float64], command1: float, command2: float,
            drive: NDArray[np.float64], smoothing: float, parameters: NDArray[np.float64],
            specific_force: NDArray[np.float64]) -> tuple[float, float, float, float, float]:
    """The rolling model at ``state`` under the commands as the drive applies them there
    (Simulation._observe, friction at the ``smoothing`` speed of the hold's steps): writes the
    accelerometer's specific force, returns (normal force, tangential force, tilt,
    clearance of leg 1, of leg 2)."""
    torque_limit, max_speed, damping, coulomb = drive[0], drive[1], drive[2], drive[3]
    applied1 = (_motor_torque(command1, state[10], torque_limit, max_speed)
                + _friction(state[10], damping, coulomb, smoothing))
    applied2 = (_motor_torque(command2, state[11], torque_limit, max_speed)
                + _friction(state[11], damping, coulomb, smoothing))
    v = rolling_observation(state[0], state[1], state[2], state[3], state[4], state[5], state[6],
                            state[7], state[8], state[9], state[10], state[11], applied1, applied2,
                            parameters)
    specific_force[0] = v[10]
    specific_force[1] = v[11]
    specific_force[2] = v[12]
    normal, tangential, angle = _contact_figures(state[2], state[3], v[7], v[8], v[9])
    return normal, tangential, angle, v[13], v[14]


@njit(cache=True)
def contact_holds(figures: tuple[float, float, float, float, float]) -> bool:
    """ContactWatch.check's conditions: the floor pushes, the rim is off it, the legs above it."""
    normal, _, angle, clearance1, clearance2 = figures
    return normal > 0.0 and angle < math.pi / 2 and min(clearance1, clearance2) > 0.0
