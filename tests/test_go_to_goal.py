"""`rrrobot simulate --goal`: the steering in the per-step offline loop of the rolling model,
on the odometry's estimate, judged by the ground truth."""

from __future__ import annotations

import math

import pytest

from rrrobot_bringup.cli import main
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import run_offline
from rrrobot_gaits import configure as gait_configure

CONDITIONS = ["model:=rolling", "gait:=hold", "method:=rolling", "roll_damping:=1.0",
              "pitch_damping:=1.0", "yaw_damping:=1.0", "kp:=20.0", "kd:=0.4"]
"""What the library gaits' performance was measured in (their files say so)."""


def test_goal_reached_by_ground_truth() -> None:
    """5 mm to the left with the installed library: a run of its left gait for as many cycles
    as it takes, the legs back home, the body settled; the truth agrees with the estimate
    (ideal IMU), and the run ends when the goal does, after the straight-line time."""
    config = RunConfig.from_cli([*CONDITIONS, "goal:=[0.0, 0.005]", "goal_tolerance:=0.001"], [])
    left = gait_configure.library(config.gait).get("roll_left").performance
    assert left is not None
    result = run_offline(config, 200.0)
    assert result.goal_outcome is not None and result.goal_outcome.startswith("goal reached")
    assert result.position is not None
    assert math.hypot(result.position[-1, 0], result.position[-1, 1] - 0.005) <= 0.001
    assert math.hypot(*(result.odom[-1] - result.position[-1])) < 1e-6
    assert 0.005 / left.speed < result.time[-1] < 200.0


def test_bad_goals_are_one_line_errors(capsys: pytest.CaptureFixture[str]) -> None:
    for goal in (["nan", "0"], ["1e9", "0"]):
        code = main(["simulate", "--model", "rolling", "--goal", *goal, "--no-record", "-q"])
        assert code == 2
        err = capsys.readouterr().err
        assert "goal" in err and len(err.strip().splitlines()) == 1
