"""The legs' motors and friction, and the simulation staying physical under any command."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rrrobot_msgs_py.names import MODEL_NAMES, PINNED_MODELS
from rrrobot_sim.actuator import LegDrive
from rrrobot_sim.models import Model
from rrrobot_sim.rolling import RollingModel
from rrrobot_sim.simulation import NANOSECONDS, DivergenceError, Simulation

STEP_NS = 5_000_000
PASS_THROUGH = (1e300, 1e300, 0.0, 0.0, 1.0)
"""Drive arguments of the generated steps under which commands reach the joints unchanged."""


def hold(sim: Simulation, torques: tuple[float, float], seconds: float) -> list[tuple[float, float]]:
    """Leg rates after each 5 ms hold of ``torques``."""
    rates = []
    for _ in range(round(seconds * NANOSECONDS / STEP_NS)):
        rates.append(sim.advance(torques, STEP_NS).leg_rates)
    return rates


def test_torque_speed_band() -> None:
    drive = LegDrive(torque_limit=1.0, max_speed=10.0)
    assert drive.motor_torque(0.5, 0.0) == 0.5
    assert drive.motor_torque(1.0, 5.0) == pytest.approx(0.5)  # half torque at half speed
    assert drive.motor_torque(1.0, 10.0) == pytest.approx(0.0)  # none at the no-load speed
    assert drive.motor_torque(1.0, 12.0) < 0.0  # a leg pushed faster is braked
    assert drive.motor_torque(-1.0, -5.0) == pytest.approx(-0.5)
    assert drive.motor_torque(-1.0, 5.0) == -1.0  # braking a forward leg: full current limit
    assert drive.limit(3.0) == 1.0 and drive.limit(-3.0) == -1.0


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_generated_drive_matches_the_readable_model(name: str) -> None:
    """The drive inlined in the generated RK4 equals LegDrive's methods applied step by step."""
    drive = LegDrive(torque_limit=0.8, max_speed=6.0, damping=0.002, coulomb=0.01)
    model: Model | RollingModel = RollingModel() if name == "rolling" else Model(name)
    inertia = model.parameters.leg_inertia
    h, steps = 1e-3, 400
    if isinstance(model, RollingModel):
        x0 = list(model.rest_state((0.3, 1.2)))
    else:
        x0 = [0.0] * model.body_dof + [0.3, 1.2] + [0.0] * model.dof
    x0[-2], x0[-1] = 5.5, -0.2  # one leg near its no-load speed, one slow (Coulomb near rest)
    fast, d1, d2 = model.rk4_steps(x0, 0.8, 0.05, h, steps, drive.torque_limit, drive.max_speed,
                                   drive.damping, drive.coulomb, drive.smoothing_speed(h, inertia))
    x = tuple(x0)
    delivered = [0.0, 0.0]
    for _ in range(steps):
        applied = []
        for leg, command in enumerate((0.8, 0.05)):
            speed = x[len(x) - 2 + leg]  # every model's state ends with the two leg rates
            torque = drive.motor_torque(command, speed)
            delivered[leg] += torque
            applied.append(torque + drive.friction(speed, h, inertia))
        x, _, _ = model.rk4_steps(x, applied[0], applied[1], h, 1, *PASS_THROUGH)
    np.testing.assert_allclose(fast, x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose((d1, d2), delivered, rtol=1e-12)


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_constant_torque_cannot_spin_a_leg_past_the_no_load_speed(name: str) -> None:
    """The defect: 1 N m held from `ros2 topic pub` reached 59,035 rad/s in 2 minutes."""
    sim = Simulation(Model(name), drive=LegDrive(max_speed=10.0))
    rates = np.array(hold(sim, (1.0, 0.0), 120.0))
    assert np.all(np.isfinite(rates))
    # The joint rate is relative to the body, whose reaction can carry it a little past the
    # motor's speed; beyond it the motor brakes.
    assert np.abs(rates[:, 0]).max() <= 10.0 * 1.01
    assert rates[-1, 0] > 9.5  # it does get there: the band, not a clamp, limits it


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_unequal_and_random_torques_stay_bounded(name: str) -> None:
    """Unequal torques diverged the model within 4 s; random +-1 N m diverged it offline."""
    sim = Simulation(Model(name))
    hold(sim, (1.0, -0.4), 30.0)
    rng = np.random.default_rng(8)
    for _ in range(6000):  # 30 s more of random commands, a new one every 5 ms
        sim.advance((rng.uniform(-1, 1), rng.uniform(-1, 1)), STEP_NS)
    state = sim.state
    assert all(math.isfinite(v) for v in (*state.q, *state.qd))
    assert max(abs(v) for v in state.leg_rates) <= 10.0 * 1.01
    assert max(abs(v) for v in state.qd) < 50.0


def test_viscous_friction_sets_the_terminal_speed() -> None:
    """Below the band a constant torque against viscous friction settles at tau / c."""
    sim = Simulation(Model("yaw"), drive=LegDrive(damping=0.05, max_speed=1000.0))
    rates = hold(sim, (0.1, 0.0), 20.0)
    # p_yaw is conserved, so the body turns against the leg; the leg's own rate still tends
    # to tau / c once the body's response has died down.
    assert rates[-1][0] == pytest.approx(0.1 / 0.05, rel=0.05)


def test_coulomb_friction_holds_back_a_smaller_torque() -> None:
    """Below the friction level a leg only creeps, at the smoothed law's speed
    w_s atanh(tau / f_c); above it, it accelerates away."""
    drive = LegDrive(coulomb=0.05)
    sim = Simulation(Model("roll_yaw"), drive=drive)
    hold(sim, (0.04, -0.04), 5.0)
    creep = drive.smoothing_speed(1e-3, sim.model.parameters.leg_inertia) * math.atanh(0.04 / 0.05)
    assert sim.state.leg_rates[0] == pytest.approx(creep, rel=0.2)
    assert sim.state.leg_rates[1] == pytest.approx(-creep, rel=0.2)
    hold(sim, (0.2, -0.2), 0.5)
    assert min(abs(v) for v in sim.state.leg_rates) > 10 * creep


def test_fast_motion_is_split_into_shorter_steps() -> None:
    """Legs far faster than the gaits' (a 1000 rad/s motor) stay accurate: the same run at
    1 kHz and at 16 kHz agrees to RK4 accuracy, because fast states take shorter steps."""
    drive = LegDrive(torque_limit=5.0, max_speed=1000.0)
    results = []
    for rate in (1000.0, 16000.0):
        sim = Simulation(Model("roll_yaw"), physics_rate=rate, drive=drive)
        hold(sim, (1.0, -0.6), 0.5)  # below the band: the motors deliver the command
        results.append(np.array([*sim.state.q, *sim.state.qd]))
    assert np.abs(results[0][-2:]).max() > 100.0
    np.testing.assert_allclose(results[0], results[1], rtol=1e-7, atol=1e-7)


def test_divergence_is_reported_and_the_state_kept() -> None:
    sim = Simulation(Model("yaw"))
    sim.advance((0.1, 0.1), STEP_NS)
    before = sim.state
    sim._x[-1] = 1e9  # a state no command can reach: rates beyond what RK4 can follow
    with pytest.raises(DivergenceError, match="beyond what the integrator can follow"):
        sim.advance((0.0, 0.0), STEP_NS)
    assert sim.state.time_ns == before.time_ns
    sim.reset(keep_time=True)
    assert sim.advance((0.0, 0.0), STEP_NS).time_ns == before.time_ns + STEP_NS
