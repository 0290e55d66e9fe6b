"""Physics checks of the yaw and roll-yaw models against independent computations."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rrrobot_msgs_py.conversions import quaternion, roll_yaw_from_quaternion
from rrrobot_msgs_py.names import PINNED_MODELS
from rrrobot_sim.actuator import LegDrive
from rrrobot_sim.models import Model, body_angular_velocity
from rrrobot_sim.parameters import ParameterError, RobotParameters
from rrrobot_sim.simulation import CommandError, Simulation

RNG = np.random.default_rng(20031027)


def rotation(q: np.ndarray, model: str) -> np.ndarray:
    roll, yaw = (0.0, q[0]) if model == "yaw" else (q[0], q[1])
    cz, sz, cx, sx = math.cos(yaw), math.sin(yaw), math.cos(roll), math.sin(roll)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ rx


def world_points(q: np.ndarray, model: str, p: RobotParameters) -> list[tuple[float, np.ndarray]]:
    """Each point mass and its world position, from docs/interface.md's geometry."""
    phi1, phi2 = q[-2], q[-1]
    b, length = p.hip_offset, p.leg_length
    body = [np.zeros(3), np.array([0, b, 0]), np.array([0, -b, 0])]
    legs = [np.array([length * math.cos(phi1), b, length * math.sin(phi1)]),
            np.array([length * math.cos(phi2), -b, length * math.sin(phi2)])]
    r = rotation(q, model)
    return [(p.body_mass, r @ x) for x in body] + [(p.leg_mass, r @ x) for x in legs]


def numeric_mass_matrix(q: np.ndarray, model: str, p: RobotParameters) -> np.ndarray:
    """M = sum m J^T J with J the central-difference Jacobian of each mass position."""
    n, eps = len(q), 1e-6
    mass = np.zeros((n, n))
    for k, (m, _) in enumerate(world_points(q, model, p)):
        jac = np.zeros((3, n))
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = eps
            jac[:, j] = (world_points(q + dq, model, p)[k][1]
                         - world_points(q - dq, model, p)[k][1]) / (2 * eps)
        mass += m * jac.T @ jac
    return mass


def random_state(model: Model) -> tuple[np.ndarray, np.ndarray]:
    return RNG.uniform(-math.pi, math.pi, model.dof), RNG.uniform(-3, 3, model.dof)


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_mass_matrix_matches_point_mass_jacobians(name: str) -> None:
    model = Model(name)
    for _ in range(20):
        q, _ = random_state(model)
        np.testing.assert_allclose(model.mass_matrix(q), numeric_mass_matrix(q, name, model.parameters),
                                   rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_mass_matrix_symmetric_positive_definite(name: str) -> None:
    model = Model(name)
    for roll in np.linspace(-0.5, 0.5, 5):
        for phi1 in np.linspace(-math.pi, math.pi, 9):
            for phi2 in np.linspace(-math.pi, math.pi, 9):
                q = [roll, 0.3, phi1, phi2] if name == "roll_yaw" else [0.3, phi1, phi2]
                mass = model.mass_matrix(q)
                np.testing.assert_allclose(mass, mass.T, rtol=0, atol=1e-15)
                assert np.linalg.eigvalsh(mass).min() > 1e-4


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_leg_block_is_constant_leg_inertia(name: str) -> None:
    """The generated acceleration relies on M[legs, legs] = m_l l^2 I."""
    model = Model(name)
    for _ in range(10):
        q, _ = random_state(model)
        np.testing.assert_allclose(model.mass_matrix(q)[-2:, -2:],
                                   model.parameters.leg_inertia * np.eye(2), rtol=1e-14)


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_bias_equals_christoffel_terms_of_mass_matrix(name: str) -> None:
    """h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k, derivatives by central differences."""
    model = Model(name)
    eps = 1e-6
    for _ in range(10):
        q, qd = random_state(model)
        n = model.dof
        dmass = np.zeros((n, n, n))  # dmass[k] = dM/dq_k
        for k in range(n):
            dq = np.zeros(n)
            dq[k] = eps
            dmass[k] = (model.mass_matrix(q + dq) - model.mass_matrix(q - dq)) / (2 * eps)
        expected = np.einsum("kij,j,k->i", dmass, qd, qd) - 0.5 * np.einsum("ijk,j,k->i", dmass, qd, qd)
        np.testing.assert_allclose(model.bias(q, qd), expected, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_fast_acceleration_solves_the_equations_of_motion(name: str) -> None:
    params = RobotParameters(roll_damping=0.7, yaw_damping=0.4)
    model = Model(name, params)
    for _ in range(10):
        q, qd = random_state(model)
        tau = RNG.uniform(-1, 1, 2)
        qdd = np.linalg.solve(model.mass_matrix(q), model.generalized_forces(qd, tau) - model.bias(q, qd))
        np.testing.assert_allclose(model.acceleration(q, qd, *tau), qdd, rtol=1e-10, atol=1e-12)


def free_run(model: Model, seconds: float, torques: tuple[float, float] = (0.0, 0.0),
             rate: float = 1000.0) -> tuple[Simulation, list]:
    sim = Simulation(model, physics_rate=rate, initial_legs=(0.4, 2.0))
    # Start moving: a short torque pulse, then the requested torques.
    states = [sim.advance((0.05, -0.03), 100_000_000)]
    for _ in range(int(seconds * 100)):
        states.append(sim.advance(torques, 10_000_000))
    return sim, states


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_energy_conserved_without_torque_or_damping(name: str) -> None:
    model = Model(name)
    _, states = free_run(model, 10.0)
    energies = [model.kinetic_energy(s.q, s.qd) for s in states]
    assert energies[0] > 1e-3
    np.testing.assert_allclose(energies, energies[0], rtol=1e-8)


@pytest.mark.parametrize("name", PINNED_MODELS)
def test_yaw_momentum_conserved_even_with_leg_torques(name: str) -> None:
    """Leg torques are internal and yaw is cyclic: p_yaw stays at its value (zero at rest)."""
    model = Model(name)
    _, states = free_run(model, 5.0, torques=(0.01, 0.02))
    momenta = np.array([model.yaw_momentum(s.q, s.qd) for s in states])
    # The legs' share of p_yaw, m_l b l phi_dot, sets the scale the RK4 error is judged against.
    p = model.parameters
    scale = max(p.leg_mass * p.hip_offset * p.leg_length * max(map(abs, s.leg_rates)) for s in states)
    assert scale > 1e-3
    assert np.abs(momenta).max() < 1e-6 * scale
    assert max(abs(s.yaw) for s in states) > 1e-3


def test_roll_damping_dissipates_energy() -> None:
    model = Model("roll_yaw", RobotParameters(roll_damping=0.5, yaw_damping=0.5))
    _, states = free_run(model, 5.0)
    energies = [model.kinetic_energy(s.q, s.qd) for s in states]
    assert all(b <= a + 1e-15 for a, b in itertools.pairwise(energies))
    # The free legs keep spinning and keep shaking the body, so the decay is slow but steady.
    assert energies[-1] < 0.8 * energies[0]


def test_result_does_not_depend_on_step() -> None:
    """RK4 at 1 kHz agrees with 4 kHz to far better than the effects the paper reports."""
    finals = []
    for rate in (1000.0, 4000.0):
        sim, _ = free_run(Model("roll_yaw"), 4.0, rate=rate)
        finals.append(np.array(sim.state.q))
    np.testing.assert_allclose(finals[0], finals[1], rtol=0, atol=1e-9)


def test_bad_commands_are_rejected_and_not_integrated() -> None:
    sim = Simulation(Model("yaw"))
    before = sim.state
    for bad in ((math.nan, 0.0), (0.0, math.inf), (0.1,)):
        with pytest.raises(CommandError):
            sim.advance(bad, 1_000_000)  # type: ignore[arg-type]
    assert sim.state == before


def test_torque_limit_is_enforced() -> None:
    sim = Simulation(Model("yaw"), drive=LegDrive(torque_limit=0.2))
    assert sim.advance((5.0, -5.0), 1_000_000).effort == (0.2, -0.2)


@pytest.mark.parametrize("kwargs", [{"leg_mass": 0.0}, {"hip_offset": -1.0},
                                    {"yaw_damping": -0.1}, {"body_mass": math.nan}])
def test_bad_parameters_raise(kwargs: dict[str, float]) -> None:
    with pytest.raises(ParameterError):
        RobotParameters(**kwargs)


def test_unknown_model_lists_valid_ones() -> None:
    with pytest.raises(ParameterError, match="yaw, roll_yaw"):
        Model("rolling_pin")


def test_attitude_conventions() -> None:
    """R = Rz(yaw) Rx(roll): quaternion and body rates agree with the rotation matrix."""
    roll, yaw = 0.3, -1.1
    x, y, z, w = quaternion(roll, yaw)
    np.testing.assert_allclose(roll_yaw_from_quaternion((x, y, z, w)), (roll, yaw), atol=1e-15)
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    np.testing.assert_allclose(r, rotation(np.array([roll, yaw]), "roll_yaw"), atol=1e-15)
    # Positive roll lifts the left (+y) side.
    assert (r @ np.array([0, 1, 0]))[2] > 0
    # Body rates: omega_hat = R^T R_dot, by finite differences.
    rates, dt = (0.2, 0.5), 1e-7
    r1 = rotation(np.array([roll + rates[0] * dt, yaw + rates[1] * dt]), "roll_yaw")
    r0 = rotation(np.array([roll - rates[0] * dt, yaw - rates[1] * dt]), "roll_yaw")
    skew = r.T @ (r1 - r0) / (2 * dt)
    np.testing.assert_allclose(body_angular_velocity(roll, *rates),
                               (skew[2, 1], skew[0, 2], skew[1, 0]), atol=1e-7)
