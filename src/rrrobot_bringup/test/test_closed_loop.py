"""The compiled closed loop (offline.run_offline) against the step-by-step run
(offline.run_offline(stepwise=True)): the same numbers, the same bags, the same stops; and the
batched rollouts built on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rrrobot_bags import BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import RunResult, run_offline, summary
from rrrobot_bringup.rollouts import Rollout, run_rollouts

COLUMNS = ("time", "legs", "leg_rates", "roll", "yaw", "reference", "torque", "odom", "pitch", "position")
RUNS = {
    "yaw": ["model:=yaw", "gait:=yaw_bracket", "cycles:=1"],
    "roll_yaw": ["model:=roll_yaw", "gait:=gait3", "cycles:=3", "roll_damping:=1.0", "yaw_damping:=1.0"],
    "rolling": ["model:=rolling", "gait:=gait3", "cycles:=3", "kp:=20.0", "kd:=0.4"],
}


def assert_same(a: RunResult, b: RunResult) -> None:
    for name in COLUMNS:
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, name
            continue
        assert x.shape == y.shape, name
        assert np.max(np.abs(x - y), initial=0.0) <= 1e-12, name
    assert a.stopped == b.stopped
    assert (a.peak_friction_ratio == b.peak_friction_ratio
            or (np.isnan(a.peak_friction_ratio) and np.isnan(b.peak_friction_ratio)))
    assert a.friction_warnings == b.friction_warnings


@pytest.mark.parametrize("model", sorted(RUNS))
def test_a_whole_compiled_run_equals_the_step_by_step_run(model: str) -> None:
    config = RunConfig.from_cli(RUNS[model], [])
    a, b = run_offline(config, 5.0, stepwise=True), run_offline(config, 5.0)
    assert_same(a, b)
    assert np.max(np.abs(b.legs - b.legs[0])) > 0.1  # the legs moved


@pytest.mark.parametrize("args", [
    [*RUNS["roll_yaw"], "imu_preset:=consumer"],
    [*RUNS["rolling"], "imu_preset:=consumer"],
    [*RUNS["rolling"], "imu_orientation:=none", "method:=rolling"],
])
def test_a_compiled_run_writes_the_same_bag_byte_for_byte(args: list[str], tmp_path: Path) -> None:
    config = RunConfig.from_cli(args, [])
    second = "rolling" if "method:=rolling" not in args and "model:=rolling" in args else None
    paths = []
    for stepwise in (True, False):
        (tmp_path / str(stepwise)).mkdir()
        path = tmp_path / str(stepwise) / "run.mcap"
        with BagWriter(path, run_metadata=config.flat(), chunk_size=16384) as bag:
            run_offline(config, 2.0, bag=bag, second_odometry=second, stepwise=stepwise)
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_a_compiled_run_stops_where_the_step_by_step_run_stops() -> None:
    """A top-heavy robot started off its upright pose tips over (as in test_paper_rolling)."""
    config = RunConfig.from_cli([*RUNS["rolling"], "hull_com_depth:=0.002", "initial_pitch:=[0.5]"], [])
    a, b = run_offline(config, 4.0, stepwise=True), run_offline(config, 4.0)
    assert b.stopped is not None and b.stopped.startswith("tip-over at t = 1.")
    assert_same(a, b)


def test_one_rollout_is_the_single_run() -> None:
    config = RunConfig.from_cli(RUNS["rolling"], [])
    [result] = run_rollouts([Rollout(config, 3.0, sample_every=10)])
    single = run_offline(config, 3.0, stepwise=True)
    expected = summary(single)
    del expected["real_time_factor"]
    assert result.summary == expected
    assert result.stopped is None
    assert result.final_state[5:7] == (single.legs[-1, 0], single.legs[-1, 1])
    np.testing.assert_array_equal(result.samples["legs"], single.legs[::10])


def batch() -> list[Rollout]:
    base = ["model:=roll_yaw", "gait:=gait3", "cycles:=2", "roll_damping:=1.0", "yaw_damping:=1.0"]
    return [Rollout(RunConfig.from_cli([*base, f"amplitude:={a}", f"kp:={kp}"], []), 2.0)
            for a in (0.5, 1.0) for kp in (10.0, 30.0)]


def test_rollouts_in_worker_processes_equal_rollouts_here() -> None:
    here, there = run_rollouts(batch(), workers=1), run_rollouts(batch(), workers=2)
    assert here == there
    assert len({r.summary["net_yaw_rad"] for r in here}) == 4  # four different runs


def test_rollouts_on_a_local_ray_instance_equal_the_local_run() -> None:
    pytest.importorskip("ray")
    from rrrobot_gaits.library import dump_gait_file, export_gait_file

    carried = export_gait_file("gait3")  # a gait that comes with its rollout, read on the worker
    config = RunConfig.from_cli(["model:=roll_yaw", f"gait:={carried.name}", "cycles:=0"], [])
    rollouts = [*batch()[:2], Rollout(config, 2.0, gait_file=dump_gait_file(carried))]
    assert run_rollouts(rollouts, ray_address="local") == run_rollouts(rollouts, workers=1)


def test_bad_rollouts_are_refused_in_one_line() -> None:
    config = RunConfig.from_cli([], [])
    with pytest.raises(ValueError, match="duration must be > 0 s"):
        Rollout(config, 0.0)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_rollouts([Rollout(config, 0.1)], workers=0)


def test_a_smaller_batch_reuses_the_pool_of_its_worker_count() -> None:
    from rrrobot_bringup import rollouts

    run_rollouts(batch()[:4], workers=3)
    pools = dict(rollouts._POOLS)
    assert run_rollouts(batch()[:2], workers=3) == run_rollouts(batch()[:2], workers=1)
    assert pools == rollouts._POOLS and 3 in pools  # no pool of 2 workers beside the pool of 3


def test_a_diverging_or_broken_rollout_ends_only_itself() -> None:
    diverging = RunConfig.from_cli(["model:=yaw", "gait:=yaw_bracket", "cycles:=1", "leg_mass:=0.0001",
                                    "torque_limit:=100", "max_leg_speed:=1000", "kp:=1000"], [])
    broken_at_rest = RunConfig.from_cli(["model:=rolling", "gait:=gait3", "leg_length:=0.3",
                                         "initial_leg_angles:=[-1.5708, -1.5708]"], [])
    good = batch()[0]
    results = run_rollouts([Rollout(diverging, 0.5), Rollout(broken_at_rest, 0.5), good], workers=1)
    assert results[0].stopped is not None and "beyond what the integrator can follow" in results[0].stopped
    assert results[1].stopped == "leg 1 through the floor at t = 0.000 s (its mass 100.0 mm below)"
    assert results[0].summary == results[1].summary == {} and results[0].final_state == ()
    assert results[2] == run_rollouts([good], workers=1)[0]
    # The optimiser and the sweep score such a run as broken and go on.
    from rrrobot_bringup.gait_eval import Evaluator, Window, base_config
    from rrrobot_bringup.optimize import BROKEN, Limits, Objective, total_score
    from rrrobot_gaits.library import export_gait_file

    body = base_config(["leg_length:=0.3", "initial_leg_angles:=[-1.5708, -1.5708]"])
    evaluator = Evaluator(body, Window(settle=0.5, measure=0.5), workers=1)
    [metrics] = evaluator.map([export_gait_file("gait3")])
    assert metrics.stopped is not None and metrics.stopped.startswith("leg 1 through the floor")
    assert total_score(Objective(), Limits(), metrics) == BROKEN and not Limits().feasible(metrics)


def test_a_rollout_to_a_goal_is_refused_in_one_line() -> None:
    from rrrobot_gaits.gaits import GaitError

    config = RunConfig.from_cli(["model:=rolling", "goal:=[0.01, 0.0]"], [])
    with pytest.raises(GaitError, match=r"^the compiled loop runs gaits open loop; goal \[0.01, 0.0\]"):
        run_rollouts([Rollout(config, 0.1)], workers=1)
    assert run_offline(config, 0.1).goal_outcome is not None  # run_offline steps it instead
