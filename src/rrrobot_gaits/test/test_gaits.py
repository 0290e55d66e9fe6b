"""Gait references, the PD law and the gait controller's hand-overs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import (
    HALF_PI,
    QUARTER_PI,
    Gait,
    Gait3Settings,
    GaitError,
    LegReference,
    SinusoidGait,
    SquareGait,
    make_gait,
    translate_gait,
)
from rrrobot_gaits.pd import PDController, PDGains
from rrrobot_msgs_py.names import GAIT_NAMES

FINITE_GAITS = ["yaw_bracket", "gait1", "gait1_prime", "gait2", "gait2_prime", "gait3", "translate"]


NON_DEFAULT = {
    # Shapes other than the paper's: other amplitude, frequency, phases, offsets, ramp, timing.
    "gait3_retuned": lambda cycles: SinusoidGait(amplitude=0.6, frequency=3.1, phase=(0.4, -1.0),
                                                 offset=(0.2, 1.3), ramp_time=0.7, cycles=cycles),
    "square_fast_leg2_first": lambda cycles: SquareGait("square", 0.3, -0.9, first_leg=2,
                                                        move_time=0.6, cycles=cycles),
}
GAIT_CASES = [*FINITE_GAITS, *NON_DEFAULT]


def build(name: str, cycles: int) -> Gait:
    return NON_DEFAULT[name](cycles) if name in NON_DEFAULT else make_gait(name, cycles=cycles)


@pytest.mark.parametrize("name", GAIT_CASES)
def test_derivatives_are_consistent(name: str) -> None:
    """velocity = d position/dt and acceleration = d velocity/dt (central differences).

    Cubic moves have an acceleration step at each end, worth ~h x step in the velocity
    difference quotient; hence 1e-5 there, and acceleration only checked away from steps.
    """
    gait = build(name, 1)
    h = 1e-6
    for t in np.linspace(0.013, (gait.duration or 4.0) - 0.013, 97):
        lo, mid, hi = gait.reference(t - h), gait.reference(t), gait.reference(t + h)
        for leg in (0, 1):
            np.testing.assert_allclose((hi.position[leg] - lo.position[leg]) / (2 * h),
                                       mid.velocity[leg], atol=1e-5)
            if abs(hi.acceleration[leg] - lo.acceleration[leg]) < 1.0:  # skip cubic kinks
                np.testing.assert_allclose((hi.velocity[leg] - lo.velocity[leg]) / (2 * h),
                                           mid.acceleration[leg], atol=1e-5)


@pytest.mark.parametrize("name", GAIT_CASES)
def test_gaits_start_and_end_at_rest_at_start_pose(name: str) -> None:
    gait = build(name, 2)
    duration = gait.duration
    assert duration is not None
    for t in (0.0, duration, duration + 3.0):
        ref = gait.reference(t)
        np.testing.assert_allclose(ref.position, gait.start_pose, atol=1e-12)
        np.testing.assert_allclose(ref.velocity, 0.0, atol=1e-12)
    # and there is no jump anywhere
    times = np.arange(0.0, duration + 0.5, 1e-3)
    positions = np.array([gait.reference(t).position for t in times])
    assert np.abs(np.diff(positions, axis=0)).max() < 5e-3


def test_square_gait_timing_table2() -> None:
    """Table 2: each leg moves for 1 s while the other dwells, leg 1 first."""
    gait = make_gait("yaw_bracket")
    expect = {0.5: (QUARTER_PI, 0.0), 1.0: (HALF_PI, 0.0), 1.5: (HALF_PI, QUARTER_PI),
              2.0: (HALF_PI, HALF_PI), 2.5: (QUARTER_PI, HALF_PI), 3.0: (0.0, HALF_PI),
              3.5: (0.0, QUARTER_PI), 4.0: (0.0, 0.0)}
    for t, pose in expect.items():
        np.testing.assert_allclose(gait.reference(t).position, pose, atol=1e-12)
    # Peak rate of a cubic move is 1.5 x the mean rate.
    np.testing.assert_allclose(gait.reference(0.5).velocity[0], 1.5 * HALF_PI, rtol=1e-12)


def test_named_square_gaits() -> None:
    assert make_gait("gait1").reference(1.0).position == pytest.approx((QUARTER_PI, 0.0))
    assert make_gait("gait1_prime").reference(1.0).position == pytest.approx((0.0, QUARTER_PI))
    assert make_gait("gait2").start_pose == (HALF_PI, HALF_PI)
    assert make_gait("gait2").reference(1.0).position == pytest.approx((math.pi, HALF_PI))
    assert make_gait("gait2_prime").start_pose == (math.pi, math.pi)
    assert make_gait("gait2_prime").reference(1.0).position == pytest.approx((HALF_PI, math.pi))


def test_gait3_table3() -> None:
    gait = make_gait("gait3")
    assert isinstance(gait, SinusoidGait)
    assert gait.start_pose == (0.0, HALF_PI)
    t = 7.3  # past the 1 s envelope
    ref = gait.reference(t)
    np.testing.assert_allclose(ref.position, (math.pi / 8 * math.sin(5 * t),
                                              HALF_PI + math.pi / 8 * math.sin(5 * t + HALF_PI)))
    assert gait.reference(0.0).velocity == (0.0, 0.0)
    custom = make_gait("gait3", gait3=Gait3Settings(amplitude=0.2, frequency=2.0))
    assert custom.reference(10.0).position[0] == pytest.approx(0.2 * math.sin(20.0))


@pytest.mark.parametrize(("cycles", "ramp_time", "frequency"),
                         [(1, 2.0, 5.0), (1, 10.0, 5.0), (2, 0.3, 2.0), (3, 5.0, 20.0), (1, 1.0, 5.0)])
def test_gait3_envelope_is_smooth_for_any_ramp_and_cycles(cycles: int, ramp_time: float,
                                                          frequency: float) -> None:
    """`--cycles 1 -p ramp_time:=2` jumped 0.106 rad where the unfinished ramp up met the ramp
    down. Position, rate and acceleration are continuous (the analytic derivatives match
    central differences everywhere, the end of the last cycle included), and the run starts
    and ends at rest at the start pose."""
    gait = make_gait("gait3", cycles=cycles, gait3=Gait3Settings(
        amplitude=0.3, frequency=frequency, phase=(0.4, -1.0), offset=(0.2, 1.2), ramp_time=ramp_time))
    assert isinstance(gait, SinusoidGait)
    end = cycles * gait.period
    assert gait.duration == pytest.approx(end + ramp_time)
    h = 1e-6
    times = np.concatenate([np.linspace(h, gait.duration + 0.5, 1501), [end - 2 * h, end, end + 2 * h]])
    for t in times:
        e, de, dde = gait.envelope(t)
        lo, hi = gait.envelope(t - h), gait.envelope(t + h)
        assert (hi[0] - lo[0]) / (2 * h) == pytest.approx(de, abs=1e-4)
        assert (hi[1] - lo[1]) / (2 * h) == pytest.approx(dde, abs=1e-3 / ramp_time**2)
        assert 0.0 <= e <= 1.0
        ref, before, after = gait.reference(t), gait.reference(t - h), gait.reference(t + h)
        for leg in (0, 1):
            assert (after.position[leg] - before.position[leg]) / (2 * h) == pytest.approx(
                ref.velocity[leg], abs=1e-4)
            assert (after.velocity[leg] - before.velocity[leg]) / (2 * h) == pytest.approx(
                ref.acceleration[leg], abs=2e-3)
    for t in (0.0, gait.duration, gait.duration + 1.0):
        ref = gait.reference(t)
        assert ref.position == pytest.approx(gait.start_pose, abs=1e-12)
        assert ref.velocity == pytest.approx((0.0, 0.0), abs=1e-12)
        assert ref.acceleration == pytest.approx((0.0, 0.0), abs=1e-12)


def test_translate_follows_table1_pairs() -> None:
    gait = translate_gait(cycles=1)
    assert gait.start_pose == (0.0, 0.0)
    assert gait.period == pytest.approx(4 * 2 * 2 * 4.0)  # phases x rounds x cycles x 4 s


def test_unknown_gait_lists_valid_names() -> None:
    with pytest.raises(GaitError) as info:
        make_gait("moonwalk")
    for name in GAIT_NAMES:
        assert name in str(info.value)


@pytest.mark.parametrize("bad", [-1, 1.5])
def test_bad_cycles_rejected(bad: float) -> None:
    with pytest.raises(GaitError):
        make_gait("gait1", cycles=bad)  # type: ignore[arg-type]


def test_pd_law_and_limit() -> None:
    pd = PDController(PDGains(kp=2.0, kd=0.1, torque_limit=0.3, feedforward_inertia=0.002))
    ref = LegReference((1.0, 0.0), (0.5, 0.0), (10.0, 0.0))
    tau = pd.compute(ref, (0.9, 0.0), (0.4, 0.0))
    assert tau[0] == pytest.approx(2.0 * 0.1 + 0.1 * 0.1 + 0.002 * 10.0)
    assert pd.compute(LegReference((10.0, -10.0)), (0.0, 0.0), (0.0, 0.0)) == (0.3, -0.3)
    with pytest.raises(GaitError):
        PDGains(kp=-1.0)
    with pytest.raises(GaitError):
        PDGains(kd=math.nan)


def test_controller_joins_smoothly_from_current_pose() -> None:
    controller = GaitController("gait2")
    _, ref = controller.command(0.0, (0.0, 0.0), (0.0, 0.0))
    assert ref.position == (0.0, 0.0)  # starts where the legs are
    assert controller.gait_time(0.0) < 0.0  # joining move first
    join = -controller.gait_time(0.0)
    np.testing.assert_allclose(controller.reference(join).position, (HALF_PI, HALF_PI), atol=1e-12)
    # Switching mid-gait starts from the given pose, not from the old reference.
    controller.select("gait1", 10.0, (1.0, 2.0))
    assert controller.reference(10.0).position == pytest.approx((1.0, 2.0))
    assert controller.gait_name == "gait1"


def test_manual_targets() -> None:
    controller = GaitController("manual")
    controller.command(0.0, (0.2, 0.3), (0.0, 0.0))
    assert controller.reference(5.0).position == (0.2, 0.3)
    controller.set_leg_targets((1.0, -1.0), 5.0)
    assert controller.reference(5.0).position == pytest.approx((0.2, 0.3))
    assert controller.reference(20.0).position == pytest.approx((1.0, -1.0))
    with pytest.raises(GaitError):
        controller.set_leg_targets((math.nan, 0.0), 6.0)
    controller.select("hold", 21.0, (1.0, -1.0))
    with pytest.raises(GaitError):
        controller.set_leg_targets((0.0, 0.0), 22.0)


def test_finished_after_cycles() -> None:
    controller = GaitController("gait1", cycles=2)
    controller.command(0.0, (0.0, 0.0), (0.0, 0.0))
    assert not controller.finished(7.9)
    assert controller.finished(8.0)


def test_requesting_the_running_gait_changes_nothing() -> None:
    """A latched `gait` sample reaches both of the node's readers, and the `gait` parameter
    follows the topic: the second hearing must not restart the gait from the measured pose."""
    controller = GaitController("gait1", cycles=2)
    controller.command(0.0, (0.0, 0.0), (0.0, 0.0))
    assert controller.request("gait2", 1.0, (0.1, 0.0))
    reference = controller.reference(1.5)
    assert not controller.request("gait2", 1.001, (0.2, 0.05))  # heard again: same schedule
    assert controller.reference(1.5) == reference
    finished = 1.0 - controller.gait_time(1.0) + 8.5
    assert controller.finished(finished)
    assert controller.request("gait2", finished, HALF_PI_POSE)  # after its cycles: a rerun
    with pytest.raises(GaitError):
        controller.request("moonwalk", finished, HALF_PI_POSE)


HALF_PI_POSE = (HALF_PI, HALF_PI)


def test_cubic_move_rests_outside_its_interval() -> None:
    from rrrobot_gaits.gaits import cubic_move

    assert cubic_move(0.0, 1.0, -0.5, 2.0) == (0.0, 0.0, 0.0)
    assert cubic_move(0.0, 1.0, 1.5, 2.0) == (1.0, 0.0, 0.0)
    assert cubic_move(0.0, 1.0, 0.0, 2.0)[2] == pytest.approx(6.0 / 4.0)  # the move's own start


def test_start_delay_holds_the_initial_pose_first() -> None:
    ctrl = GaitController("gait3", cycles=1, start_delay=2.0)
    pose = (0.0, math.pi / 2)
    _, held = ctrl.command(0.0, pose, (0.0, 0.0))
    assert held.position == pose and held.velocity == (0.0, 0.0)
    assert ctrl.reference(1.999).position == pose and ctrl.gait_time(0.0) == -2.0
    undelayed = GaitController("gait3", cycles=1)
    undelayed.command(0.0, pose, (0.0, 0.0))
    assert ctrl.reference(2.5) == undelayed.reference(0.5)
    with pytest.raises(GaitError, match="start_delay"):
        GaitController("gait3", start_delay=-1.0)


@pytest.mark.parametrize("name", [*FINITE_GAITS, "hold"])
@pytest.mark.parametrize("cycles", [0, 2])
def test_a_runs_reference_at_once_equals_it_sample_by_sample(name: str, cycles: int) -> None:
    """GaitController.references (array arithmetic where the gait has it) gives exactly what
    reference(t) gives: the hold of the start delay, the joining move, the gait, its end."""
    controller = GaitController(name, cycles=cycles, gait3=Gait3Settings(ramp_time=1.5))
    controller.command(0.0, (0.3, -0.2), (0.0, 0.0))
    times = np.arange(0, 4001) * 0.005
    rows = controller.references(times)
    for k in range(0, len(times), 7):
        r = controller.reference(float(times[k]))
        assert tuple(rows[k]) == (*r.position, *r.velocity, *r.acceleration), (name, times[k])


def test_references_need_a_started_gait() -> None:
    with pytest.raises(GaitError, match="no gait started"):
        GaitController("gait3").references(np.zeros(3))
