"""Sec. 2.2: brackets against flows, N(x) against the dynamics, Stokes against simulated loops."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
import sympy as sp

from rrrobot_sim.analysis import jets, shape_space, yaw_claims
from rrrobot_sim.analysis.filtration import accessibility, field_matrix, filtration_levels, lie_bracket
from rrrobot_sim.analysis.report import GENERIC_STATES, kinematic_brackets
from rrrobot_sim.analysis.systems import control_affine, evaluate, parameter_values
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.prescribed import integrate_prescribed_shape
from rrrobot_sim.simulation import Simulation

MODELS = ("yaw", pytest.param("roll_yaw", marks=pytest.mark.slow))
"""roll_yaw's symbolic build and lambdify take seconds: its cases are in the slow tier."""


def random_states(model: str, count: int, seed: int = 7) -> list[list[float]]:
    """States with angles and rates of order one (roll kept small, as the model is meant)."""
    rng = np.random.default_rng(seed)
    n = Model(model).dof
    states = rng.uniform(-1.5, 1.5, (count, 2 * n))
    if model == "roll_yaw":
        states[:, 0] *= 0.2
    return [list(s) for s in states]


# -- the AD core -------------------------------------------------------------------------------

def test_nested_duals_give_exact_second_derivatives() -> None:
    """d2/dx dy of sin(x) y^2 / (1 + x) by two levels of duals, against the closed form."""
    x, y = 0.7, -1.3

    def func(a: jets.Scalar, c: jets.Scalar) -> jets.Scalar:
        return jets.sin(a) * c * c / (1.0 + a)

    inner = func(jets.Dual(x, 1.0, 1), jets.Dual(jets.Dual(y, 0.0, 1), 1.0, 2))
    mixed = jets.tangent_at(jets.tangent_at(inner, 2), 1)
    expected = 2 * y * (math.cos(x) * (1 + x) - math.sin(x)) / (1 + x) ** 2
    assert mixed == pytest.approx(expected, rel=1e-14)


@pytest.mark.slow
def test_embedded_path_brackets_equal_symbolic_brackets() -> None:
    """[g_i, f] through the dual-number solve of M equals the SymPy bracket of the explicit M^-1."""
    symbolic = yaw_claims.symbolic_yaw()
    system = control_affine("yaw")
    values = parameter_values(RobotParameters())
    for leg in range(2):
        exact = symbolic.bracket(symbolic.inputs[leg], symbolic.drift).subs(values)
        exact_function = sp.lambdify(symbolic.state, list(exact), "math")
        numeric = lie_bracket(system.inputs[leg], system.drift)
        for x in random_states("yaw", 5):
            np.testing.assert_allclose(evaluate(numeric, x), exact_function(*x), rtol=1e-11, atol=1e-11)


# -- brackets against the simulator's own flows ------------------------------------------------

UNLIMITED_DRIVE = (1e9, 1e12, 0.0, 0.0, 1.0)
"""rk4_steps' motor arguments (torque limit, no-load speed, damping, Coulomb friction, its
smoothing) for a drive that delivers the torque as commanded: the pure flow of f + g tau."""


def flow(model: Model, x: Sequence[float], torques: tuple[float, float], duration: float) -> list[float]:
    """x after ``duration`` (negative: backwards) of x_dot = f + g1 tau1 + g2 tau2, by the
    simulator's RK4 in 20 substeps (its error, ~(h/20)^4 h, is far below the h^3 terms tested)."""
    state, _, _ = model.rk4_steps(list(x), torques[0], torques[1], duration / 20, 20, *UNLIMITED_DRIVE)
    return list(state)


def commutator(model: Model, x: Sequence[float], first: tuple[float, float],
               second: tuple[float, float], h: float) -> list[float]:
    """exp(-h Y) exp(-h X) exp(h Y) exp(h X) (x), X and Y the fields of torques first, second."""
    x = flow(model, x, first, h)
    x = flow(model, x, second, h)
    x = flow(model, x, first, -h)
    return flow(model, x, second, -h)


@pytest.mark.parametrize("model_name", MODELS)
def test_first_degree_brackets_match_flow_commutators(model_name: str) -> None:
    """(commutator - x) / h^2 -> [X, Y], with an error that halves with h (O(h^3) remainder).

    The simulator integrates f + g tau, so the pairs (f, f + g1), (f, f + g2), (f + g1, f + g2)
    give [f, g1], [f, g2] and [f, g2] + [g1, f] + [g1, g2].
    """
    model = Model(model_name)
    system = control_affine(model_name)
    f, (g1, g2) = system.drift, system.inputs
    cases = {((0.0, 0.0), (1.0, 0.0)): lie_bracket(f, g1),
             ((0.0, 0.0), (0.0, 1.0)): lie_bracket(f, g2)}
    for x in random_states(model_name, 3):
        combined = (evaluate(lie_bracket(f, g2), x) + evaluate(lie_bracket(g1, f), x)
                    + evaluate(lie_bracket(g1, g2), x))
        expected_by_pair = {pair: evaluate(b, x) for pair, b in cases.items()}
        expected_by_pair[((1.0, 0.0), (0.0, 1.0))] = combined
        for (first, second), expected in expected_by_pair.items():
            errors = []
            for h in (2e-3, 1e-3):
                estimate = (np.array(commutator(model, x, first, second, h)) - x) / h**2
                errors.append(np.linalg.norm(estimate - expected))
            assert errors[0] < 0.05 * np.linalg.norm(expected)
            assert 0.4 < errors[1] / errors[0] < 0.6, errors


@pytest.mark.parametrize("model_name", MODELS)
def test_second_degree_bracket_matches_nested_flow_commutator(model_name: str) -> None:
    """[f, [g1, f]] against the commutator of exp(h f) with the commutator flow of (f + g1, f):
    x + h^3 [f, [g1, f]] + O(h^4)."""
    model = Model(model_name)
    system = control_affine(model_name)
    f, g1 = system.drift, system.inputs[0]
    target = lie_bracket(f, lie_bracket(g1, f))
    drive, free = (1.0, 0.0), (0.0, 0.0)

    def inner(x: Sequence[float], h: float, inverse: bool) -> list[float]:
        # exp(-hY) exp(-hX) exp(hY) exp(hX) for X = f + g1, Y = f, and its inverse.
        steps = [(drive, h), (free, h), (drive, -h), (free, -h)]
        for torques, duration in (reversed([(t, -d) for t, d in steps]) if inverse else steps):
            x = flow(model, x, torques, duration)
        return list(x)

    for x in random_states(model_name, 2, seed=11):
        expected = evaluate(target, x)
        errors = []
        for h in (2e-3, 1e-3):
            y = flow(model, x, free, h)
            y = inner(y, h, inverse=False)
            y = flow(model, y, free, -h)
            y = inner(y, h, inverse=True)
            errors.append(np.linalg.norm((np.array(y) - x) / h**3 - expected))
        # The O(h) remainder's constant is large at some states (0.19 of the bracket at h = 2e-3);
        # that it halves with h is what shows the limit is the bracket.
        assert errors[1] < 0.15 * np.linalg.norm(expected)
        assert 0.4 < errors[1] / errors[0] < 0.6, errors


# -- N(x), the normal to G2 --------------------------------------------------------------------

def test_derived_normal_annihilates_g2_and_g3_and_the_printed_one_does_not() -> None:
    system = control_affine("yaw")
    levels = filtration_levels(system, 3)
    derived, printed = yaw_claims.numeric_normal(), yaw_claims.numeric_normal(printed=True)
    worst_printed = 0.0
    for x in random_states("yaw", 10):
        for fields in (levels[0] + levels[1], levels[2]):
            columns = field_matrix(fields, x)
            keep = np.linalg.norm(columns, axis=0) > 0
            columns = columns[:, keep] / np.linalg.norm(columns[:, keep], axis=0)
            n = derived(x)
            assert np.max(np.abs(n @ columns)) < 1e-12 * np.linalg.norm(n)
            p = printed(x)
            worst_printed = max(worst_printed, float(np.max(np.abs(p @ columns)) / np.linalg.norm(p)))
    assert worst_printed > 1e-2  # eq. (3)'s phi_rate terms are a typo that breaks orthogonality


def test_normal_times_state_rate_is_zero_along_simulated_runs_with_torques() -> None:
    """N(x) . x_dot = 0 with x_dot from the simulator's generated code (not the analysis's)."""
    model = Model("yaw")
    sim = Simulation(model, initial_legs=(0.3, -0.2))
    normal = yaw_claims.numeric_normal()
    momentum = []
    for k in range(400):
        t = k * 0.005
        torques = (0.02 * math.sin(3 * t) + 0.01, -0.015 * math.cos(5 * t))
        state = sim.advance(torques, 5_000_000)
        x = [*state.q, *state.qd]
        rate = np.array([*state.qd, *model.acceleration(state.q, state.qd, *state.effort)])
        n = normal(x)
        assert abs(n @ rate) < 1e-12 * np.linalg.norm(n) * np.linalg.norm(rate)
        momentum.append(float(control_affine("yaw").conserved[0].value(x)))
    assert np.linalg.norm(sim.state.leg_rates) > 0.1  # the run did move the legs
    assert np.ptp(momentum) < 1e-12


@pytest.mark.slow
def test_symbolic_identities_and_the_printed_normal_entry_by_entry() -> None:
    checks = yaw_claims.symbolic_checks()
    assert checks.inputs_commute and checks.normal_annihilates_generators
    rows = yaw_claims.compare_normals(yaw_claims.symbolic_yaw().normal(), yaw_claims.paper_normal())
    assert [r.agrees for r in rows] == [True, False, False, True, True, True]
    _yaw, phi1, phi2, _w, phi1_rate, phi2_rate = yaw_claims.symbolic_yaw().state
    # Only the leg-rate terms of entries 2 and 3 differ: phi_rate cos(phi) derived, -+phi_rate
    # sin(2 phi) printed.
    assert sp.simplify(rows[1].difference - phi1_rate * (sp.cos(phi1) + sp.sin(2 * phi1))) == 0
    assert sp.simplify(rows[2].difference + phi2_rate * (sp.cos(phi2) + sp.sin(2 * phi2))) == 0
    horizontal = yaw_claims.at_legs_horizontal_and_rest(yaw_claims.symbolic_yaw().normal())
    printed = yaw_claims.paper_normal_legs_horizontal_at_rest()
    from rrrobot_sim.derive.fixed_base import l

    assert list(horizontal[:3]) + list(horizontal[4:]) == [0] * 5
    assert sp.simplify(horizontal[3] * l - printed[3]) == 0  # the display drops an l


# -- ranks -------------------------------------------------------------------------------------

def ranks(model: str, x: Sequence[float], depth: int) -> list[int]:
    return [r.rank for r in accessibility(control_affine(model), x, depth).ranks]


def yaw_state_with_momentum(legs: tuple[float, float], leg_rates: tuple[float, float],
                            momentum: float) -> list[float]:
    inertia = Model("yaw").mass_matrix([0.0, *legs])[0, 0]
    x = [0.0, *legs, 0.0, *leg_rates]
    x[3] = yaw_claims.yaw_rate_at_zero_momentum(x) + momentum / inertia
    return x


def test_yaw_rank_claims() -> None:
    for x in random_states("yaw", 5):
        assert ranks("yaw", x, 3) == [3, 5]  # saturates at G2 (p_yaw != 0 at random states)
    system = control_affine("yaw")
    at_rest = accessibility(system, system.rest_state([0.0, 0.7, -0.4]), 4)
    assert [r.rank for r in at_rest.ranks] == [2, 4, 4, 5]
    assert at_rest.first_level_spanning(system.state_names.index("yaw")) == 4  # net yaw from rest
    # Zero yaw momentum (every motion from rest): G2 has rank 4 even while the legs move.
    assert ranks("yaw", yaw_state_with_momentum((0.7, -0.4), (0.9, -1.3), 0.0), 3) == [3, 4, 5]
    assert ranks("yaw", yaw_state_with_momentum((0.7, -0.4), (0.9, -1.3), 1e-3), 2) == [3, 5]
    # Legs horizontal at rest: the curvature vanishes to second order there, and the yaw
    # direction first appears in G8.
    rest = system.rest_state()
    level4, level6, level8 = (field_matrix([b], rest)[:, 0] for b in kinematic_brackets(system))
    assert np.allclose(level4, 0.0) and abs(level6[0]) < 1e-9 * np.linalg.norm(level6)
    assert abs(level8[0]) > 0.99 * np.linalg.norm(level8)


@pytest.mark.slow
def test_roll_yaw_accessibility_and_what_stays_out_of_reach() -> None:
    system = control_affine("roll_yaw")
    for x in random_states("roll_yaw", 3):
        result = accessibility(system, x, 4)
        assert [r.rank for r in result.ranks] == [3, 5, 7] and result.saturation == 3
        gradient = np.array(system.conserved[0].gradient(x), dtype=float)
        gradient /= np.linalg.norm(gradient)
        assert abs(abs(float(result.unreachable[0] @ gradient)) - 1.0) < 1e-10
    assert ranks("roll_yaw", system.rest_state([0.0, 0.0, 0.7, -0.4]), 4) == [2, 4, 5, 7]


@pytest.mark.slow
def test_rolling_reaches_every_direction_and_translates_at_depth_4() -> None:
    """Generic state: full rank 12 at G4, x and y each in the span there; at rest with the legs
    horizontal, G4 lacks only x - R pitch (x by rolling alone keeps it: the planar no-slip law)."""
    system = control_affine("rolling")
    x = list(GENERIC_STATES["rolling"])
    result = accessibility(system, x, 4)
    assert [r.rank for r in result.ranks] == [3, 5, 10, 12] and result.saturation == 4
    assert result.first_level_spanning(0) == 4 and result.first_level_spanning(1) == 4
    at_rest = accessibility(system, system.rest_state(), 4)
    assert [r.rank for r in at_rest.ranks] == [2, 4, 7, 11]
    assert at_rest.first_level_spanning(1) == 4 and at_rest.first_level_spanning(0) is None
    normal = at_rest.unreachable[0]
    radius = RobotParameters().hip_offset  # the hull radius defaults to b
    expected = np.zeros(system.dimension)
    expected[0], expected[3] = 1.0, -radius
    assert abs(abs(normal @ expected) / np.linalg.norm(expected) - 1.0) < 1e-6


@pytest.mark.parametrize("model_name", MODELS)
def test_yaw_damping_moves_the_conserved_quantity_not_the_rank(model_name: str) -> None:
    """With yaw damping c, p_yaw decays but p_yaw + c yaw stays: still one direction out of reach."""
    system = control_affine(model_name, RobotParameters(roll_damping=0.5, yaw_damping=0.5))
    x = random_states(model_name, 1, seed=3)[0]
    result = accessibility(system, x, 4)
    assert result.saturation is not None and result.ranks[-1].rank == system.dimension - 1
    gradient = np.array(system.conserved[0].gradient(x), dtype=float)
    assert abs(gradient[system.state_names.index("yaw")]) == pytest.approx(0.5)
    gradient /= np.linalg.norm(gradient)
    assert abs(abs(float(result.unreachable[0] @ gradient)) - 1.0) < 1e-10


# -- shape space -------------------------------------------------------------------------------

@pytest.mark.parametrize("low, high", [((0.0, 0.0), (math.pi / 2, math.pi / 2)),
                                       ((0.3, -0.5), (0.5, 1.2)), ((-2.0, 1.0), (-1.9, 1.1))])
def test_stokes_curvature_integral_equals_simulated_net_yaw(low: tuple[float, float],
                                                            high: tuple[float, float]) -> None:
    """Yaw model: exact at every amplitude (p_yaw stays zero and the connection is abelian), so
    the only tolerance is the integrators' (quadrature and DOP853 at rtol 1e-11)."""
    conn = shape_space.connection("yaw")
    legs, duration, kinks = shape_space.polygon_loop(shape_space.square(low[0], high[0], low[1], high[1]))
    run = integrate_prescribed_shape(Model("yaw"), legs, duration, samples=3, breakpoints=kinks)
    np.testing.assert_allclose(shape_space.curvature_integral(conn, low, high)[0], run.body[-1, 0],
                               rtol=1e-7, atol=1e-12)


@pytest.mark.slow
def test_roll_yaw_connection_is_right_for_one_move() -> None:
    """A single leg move: net (roll, yaw) = integral of A along it, to first order in its size
    (the rest, 1e-3 relative here, is p_roll's drift, which over a loop does not cancel)."""
    conn = shape_space.connection("roll_yaw")
    legs, duration, _ = shape_space.polygon_loop([(0.3, 0.4), (0.5, 0.4)])
    run = integrate_prescribed_shape(Model("roll_yaw"), legs, duration / 2, samples=3)
    nodes, weights = np.polynomial.legendre.leggauss(20)
    phi = 0.4 + 0.1 * nodes
    predicted = sum(w * conn.connection(p, 0.4)[:, 0] for p, w in zip(phi, weights, strict=True)) * 0.1
    np.testing.assert_allclose(run.body[-1], predicted, rtol=2e-3)


@pytest.mark.slow
def test_roll_yaw_net_roll_depends_on_timing_not_only_on_the_path() -> None:
    """No connection can give roll_yaw's net roll: the same square with quintic instead of cubic
    moves ends at another roll (p_roll is not conserved), while the yaw model's net yaw is the same."""
    def first_body_coordinate(model: str, profile: shape_space.Profile) -> float:
        legs, duration, kinks = shape_space.polygon_loop(shape_space.square(0.0, math.pi / 2),
                                                         profile=profile)
        run = integrate_prescribed_shape(Model(model), legs, duration, samples=3, breakpoints=kinks)
        return float(run.body[-1, 0])

    cubic = first_body_coordinate("roll_yaw", shape_space.cubic_profile)
    quintic = first_body_coordinate("roll_yaw", shape_space.quintic_profile)
    assert abs(quintic - cubic) > 0.2 * abs(cubic)  # 0.218 vs 0.308 mrad
    assert first_body_coordinate("yaw", shape_space.cubic_profile) == pytest.approx(
        first_body_coordinate("yaw", shape_space.quintic_profile), rel=1e-8)


@pytest.mark.slow
def test_best_loops() -> None:
    """The best square is [0, 1.91]^2 (the docs' line-integral optimum of 0 <-> a squares),
    and the free-form optimum, the triangle phi1 + phi2 < pi in the first quadrant, beats it."""
    conn = shape_space.connection("yaw")
    square = shape_space.best_square(conn, 0)
    assert square.low is not None and square.high is not None
    assert abs(square.net) == pytest.approx(2.857e-4, rel=2e-3)
    assert abs(square.high[0] - square.low[0] - 1.91) < 0.05
    free, _ = shape_space.best_free_loop(conn, 0)
    triangle = shape_space.polygon_loop([(0.0, 0.0), (math.pi, 0.0), (0.0, math.pi)])
    run = integrate_prescribed_shape(Model("yaw"), triangle[0], triangle[1], samples=3,
                                     breakpoints=triangle[2])
    assert abs(free.net) == pytest.approx(abs(run.body[-1, 0]), rel=1e-2)
    assert abs(free.net) > 1.1 * abs(square.net)
