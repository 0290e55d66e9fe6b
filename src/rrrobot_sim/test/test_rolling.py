"""Physics checks of the rolling model, each by a route independent of the code under test."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from rrrobot_sim.parameters import ParameterError, RobotParameters
from rrrobot_sim.rolling import (
    AssumptionError,
    ContactWatch,
    RollingModel,
    RollingParameters,
    body_angular_velocity,
    rotate_to_body,
)

RNG = np.random.default_rng(19650101)
DAMPED = RollingParameters(robot=RobotParameters(roll_damping=0.3, yaw_damping=0.1), pitch_damping=0.2)


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def random_state(rate: float = 2.0) -> tuple[float, ...]:
    q = RNG.uniform(-0.8, 0.8, 7)
    u = RNG.uniform(-rate, rate, 5)
    return (*q, *u)


@pytest.fixture(scope="module")
def multiplier() -> Callable[..., Any]:
    sp = pytest.importorskip("sympy")
    from rrrobot_sim.derive import rolling as d

    mf = d.multiplier_form()
    args = [*mf.coordinates, *mf.rates, *d.TORQUES, *d.PARAMETERS, *d.DAMPING]
    return sp.lambdify(args, [mf.mass_matrix, mf.bias, mf.generalized_force, mf.constraint,
                              mf.constraint_bias], cse=True)


def multiplier_solution(multiplier: Callable[..., Any], model: RollingModel, state: tuple[float, ...],
                        tau: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(q8_ddot, contact force in world axes) from Lagrange's equations with multipliers."""
    x_rate, y_rate = model.velocity(state)
    q8 = [state[0], state[1], model.parameters.radius, *state[2:7]]
    rates8 = [x_rate, y_rate, 0.0, *state[7:12]]
    mass, bias, force, constraint, constraint_bias = (
        np.array(m, dtype=float) for m in multiplier(*q8, *rates8, *tau, *model.parameters.generated))
    system = np.block([[mass, -constraint.T], [constraint, np.zeros((3, 3))]])
    rhs = np.concatenate([(force - bias).ravel(), -constraint_bias.ravel()])
    solution = np.linalg.solve(system, rhs)
    return solution[:8], solution[8:]


def test_embedded_and_multiplier_forms_agree(multiplier: Callable[..., Any]) -> None:
    """Kane's equations (the generated code) against Lagrange with multipliers, random states."""
    model = RollingModel(DAMPED, compiled=False)
    for _ in range(20):
        state = random_state()
        tau = tuple(RNG.uniform(-1, 1, 2))
        accelerations, contact = multiplier_solution(multiplier, model, state, tau)
        derivative = model.derivative(state, *tau)
        np.testing.assert_allclose(derivative[2:], accelerations[3:], rtol=1e-9, atol=1e-9)
        # The generated contact force (Newton on the whole robot) is the multiplier.
        world = rotation(*state[2:5]) @ np.array(model.observe(state, *tau).contact_force)
        np.testing.assert_allclose(world, contact, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(accelerations[2], 0.0, atol=1e-9)  # B stays at height R


def test_substituting_the_constraint_into_the_lagrangian_is_wrong(multiplier: Callable[..., Any]) -> None:
    """The trap: Euler-Lagrange on the constrained Lagrangian gives other accelerations."""
    sp = pytest.importorskip("sympy")
    from rrrobot_sim.derive import rolling as d

    eq = d.embedded()
    naive = sp.lambdify([*d.COORDINATES, *d.SPEEDS, *d.PARAMETERS],
                        [eq.mass_matrix, d.naive_bias(eq)], cse=True)
    model = RollingModel(compiled=False)
    differences = []
    for _ in range(5):
        state = random_state()
        mass, bias = (np.array(m, dtype=float) for m in naive(*state, *model.parameters.generated[:11]))
        wrong = np.linalg.solve(mass, -bias.ravel())
        right = multiplier_solution(multiplier, model, state, (0.0, 0.0))[0][3:]
        differences.append(np.max(np.abs(wrong - right)) / np.max(np.abs(right)))
    assert min(differences) > 1e-3


def test_compiled_kernel_matches_reference() -> None:
    """numba and the pure-Python reference: the same code, the same numbers over a run."""
    fast, slow = RollingModel(DAMPED), RollingModel(DAMPED, compiled=False)
    a = b = random_state()
    drive = (0.25, 10.0, 0.01, 0.01, 0.05)  # limit, no-load speed, friction: every branch runs
    for k in range(200):
        tau = (0.3 * math.sin(0.1 * k), -0.2 * math.cos(0.13 * k))
        a, *sums_a = fast.rk4_steps(a, *tau, 1e-3, 5, *drive)
        b, *sums_b = slow.rk4_steps(b, *tau, 1e-3, 5, *drive)
        np.testing.assert_allclose(sums_a, sums_b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("start", ["passive legs", "tilted", "spinning"])
def test_energy_conserved_without_torque_or_damping(start: str) -> None:
    model = RollingModel()
    state = {
        "passive legs": model.rest_state((0.3, 2.0)),
        "tilted": (0.0, 0.0, 0.6, -0.4, 0.2, 0.1, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0),
        "spinning": (0.0, 0.0, 0.2, 0.3, 0.0, 0.5, 1.0, 0.5, -0.3, 4.0, 1.0, -1.0),
    }[start]
    energy = sum(model.energy(state))
    scale = energy - sum(model.energy(model.rest_state((-math.pi / 2, -math.pi / 2))))
    drift = 0.0
    for _ in range(100):  # 10 s
        state = model.integrate(state, 0.0, 0.0, 1e-3, 100)
        drift = max(drift, abs(sum(model.energy(state)) - energy))
    assert drift < 1e-8 * scale
    assert max(abs(v) for v in state[7:]) > 0.1  # it did move


def test_damping_dissipates_at_the_body_axis_rates() -> None:
    """dE/dt = -sum c_i omega_i^2 with omega the body angular velocity (no torque)."""
    model = RollingModel(DAMPED, compiled=False)
    for _ in range(5):
        state = random_state()
        derivative = model.derivative(state, 0.0, 0.0)
        h = 1e-6

        rates = (*derivative[:2], *state[7:12], *derivative[2:])
        ahead, behind = (sum(model.energy(tuple(v + sign * h * r for v, r in zip(state, rates, strict=True))))
                         for sign in (1.0, -1.0))
        power = (ahead - behind) / (2 * h)
        omega = model.body_angular_velocity(state)
        expected = -(0.3 * omega[0] ** 2 + 0.2 * omega[1] ** 2 + 0.1 * omega[2] ** 2)
        assert power == pytest.approx(expected, rel=1e-6, abs=1e-9)


def test_constraint_residual_at_integration_precision() -> None:
    """|v_B - omega x (R e_z)| with v_B from the integrated x, y (fourth-order differences)."""
    model = RollingModel()
    state = (0.0, 0.0, 0.3, 0.1, 0.0, 0.5, 1.0, 0.5, -0.3, 2.0, 1.0, -1.0)
    h = 1e-3
    trajectory = [state]
    for _ in range(3000):
        trajectory.append(model.integrate(trajectory[-1], 0.05, -0.05, h, 1))
    xy = np.array([s[:2] for s in trajectory])
    residual = 0.0
    for k in range(2, len(trajectory) - 2, 7):
        v = (-xy[k + 2] + 8 * xy[k + 1] - 8 * xy[k - 1] + xy[k - 2]) / (12 * h)
        residual = max(residual, float(np.hypot(*(v - np.array(model.velocity(trajectory[k]))))))
    # RK4's and the differences' O(h^4) errors, against speeds of about 0.5 m/s.
    assert residual < 2e-6
    assert float(np.hypot(*xy[-1])) > 0.05  # it rolled


def test_pitch_held_at_zero_is_equation_5() -> None:
    """With pitch 0 the constraint is the unicycle of eq. (5) with nu = R roll_rate."""
    model = RollingModel(RollingParameters(hull_radius=0.25))
    for _ in range(10):
        s = list(random_state())
        s[3] = s[8] = 0.0
        nu = 0.25 * s[7]
        np.testing.assert_allclose(model.velocity(s), (nu * math.sin(s[4]), -nu * math.cos(s[4])),
                                   rtol=1e-14, atol=1e-15)


def holding_torques(model: RollingModel, state: tuple[float, ...]) -> tuple[float, float]:
    """Leg torques that give zero leg acceleration (the accelerations are affine in them)."""
    base = np.array(model.derivative(state, 0.0, 0.0)[5:])
    columns = [np.array(model.derivative(state, *t)[5:]) - base for t in ((1.0, 0.0), (0.0, 1.0))]
    tau = np.linalg.solve(np.column_stack(columns), -base)
    return float(tau[0]), float(tau[1])


@pytest.mark.parametrize("legs", [(0.0, math.pi / 2), (0.3, 2.0), (-1.0, 0.4)])
def test_static_equilibrium_pitch(legs: tuple[float, float]) -> None:
    model = RollingModel(compiled=False)
    state = model.rest_state(legs)
    tau = holding_torques(model, state)
    np.testing.assert_allclose(model.derivative(state, *tau), 0.0, atol=1e-12)
    # Off the equilibrium the body accelerates back towards it.
    tipped = list(state)
    tipped[3] += 0.01
    assert model.derivative(tipped, *tau)[3] < 0.0
    # The centre of mass is straight below B.
    c = rotation(0.0, state[3], 0.0) @ np.array(model.mass_moment(legs))
    assert abs(c[0]) < 1e-15 and c[2] < 0


def test_specific_force_reads_plus_g_at_rest_and_matches_the_motion() -> None:
    model = RollingModel(compiled=False)
    level = model.rest_state((math.pi / 2, math.pi / 2))
    assert abs(level[3]) < 1e-15
    tau = holding_torques(model, level)
    np.testing.assert_allclose(model.observe(level, *tau).specific_force, (0.0, 0.0, 9.81), atol=1e-12)
    # Moving: R^T (a_B + g e_z) with a_B from differences of B's velocity.
    state, h = random_state(), 1e-5
    derivative = model.derivative(state, 0.1, 0.2)
    rates = (*derivative[:2], *state[7:12], *derivative[2:])
    ahead, behind = (tuple(v + sign * h * r for v, r in zip(state, rates, strict=True)) for sign in (1, -1))
    acceleration = (np.array(model.velocity(ahead)) - np.array(model.velocity(behind))) / (2 * h)
    expected = rotate_to_body(*state[2:5], (acceleration[0], acceleration[1], 9.81))
    np.testing.assert_allclose(model.observe(state, 0.1, 0.2).specific_force, expected, rtol=1e-7, atol=1e-7)


def inertia_about_contact(model: RollingModel, axis: int) -> float:
    """I_C about the body x (axis 0) or y (axis 1) axis through the contact, rigid vertical legs."""
    p = model.parameters
    r = p.robot
    radius, depth = p.radius, p.hull_com_depth
    assert depth is not None and p.hull_inertia is not None
    masses = [(r.body_mass, (0.0, 0.0, 0.0)), (r.body_mass, (0.0, r.hip_offset, 0.0)),
              (r.body_mass, (0.0, -r.hip_offset, 0.0)), (r.leg_mass, (0.0, r.hip_offset, r.leg_length)),
              (r.leg_mass, (0.0, -r.hip_offset, r.leg_length)), (p.hull_mass, (0.0, 0.0, -depth))]
    other = 1 - axis  # the horizontal coordinate perpendicular to the axis
    total = sum(m * (pos[other] ** 2 + (pos[2] + radius) ** 2) for m, pos in masses)
    return total + p.hull_inertia[axis]


def test_small_oscillation_periods_of_roll_and_pitch() -> None:
    """T = 2 pi sqrt(I_C / (g (m_h d_h - 2 m_l l))) with the legs held rigid and vertical."""
    from scipy.integrate import solve_ivp

    from rrrobot_sim import _generated_rolling as gen

    model = RollingModel()
    p = model.parameters
    params = p.generated
    legs = (math.pi / 2, math.pi / 2)
    assert p.hull_com_depth is not None
    stiffness = p.gravity * (p.hull_mass * p.hull_com_depth - 2 * p.robot.leg_mass * p.robot.leg_length)

    def rigid_legs(_t: float, y: np.ndarray) -> np.ndarray:
        # The body rows of M u_dot = F with the leg speeds and accelerations held at zero.
        q = (0.0, 0.0, y[0], y[1], y[2], *legs)
        u = (y[3], y[4], y[5], 0.0, 0.0)
        mass = np.array(gen.rolling_mass_matrix(*q, params)).reshape(5, 5)[:3, :3]
        force = np.array(gen.rolling_forcing(*q, *u, 0.0, 0.0, params))[:3]
        return np.concatenate([y[3:], np.linalg.solve(mass, force)])

    for axis in (0, 1):
        y0 = np.zeros(6)
        y0[axis] = 1e-4
        solution = solve_ivp(rigid_legs, (0.0, 30.0), y0, rtol=1e-11, atol=1e-14, dense_output=True)
        t = np.linspace(0.0, 30.0, 300001)
        angle = solution.sol(t)[axis]
        crossings = t[1:][(angle[:-1] > 0) & (angle[1:] <= 0)]
        period = float(np.mean(np.diff(crossings)))
        expected = 2 * math.pi * math.sqrt(inertia_about_contact(model, axis) / stiffness)
        assert period == pytest.approx(expected, rel=1e-4)


def test_watch_stops_on_lift_off_tip_over_and_leg_in_the_floor() -> None:
    model = RollingModel()
    watch = ContactWatch(model)
    rest = model.rest_state((math.pi / 2, math.pi / 2))
    report = watch.check(0.0, rest, model.observe(rest, *holding_torques(model, rest)))
    total_weight = 9.81 * (3 * 3.0 + 2 * 0.2 + 1.0)
    assert report.normal_force == pytest.approx(total_weight)
    assert report.friction_ratio < 1e-12 and not report.friction_exceeded
    with pytest.raises(AssumptionError, match=r"lift-off at t = 1\.250 s"):
        lifting = model.rest_state((0.0, 0.0), pitch=0.0)
        watch.check(1.25, lifting, model.observe(lifting, -100.0, -100.0))
    tipped = (0.0, 0.0, 1.6, 0.0, 0.0, math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(AssumptionError, match=r"tip-over at t = 2\.000 s"):
        watch.check(2.0, tipped, model.observe(tipped, 0.0, 0.0))
    small = RollingModel(RollingParameters(robot=RobotParameters(leg_length=0.15), hull_radius=0.1,
                                           hull_com_depth=0.03))
    down = small.rest_state((-math.pi / 2, math.pi / 2), pitch=0.0)
    with pytest.raises(AssumptionError, match=r"leg 1 through the floor at t = 3\.000 s"):
        ContactWatch(small).check(3.0, down, small.observe(down, 0.0, 0.0))


def test_watch_flags_friction_need_once_per_episode() -> None:
    model = RollingModel(RollingParameters(friction_coefficient=0.01))
    watch = ContactWatch(model)
    state = model.rest_state((0.0, math.pi / 2), pitch=0.0)  # off equilibrium: it rocks
    observation = model.observe(state, 0.0, 0.0)
    assert watch.check(0.0, state, observation).friction_exceeded
    assert watch.check(0.005, state, observation).friction_exceeded
    assert watch.friction_warnings == 1 and watch.worst_friction_ratio > 0.01


def test_body_angular_velocity_matches_the_rotation() -> None:
    """omega_b from R^T R_dot by differences, against the closed form."""
    for _ in range(5):
        r, p, y, dr, dp, dy = RNG.uniform(-1, 1, 6)
        h = 1e-6
        ahead, behind = (rotation(r + k * dr, p + k * dp, y + k * dy) for k in (h, -h))
        rate = (ahead - behind) / (2 * h)
        spin = rotation(r, p, y).T @ rate
        np.testing.assert_allclose(body_angular_velocity(r, p, dr, dp, dy),
                                   (spin[2, 1], spin[0, 2], spin[1, 0]), atol=1e-8)


def test_quaternion_with_pitch_is_the_rotation() -> None:
    from rrrobot_msgs_py.conversions import quaternion, roll_yaw_from_quaternion

    for _ in range(5):
        roll, pitch, yaw = RNG.uniform(-1.2, 1.2, 3)
        x, y, z, w = quaternion(roll, yaw, pitch)
        matrix = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(matrix, rotation(roll, pitch, yaw), atol=1e-15)
        np.testing.assert_allclose(roll_yaw_from_quaternion((x, y, z, w)), (roll, yaw), atol=1e-14)


@pytest.mark.parametrize(("changes", "message"), [
    ({"hull_mass": 0.0}, "hull_mass must be > 0"),
    ({"hull_com_depth": 0.5}, "inside the hull"),
    ({"hull_inertia": (1.0, 1.0, 3.0)}, "triangle"),
    ({"friction_coefficient": -1.0}, "friction_coefficient must be > 0"),
    ({"gravity": math.nan}, "finite"),
])
def test_bad_parameters_are_refused(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        RollingParameters(**changes)


def test_defaults_are_design_md() -> None:
    p = RollingParameters(robot=RobotParameters(hip_offset=0.3))
    assert p.radius == 0.3
    assert p.hull_com_depth == pytest.approx(3 * 0.3 / 8)
    assert p.hull_inertia == pytest.approx((83 / 320 * 0.09, 83 / 320 * 0.09, 0.4 * 0.09))
