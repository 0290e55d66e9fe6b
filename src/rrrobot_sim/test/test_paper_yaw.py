"""Sec. 2.3: with zero yaw momentum, net yaw is a line integral over the loop in shape space."""

from __future__ import annotations

import math

import numpy as np

from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import make_gait
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.prescribed import integrate_prescribed_shape
from rrrobot_sim.simulation import Simulation


def segment(p: RobotParameters, moving_leg: int, start: float, end: float, fixed: float) -> float:
    """Yaw change while one leg moves start -> end and the other rests at ``fixed``.

    From p_yaw = M11 yaw_rate + m_l b l (sin phi1 phi1_rate - sin phi2 phi2_rate) = 0 with
    M11 = 2 b^2 (m_m + m_l) + m_l l^2 (cos^2 phi1 + cos^2 phi2), integrated in closed form:
    int sin(phi) / (A + k cos^2 phi) dphi = -arctan(cos(phi) sqrt(k/A)) / sqrt(A k).
    """
    k = p.leg_mass * p.leg_length**2
    a = 2 * p.hip_offset**2 * (p.body_mass + p.leg_mass) + k * math.cos(fixed) ** 2
    r = math.sqrt(k / a)
    integral = -(math.atan(math.cos(end) * r) - math.atan(math.cos(start) * r)) / math.sqrt(a * k)
    sign = -1.0 if moving_leg == 1 else 1.0
    return sign * p.leg_mass * p.hip_offset * p.leg_length * integral


def bracket_line_integral(p: RobotParameters, low: float, high: float) -> float:
    """Net yaw of one square cycle, leg 1 first (Table 2)."""
    return (segment(p, 1, low, high, low) + segment(p, 2, low, high, high)
            + segment(p, 1, high, low, high) + segment(p, 2, high, low, low))


def legs_of(gait_name: str, cycles: int):  # type: ignore[no-untyped-def]
    gait = make_gait(gait_name, cycles=cycles)

    def legs(t: float):  # type: ignore[no-untyped-def]
        r = gait.reference(t)
        return r.position, r.velocity, r.acceleration

    return gait, legs


def test_yaw_bracket_net_yaw_equals_line_integral() -> None:
    model = Model("yaw")
    gait, legs = legs_of("yaw_bracket", 2)
    run = integrate_prescribed_shape(model, legs, gait.duration or 0.0, samples=9,
                                     breakpoints=tuple(float(k) for k in range(1, 8)))
    expected = 2 * bracket_line_integral(model.parameters, 0.0, math.pi / 2)
    assert abs(expected) > 1e-4
    np.testing.assert_allclose(run.body[-1, 0], expected, rtol=1e-6)
    # Rest to rest: the body stops when the legs stop (momentum zero, legs at rest).
    assert abs(run.body_rate[-1, 0]) < 1e-12


def test_line_integral_independent_of_timing() -> None:
    """Slower or faster moves trace the same shape loop, so give the same net yaw."""
    from rrrobot_gaits.gaits import SquareGait

    model = Model("yaw")
    expected = bracket_line_integral(model.parameters, 0.0, math.pi / 2)
    for move_time in (0.4, 2.5):
        gait = SquareGait("yaw_bracket", 0.0, math.pi / 2, 1, move_time=move_time, cycles=1)

        def legs(t: float, gait: SquareGait = gait):  # type: ignore[no-untyped-def]
            r = gait.reference(t)
            return r.position, r.velocity, r.acceleration

        run = integrate_prescribed_shape(model, legs, gait.period, samples=3,
                                         breakpoints=tuple(move_time * k for k in range(1, 4)))
        np.testing.assert_allclose(run.body[-1, 0], expected, rtol=1e-6)


def test_pd_closed_loop_is_close_to_perfect_tracking() -> None:
    """The default PD tracks well enough that the net yaw is within 0.5 % of the ideal."""
    model = Model("yaw")
    sim = Simulation(model)
    controller = GaitController("yaw_bracket", cycles=3)
    state = sim.state
    while state.time < 13.0:
        torques, _ = controller.command(state.time, state.legs, state.leg_rates)
        state = sim.advance(torques, 5_000_000)
    expected = 3 * bracket_line_integral(model.parameters, 0.0, math.pi / 2)
    np.testing.assert_allclose(state.yaw, expected, rtol=5e-3)


def test_leg2_first_reverses_the_yaw() -> None:
    """Table 2's remark: moving leg 2 before leg 1 reverses the net yaw. Both orders are
    simulated (legs on the reference, and with the PD in the loop) and compared with the
    closed-form line integral."""
    from rrrobot_gaits.gaits import SquareGait

    model = Model("yaw")
    expected = bracket_line_integral(model.parameters, 0.0, math.pi / 2)
    nets = {}
    for first in (1, 2):
        gait = SquareGait(f"bracket_leg{first}", 0.0, math.pi / 2, first, cycles=1)

        def legs(t: float, gait: SquareGait = gait):  # type: ignore[no-untyped-def]
            r = gait.reference(t)
            return r.position, r.velocity, r.acceleration

        run = integrate_prescribed_shape(model, legs, gait.period, samples=3, breakpoints=(1.0, 2.0, 3.0))
        nets[first] = run.body[-1, 0]
    np.testing.assert_allclose(nets[1], expected, rtol=1e-6)
    np.testing.assert_allclose(nets[2], -expected, rtol=1e-6)
    sim = Simulation(model)
    controller = GaitController("yaw_bracket")
    controller.select("gait1_prime", 0.0, (0.0, 0.0), cycles=2)  # leg 2 first
    state = sim.state
    while state.time < 8.5:
        torques, _ = controller.command(state.time, state.legs, state.leg_rates)
        state = sim.advance(torques, 5_000_000)
    gait1 = 2 * bracket_line_integral(model.parameters, 0.0, math.pi / 4)
    np.testing.assert_allclose(state.yaw, -gait1, rtol=5e-3)
