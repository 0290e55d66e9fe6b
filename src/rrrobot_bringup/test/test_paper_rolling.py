"""The rolling model in the closed loop (gait -> PD -> model -> odometry), as `rrrobot simulate` runs it."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.figures_rolling import ROLLING_GAINS
from rrrobot_bringup.offline import RunResult, default_duration, run_offline, summary


def run(gait: str, cycles: int, **values: float | str | int | list[float]) -> RunResult:
    config = RunConfig.from_cli([], [], {"model": "rolling", "gait": gait, "cycles": cycles,
                                         **ROLLING_GAINS, **values})
    return run_offline(config, default_duration(config, 0.5))


def test_mirror_y_gait1_and_gait1_prime() -> None:
    """y -> -y swaps the legs: x, pitch the same; y, roll, yaw negated, on whole trajectories."""
    a, b = run("gait1", 2, roll_damping=0.2), run("gait1_prime", 2, roll_damping=0.2)
    assert a.position is not None and b.position is not None
    np.testing.assert_allclose(b.legs, a.legs[:, ::-1], atol=1e-12)
    np.testing.assert_allclose(b.position, a.position * [1.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(b.roll, -a.roll, atol=1e-12)
    np.testing.assert_allclose(b.pitch, a.pitch, atol=1e-12)
    np.testing.assert_allclose(b.yaw, -a.yaw, atol=1e-12)
    assert np.max(np.abs(a.position)) > 1e-4  # it moved


def test_mirror_x_yaw_bracket_and_gait2_prime() -> None:
    """x -> -x with phi -> pi - phi: y, roll the same; x, pitch, yaw negated."""
    a, b = run("yaw_bracket", 2, yaw_damping=0.2), run("gait2_prime", 2, yaw_damping=0.2)
    assert a.position is not None and b.position is not None
    np.testing.assert_allclose(b.legs, math.pi - a.legs, atol=1e-11)
    np.testing.assert_allclose(b.position, a.position * [-1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(b.roll, a.roll, atol=1e-12)
    np.testing.assert_allclose(b.pitch, -a.pitch, atol=1e-12)
    np.testing.assert_allclose(b.yaw, -a.yaw, atol=1e-12)
    assert np.max(np.abs(a.position)) > 1e-4


@pytest.mark.slow
def test_one_and_four_kilohertz_agree_on_100_s_of_gait3() -> None:
    """The result does not depend on the step: well under a micrometre after 100 s."""
    coarse = run("gait3", 80, physics_rate=1000.0)
    fine = run("gait3", 80, physics_rate=4000.0)
    assert coarse.position is not None and fine.position is not None
    difference = float(np.max(np.hypot(*(coarse.position - fine.position).T)))
    assert difference < 1e-8
    assert float(np.hypot(*coarse.position[-1])) > 1e-4  # it translated


def test_summary_reports_true_estimated_and_rest_equivalent_translation() -> None:
    result = run("gait3", 5)
    values = summary(result)
    assert result.position is not None and result.rest_position is not None
    assert values["true_x_m"] == pytest.approx(result.position[-1, 0])
    assert values["eq5_error_m"] == pytest.approx(float(np.hypot(*(result.odom[-1] - result.position[-1]))))
    assert values["rest_equivalent_x_m"] == pytest.approx(result.rest_position[-1, 0])
    assert 0.0 < float(values["peak_friction_ratio"]) < 0.5


def test_a_run_that_tips_over_stops_with_which_and_when() -> None:
    """A top-heavy robot (hull centre of mass near B) started off its upright pose falls over."""
    result = run("gait3", 10, hull_com_depth=0.002, initial_pitch=[0.5])
    assert result.stopped is not None
    assert re.match(r"^tip-over at t = 1\.\d{3} s", result.stopped)
    assert result.time[-1] == pytest.approx(float(result.stopped.split()[4]), abs=0.006)
