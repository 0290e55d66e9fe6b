"""The gait measurement, the mirror symmetries it relies on, the optimiser and the sweep."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rrrobot_bringup.gait_eval import (
    Evaluator,
    Metrics,
    Window,
    base_config,
    evaluate,
    leg_heights,
    run_gait_file,
    with_body,
)
from rrrobot_bringup.optimize import (
    FourierSpace,
    Limits,
    Objective,
    Settings,
    optimize,
    report,
    scan_gaits,
    verify,
)
from rrrobot_bringup.sweep import sweep, write_csv
from rrrobot_gaits.gaits import GaitError, SinusoidGait
from rrrobot_gaits.library import GaitFile, export_gait_file, load_gait_file
from rrrobot_gaits.periodic import mirrored, sinusoid_as_fourier
from rrrobot_sim import configure as sim_configure

SHORT = Window(settle=1.5, measure=2.5)

SIDEWAYS = sinusoid_as_fourier(SinusoidGait(name="sideways", amplitude=1.4, frequency=5.7,
                                            phase=(0.0, math.pi / 2), offset=(math.pi / 2, math.pi / 2)))
"""Both legs up, swinging a quarter cycle apart: the scan's fastest sideways gait."""


def metrics(**values: float) -> Metrics:
    base = dict(velocity=(0.0, 0.0), yaw_rate=0.0, peak_friction_ratio=0.01, peak_torque=0.5,
                peak_leg_speed=5.0, min_leg_clearance=0.1, max_tracking_error=0.01,
                body_clearance=math.inf, cycles=3)
    base.update(values)
    return Metrics(**base)  # type: ignore[arg-type]


def test_gait3_measures_as_the_paper_reproduction_says() -> None:
    # docs/paper-reproduction.md, roll + pitch + yaw damping: -6.2 um along and -11.8 um across
    # the heading per cycle, from 20 cycles of an 80-cycle run; here 3 s after the envelope.
    m = evaluate(export_gait_file("gait3"), base_config(), Window(settle=3.0, measure=4.0))
    period = 2 * math.pi / 5
    assert m.velocity[0] * period == pytest.approx(-6.2e-6, rel=0.05)
    assert m.velocity[1] * period == pytest.approx(-11.8e-6, rel=0.05)
    assert m.stopped is None and m.cycles == 4 and m.peak_torque < 1.0


def test_leg_heights_are_the_models_own(tmp_path: Path) -> None:
    config = base_config()
    _, run = run_gait_file(GaitFile("sideways", SIDEWAYS), config, SHORT, tmp_path)
    model = sim_configure.model(config.simulator)
    heights = leg_heights(run)
    assert run.pitch is not None and run.position is not None
    for k in (0, len(run.time) // 3, len(run.time) - 1):
        state = (run.position[k, 0], run.position[k, 1], run.roll[k], run.pitch[k], run.yaw[k],
                 run.legs[k, 0], run.legs[k, 1], 0.0, 0.0, 0.0, 0.0, 0.0)
        assert heights[k] == pytest.approx(model.observe(state, 0.0, 0.0).leg_heights, abs=1e-12)


def test_mirrored_gaits_move_as_the_mirror_images() -> None:
    config = base_config()
    base = GaitFile("sideways", SIDEWAYS)
    cases = {(True, False): (1, -1, -1), (False, True): (-1, 1, -1), (True, True): (-1, -1, 1)}
    files = [GaitFile(f"m{i}", mirrored(SIDEWAYS, f"m{i}", swap_legs=s, reflect_x=r))
             for i, (s, r) in enumerate(cases)]
    evaluator = Evaluator(config, SHORT, workers=1)
    original, *images = evaluator.map([base, *files])
    assert original.velocity[1] > 2e-4  # left, 0.4 mm/s: 40 x Gait 3
    for (sx, sy, syaw), m in zip(cases.values(), images, strict=True):
        assert m.velocity[0] == pytest.approx(sx * original.velocity[0], rel=1e-6, abs=1e-12)
        assert m.velocity[1] == pytest.approx(sy * original.velocity[1], rel=1e-6)
        assert m.yaw_rate == pytest.approx(syaw * original.yaw_rate, rel=1e-6, abs=1e-12)


def test_a_candidate_travels_with_its_rollout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The evaluator's rollouts name no directory: a Ray node runs the gait it was sent."""
    from rrrobot_bringup import rollouts
    from rrrobot_bringup.gait_eval import gait_config
    from rrrobot_bringup.offline import run_offline, summary

    sent: list[rollouts.Rollout] = []
    run = rollouts.run_rollouts
    monkeypatch.setattr(rollouts, "run_rollouts", lambda batch, **kw: sent.extend(batch) or run(batch, **kw))
    gait_file = GaitFile("sideways", SIDEWAYS)
    config = base_config()
    [metrics] = Evaluator(config, SHORT, workers=1).map([gait_file])
    [rollout] = sent
    assert rollout.config.gait["gait_path"] == "" and rollout.gait_file
    # The same run as rrrobot simulate of the file in a gait directory.
    single = run_offline(gait_config(gait_file, config, tmp_path), rollout.duration, stepwise=True)
    expected = summary(single)
    del expected["real_time_factor"]
    assert run([rollout], workers=1)[0].summary == expected
    assert metrics.velocity[1] > 2e-4


def test_objectives_and_limits() -> None:
    forward = Objective(kind="translate", direction=(2.0, 0.0), cross_weight=0.5, yaw_length=0.1)
    m = metrics(velocity=(3e-4, -1e-4), yaw_rate=1e-3)
    assert forward.score(m) == pytest.approx(3e-4 - 0.5 * (1e-4 + 1e-4))
    assert Objective(kind="translate", direction=None, cross_weight=0.0).score(m) == pytest.approx(
        math.hypot(3e-4, 1e-4))
    assert Objective(kind="turn", sense=-1.0, cross_weight=0.0, yaw_length=0.2).score(m) == \
        pytest.approx(-2e-4)
    assert Objective(kind="mix", weights=(1.0, 2.0, 0.1)).score(m) == pytest.approx(3e-4 - 2e-4 + 1e-4)
    assert forward.describe() == "translate 1 0"
    with pytest.raises(GaitError, match="translate, turn or mix"):
        Objective(kind="jump")
    limits = Limits(max_leg_speed=8.0, clearance=0.02, friction_coefficient=0.5, tracking_error=0.2)
    assert limits.feasible(m)
    bad = metrics(peak_leg_speed=10.0, min_leg_clearance=0.01, peak_friction_ratio=0.75)
    assert limits.violations(bad) == pytest.approx({"leg speed": 0.25, "floor clearance": 0.5,
                                                    "friction": 0.5, "tracking": 0.0,
                                                    "body clearance": 0.0})
    assert not limits.feasible(bad)


def test_fourier_space_codes_round_trip() -> None:
    space = FourierSpace(harmonics=2)
    rng = np.random.default_rng(3)
    for _ in range(5):
        code = rng.uniform(0, 1, space.size)
        gait = space.decode(code, "g")
        again = space.decode(space.encode(gait), "g")
        np.testing.assert_allclose(np.array([again.cos, again.sin]), np.array([gait.cos, gait.sin]),
                                   atol=1e-12)
        assert again.mean == pytest.approx(gait.mean) and again.period == pytest.approx(gait.period)
        assert round(gait.period / space.step) * space.step == pytest.approx(gait.period, abs=1e-12)
    assert len(scan_gaits(space, "s")) == 7 * 8 + 4 * 8
    assert not any(any(g.turns) for g in scan_gaits(space, "s", winding=False))


def test_bad_search_settings_are_refused_before_any_run(capsys: pytest.CaptureFixture[str]) -> None:
    from rrrobot_bringup.cli import main

    objective = Objective()
    for bad in ({"population": 1}, {"generations": 0}, {"sigma": 0.0}, {"robustness": -0.1}):
        with pytest.raises(GaitError, match=r"^bad search: population"):
            Settings(name="g", objective=objective, **bad)  # type: ignore[arg-type]
    assert main(["optimize", "--name", "g", "--population", "1", "--workers", "1", "-q"]) == 2
    assert capsys.readouterr().err.startswith("rrrobot optimize: error: bad search: population 1 (>= 2)")


def test_the_commands_defaults_are_the_searchs() -> None:
    import inspect

    from rrrobot_bringup.cli import build_parser
    from rrrobot_msgs_py.parameters import SIMULATOR

    args = build_parser().parse_args(["optimize", "--name", "g"])
    space, settings = FourierSpace(), Settings(name="g", objective=Objective())
    assert (args.harmonics, tuple(args.period_range)) == (space.harmonics, space.period_range)
    assert (args.population, args.generations, args.sigma, args.seed, args.robustness) == (
        settings.population, settings.generations, settings.sigma, settings.seed, settings.robustness)
    assert (args.clearance, args.tracking_error) == (Limits().clearance, Limits().tracking_error)
    assert (args.settle, args.measure) == (Window().settle, Window().measure)
    assert Limits() == Limits(max_leg_speed=SIMULATOR["max_leg_speed"].default,
                              friction_coefficient=SIMULATOR["friction_coefficient"].default,
                              leg_length=SIMULATOR["leg_length"].default)
    args = build_parser().parse_args(["sweep"])
    defaults = inspect.signature(sweep).parameters
    assert tuple(args.factors) == defaults["factors"].default
    assert (args.population, args.generations) == defaults["budget"].default


def test_optimize_is_reproducible_from_its_seed_and_improves_on_its_start(tmp_path: Path) -> None:
    settings = Settings(name="left_test", objective=Objective(kind="translate", direction=(0.0, 1.0)),
                        space=FourierSpace(harmonics=1), window=SHORT, population=4, generations=2,
                        seed=7, start=SIDEWAYS)
    config = base_config()
    first = optimize(settings, config, workers=1)
    second = optimize(settings, config, workers=2)
    assert first.best.gait == second.best.gait and first.best.score == second.best.score
    assert first.evaluations == 1 + 8 and first.best.feasible
    assert first.best.metrics.velocity[1] > 2e-4
    verified = verify(GaitFile("left_test", first.best.gait), first.best.metrics, config,
                      "translate 0 1", window=SHORT, robustness=0.1, workers=1)
    assert verified.mismatch == 0.0  # the step-by-step simulator agrees with the rollouts to the bit
    assert len(verified.robustness) == 14  # each body parameter 10 % up and down, in the search's window
    assert {m.cycles for m in verified.robustness.values()} == {verified.replay.cycles}
    assert verified.settling < 0.05  # and the short window with the long one
    paths = report(verified, tmp_path, first.history)
    loaded = load_gait_file(paths[0])
    assert loaded.performance is not None and loaded.performance.objective == "translate 0 1"
    assert loaded.performance.velocity == pytest.approx(verified.check.velocity)
    assert loaded.performance.parameters["pitch_damping"] == 1.0
    assert all(p.exists() for p in paths)


def test_sweep_rows_and_table(tmp_path: Path) -> None:
    config = base_config()
    files = [GaitFile("sideways", SIDEWAYS)]
    rows = sweep(files, config, parameters=("leg_mass",), factors=(0.5, 1.0), window=SHORT, workers=1)
    assert [(r.parameter, r.factor, r.gait) for r in rows] == [("leg_mass", 0.5, "sideways"),
                                                               ("leg_mass", 1.0, "sideways")]
    assert rows[0].value == pytest.approx(0.1)
    # Lighter legs move the body less: the sideways speed drops.
    assert rows[0].metrics.velocity[1] < rows[1].metrics.velocity[1]
    text = write_csv(rows, tmp_path / "s.csv").read_text().splitlines()
    assert text[0].startswith("parameter,factor,value,gait,reoptimized,feasible,vx_mm_s")
    assert len(text) == 3 and all(r.feasible for r in rows)
    assert with_body(config, hull_radius=0.25).simulator["hull_com_depth"] == pytest.approx(0.075)
    with pytest.raises(GaitError, match="sweepable"):
        sweep(files, config, parameters=("wheel_count",))



def test_optimize_and_sweep_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rrrobot_bringup.cli import main

    out = tmp_path / "gaits"
    assert main(["optimize", "--name", "cli_gait", "--start", "gait3", "--population", "4",
                 "--generations", "1", "--robustness", "0", "--settle", "1", "--measure", "1.3",
                 "--workers", "1", "--out", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "cli_gait: 5 runs" in printed and "rollouts vs single run   0.00e+00" in printed
    gait_file = load_gait_file(out / "cli_gait.yaml")
    assert gait_file.performance is not None and gait_file.performance.objective == "translate 1 0"
    assert (out / "cli_gait.png").exists() and "## Agreement" in (out / "cli_gait.md").read_text()
    assert main(["optimize", "--name", "gait3", "--out", str(out)]) == 2  # a built-in's name
    assert main(["sweep", "--gaits", "gait3", "--parameters", "hull_mass", "--factors", "1.0",
                 "--settle", "1", "--measure", "1.3", "--workers", "1", "--out", str(tmp_path / "s"),
                 "-q"]) == 0
    assert (tmp_path / "s" / "sweep.csv").read_text().count("gait3_exported") == 1


def test_the_library_does_what_its_files_say() -> None:
    # Each shipped gait, measured now on the conditions its file records: the figures hold
    # (a changed model or controller would leave stale metadata: this is what catches it).
    from rrrobot_gaits.library import GaitLibrary, installed_directory

    directory = installed_directory()
    assert directory is not None
    files = GaitLibrary([directory]).with_performance()
    assert {f.name for f in files} >= {"roll_forward", "roll_backward", "roll_left", "roll_right",
                                       "turn_left", "turn_right"}
    config = base_config()
    evaluator = Evaluator(config, Window(), workers=2)
    measured = evaluator.map(list(files))
    for f, m in zip(files, measured, strict=True):
        p = f.performance
        assert p is not None and p.parameters["pitch_damping"] == 1.0 and p.parameters["kp"] == 20.0
        scale = max(p.speed, 0.05 * abs(p.yaw_rate))  # the short window settles to about 1 %
        assert math.hypot(m.velocity[0] - p.velocity[0], m.velocity[1] - p.velocity[1]) < 0.03 * scale
        assert m.yaw_rate == pytest.approx(p.yaw_rate, rel=0.03, abs=2e-5)
        assert Limits().feasible(m)
        if f.name.startswith("roll_"):
            assert m.speed > 10 * 0.0106e-3  # the issue's target: 10 x Gait 3's 10.6 um/s
