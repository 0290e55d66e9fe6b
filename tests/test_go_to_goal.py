"""`rrrobot simulate --goal`: the steering in the per-step offline loop of the rolling model,
on the odometry's estimate, judged by the ground truth."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from rrrobot_bringup.cli import main
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import run_offline
from rrrobot_gaits.library import GaitFile, Performance, dump_gait_file, export_gait_file

CONDITIONS = ["model:=rolling", "gait:=hold", "method:=rolling", "roll_damping:=1.0",
              "pitch_damping:=1.0", "yaw_damping:=1.0", "kp:=20.0", "kd:=0.4"]
SLIDE_RIGHT = Performance((-8.9e-7, -4.235e-5), -2.56e-4, objective="translate 0 -1")
"""Gait 2's steady motion on the rolling model in CONDITIONS (measured: 42 µm/s to the right)."""


def library_with_gait2(directory: Path) -> Path:
    exported = export_gait_file("gait2")
    gait_file = GaitFile("slide_right", replace(exported.gait, name="slide_right"), "gait 2",
                         SLIDE_RIGHT)
    directory.mkdir()
    (directory / "slide_right.yaml").write_text(dump_gait_file(gait_file))
    return directory


def test_goal_reached_by_ground_truth(tmp_path: Path) -> None:
    """2 mm to the right with 1 mm tolerance: one run of Gait 2 for as many cycles as it takes,
    the legs back home, the body settled; the truth agrees with the estimate, and the run ends
    when the goal does."""
    library = library_with_gait2(tmp_path / "gaits")
    config = RunConfig.from_cli([*CONDITIONS, f"gait_path:={library}", "goal:=[0.0, -0.002]",
                                 "goal_tolerance:=0.001"], [])
    result = run_offline(config, 200.0)
    assert result.goal_outcome is not None and result.goal_outcome.startswith("goal reached")
    assert result.position is not None
    error = math.hypot(result.position[-1, 0], result.position[-1, 1] + 0.002)
    assert error <= 0.001
    assert math.hypot(*(result.odom[-1] - result.position[-1])) < 1e-6
    assert 20.0 < result.time[-1] < 200.0  # cycles, a return move and the settling; then it ends


def test_bad_goals_are_one_line_errors(capsys: pytest.CaptureFixture[str]) -> None:
    for goal in (["nan", "0"], ["1e9", "0"]):
        code = main(["simulate", "--model", "rolling", "--goal", *goal, "--no-record", "-q"])
        assert code == 2
        err = capsys.readouterr().err
        assert "goal" in err and len(err.strip().splitlines()) == 1
