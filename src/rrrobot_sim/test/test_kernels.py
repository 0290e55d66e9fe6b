"""The compiled kernels (rrrobot_sim.kernels, the generated numba modules) against the
readable Python models they are generated beside: Simulation steps the same states."""

from __future__ import annotations

import math

import pytest

from rrrobot_sim.actuator import LegDrive
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.rolling import RollingModel, RollingParameters
from rrrobot_sim.simulation import Simulation

DRIVE = LegDrive(torque_limit=1.0, max_speed=15.0, damping=0.002, coulomb=0.01)


def model(name: str, compiled: bool) -> Model | RollingModel:
    robot = RobotParameters(roll_damping=0.3, yaw_damping=0.2)
    if name == "rolling":
        return RollingModel(RollingParameters(robot=robot, pitch_damping=0.1), compiled=compiled)
    return Model(name, robot, compiled=compiled)


@pytest.mark.parametrize("name", ["yaw", "roll_yaw", "rolling"])
def test_the_compiled_step_is_the_python_step(name: str) -> None:
    """Torques that drive the legs hard (the band, friction, more substeps while fast): the
    compiled and the interpreted RK4 agree to the last bit over 400 holds."""
    fast, slow = (Simulation(model(name, c), drive=DRIVE, initial_legs=(0.2, 1.4)) for c in (True, False))
    for k in range(400):
        torques = (0.9 * math.sin(0.05 * k), -0.7 * math.cos(0.031 * k))
        a, b = fast.advance(torques, 5_000_000), slow.advance(torques, 5_000_000)
        assert a == b, k
    assert abs(a.leg_rates[0]) > 1.0  # fast enough to matter


def test_a_simulation_steps_on_python_until_its_kernel_has_loaded(monkeypatch: pytest.MonkeyPatch) -> None:
    """wait_for_kernel=False (the simulator node): the holds before the kernel is loaded run on
    the Python model, those after on the kernel; the states are those of a compiled run."""
    from rrrobot_sim import simulation

    kernel = simulation.load_compiled_rk4()
    reference = Simulation(model("roll_yaw", True), drive=DRIVE, initial_legs=(0.2, 1.4))
    monkeypatch.setattr(simulation, "_compiled_rk4", None)
    sim = Simulation(model("roll_yaw", True), drive=DRIVE, initial_legs=(0.2, 1.4), wait_for_kernel=False)
    for k in range(40):
        if k == 20:
            assert sim._kernel is None
            monkeypatch.setattr(simulation, "_compiled_rk4", kernel)  # as a loading thread leaves it
        torques = (0.9 * math.sin(0.05 * k), -0.7 * math.cos(0.031 * k))
        assert sim.advance(torques, 5_000_000) == reference.advance(torques, 5_000_000), k
    assert sim._kernel is kernel
