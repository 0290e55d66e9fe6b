"""``rrrobot optimize``: gaits found by CMA-ES on the rolling model.

The search space is a Fourier gait (:class:`rrrobot_gaits.periodic.FourierGait`) with
``harmonics`` harmonics per leg and a period, coded in [0, 1]^n (:class:`FourierSpace`). Each
candidate is a gait file, sent with its rollout and run through the offline closed loop as a
library gait (:mod:`rrrobot_bringup.gait_eval`), on every core or a Ray cluster; its score is
the :class:`Objective` (m/s: speed along a direction, yaw rate times ``yaw_length`` for
turning, or a weighted mix) minus penalties for what the hardware and the model do not allow
(:class:`Limits`): legs faster than ``max_leg_speed``, leg masses closer to the floor than
``clearance`` or inside the hull, more friction than ``friction_coefficient``, legs off their
reference by more than ``tracking_error`` (the torque saturating at ``torque_limit``: the
commanded torque is always clipped to it, so a gait the motors cannot follow shows as tracking
error). A run that lifts off, tips over or puts a leg through the floor scores :data:`BROKEN`.
CMA-ES (``cma``) is seeded, and every evaluation is deterministic, so a seed reproduces a run
exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rrrobot_bringup import search_defaults
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.gait_eval import Evaluator, Metrics, Window
from rrrobot_gaits.gaits import GaitError
from rrrobot_gaits.library import GaitFile
from rrrobot_gaits.periodic import FourierGait
from rrrobot_msgs_py.parameters import SIMULATOR

BROKEN = -1.0
"""Score of a run that broke the model's assumptions (m/s: far below any gait's)."""
PENALTY = 1e-3
"""m/s of score lost per unit of relative constraint violation (10 % over a limit: 0.1 mm/s,
about Gait 3's speed ten times over)."""


@dataclass(frozen=True, kw_only=True)
class FourierSpace:
    """Fourier gaits coded in [0, 1]^n: period (log scale), two means, then per leg the cos
    and sin coefficients of harmonics 1..K, each within +-amplitude / k; ``turns`` per leg and
    cycle are fixed (a winding gait's ramp is at most its period).

    The period is rounded to whole control steps (``step``), so cycle boundaries fall on samples.
    """

    harmonics: int = search_defaults.HARMONICS
    turns: tuple[int, int] = (0, 0)
    period_range: tuple[float, float] = search_defaults.PERIOD_RANGE
    amplitude: float = 1.5
    mean_range: tuple[float, float] = (-math.pi / 2, 3 * math.pi / 2)
    ramp_time: float = 1.0
    step: float = 0.005

    def __post_init__(self) -> None:
        low, high = self.period_range
        if not (self.harmonics >= 1 and 0.0 < low < high and self.amplitude > 0.0):
            raise GaitError(f"bad search space: harmonics {self.harmonics} (>= 1), period range "
                            f"{self.period_range} (0 < low < high), amplitude {self.amplitude} (> 0)")

    @property
    def size(self) -> int:
        return 3 + 4 * self.harmonics

    @property
    def steps(self) -> list[float]:
        """Relative step of each code entry: the means a third of the period's, the
        coefficients a fifth (a fifth of the step is 0.03 rad at sigma 0.05, which changes
        a leg's peak speed by about 0.25 rad/s at 8 rad/s: more would put most samples past
        the speed limit a fast gait sits at)."""
        return [1.0, 1.0 / 3.0, 1.0 / 3.0] + [0.2] * (4 * self.harmonics)

    def decode(self, x: Sequence[float], name: str) -> FourierGait:
        u = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
        low, high = self.period_range
        period = max(self.step, round(low * (high / low) ** u[0] / self.step) * self.step)
        m_low, m_high = self.mean_range
        mean = (m_low + (m_high - m_low) * u[1], m_low + (m_high - m_low) * u[2])
        k = self.harmonics
        scale = self.amplitude / np.arange(1, k + 1)
        coefficients = (2.0 * u[3:] - 1.0).reshape(4, k) * scale  # cos1, sin1, cos2, sin2
        return FourierGait(name, float(period), (float(mean[0]), float(mean[1])),
                           cos=(tuple(map(float, coefficients[0])), tuple(map(float, coefficients[2]))),
                           sin=(tuple(map(float, coefficients[1])), tuple(map(float, coefficients[3]))),
                           ramp_time=min(self.ramp_time, float(period)) if any(self.turns)
                           else self.ramp_time, turns=self.turns)

    def encode(self, gait: FourierGait) -> NDArray[np.float64]:
        """The code of ``gait`` (harmonics beyond K dropped, values clipped to the space)."""
        low, high = self.period_range
        m_low, m_high = self.mean_range
        k = self.harmonics
        scale = self.amplitude / np.arange(1, k + 1)

        def padded(values: Sequence[float]) -> NDArray[np.float64]:
            out = np.zeros(k)
            out[:min(k, len(values))] = values[:k]
            return out

        coefficients = np.array([padded(gait.cos[0]), padded(gait.sin[0]), padded(gait.cos[1]),
                                 padded(gait.sin[1])]) / scale
        code = np.concatenate([[math.log(gait.period / low) / math.log(high / low)],
                               (np.array(gait.mean) - m_low) / (m_high - m_low),
                               ((coefficients + 1.0) / 2.0).ravel()])
        return np.asarray(np.clip(code, 0.0, 1.0))


@dataclass(frozen=True, kw_only=True)
class Objective:
    """What to maximise, in m/s.

    kind ``translate``: the speed along ``direction`` (base_link; None: in any direction),
    less ``cross_weight`` times the speed across it and ``yaw_length`` x |yaw rate|;
    ``turn``: ``sense`` x yaw rate x ``yaw_length``, less ``cross_weight`` x the speed;
    ``mix``: weights[0] vx + weights[1] vy + weights[2] yaw_rate.
    """

    kind: str = "translate"
    direction: tuple[float, float] | None = (1.0, 0.0)
    sense: float = 1.0
    weights: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cross_weight: float = 1.0
    yaw_length: float = 0.05

    def __post_init__(self) -> None:
        if self.kind not in ("translate", "turn", "mix"):
            raise GaitError(f"objective must be translate, turn or mix, got {self.kind!r}")
        if self.direction is not None:
            norm = math.hypot(*self.direction)
            if not norm > 0.0:
                raise GaitError("a translation direction needs a non-zero length")
            object.__setattr__(self, "direction", (self.direction[0] / norm, self.direction[1] / norm))
        if self.kind == "turn" and self.sense not in (1.0, -1.0):
            raise GaitError(f"turn sense must be +1 (counter-clockwise) or -1, got {self.sense}")
        if self.kind == "mix" and not any(self.weights):
            raise GaitError("a mix needs at least one non-zero weight")

    def score(self, m: Metrics) -> float:
        vx, vy = m.velocity
        turning = self.yaw_length * abs(m.yaw_rate)
        if self.kind == "translate":
            if self.direction is None:
                return math.hypot(vx, vy) - self.cross_weight * turning
            dx, dy = self.direction
            return (vx * dx + vy * dy) - self.cross_weight * (abs(-vx * dy + vy * dx) + turning)
        if self.kind == "turn":
            return self.sense * m.yaw_rate * self.yaw_length - self.cross_weight * math.hypot(vx, vy)
        wx, wy, wyaw = self.weights
        return wx * vx + wy * vy + wyaw * m.yaw_rate

    def describe(self) -> str:
        if self.kind == "translate":
            return ("translate any" if self.direction is None
                    else f"translate {self.direction[0]:g} {self.direction[1]:g}")
        if self.kind == "turn":
            return f"turn {self.sense:+g}"
        return "mix {:g} {:g} {:g}".format(*self.weights)


@dataclass(frozen=True, kw_only=True)
class Limits:
    """The constraints, as bounds on :class:`Metrics` (SI units)."""

    max_leg_speed: float = SIMULATOR["max_leg_speed"].default
    clearance: float = search_defaults.CLEARANCE
    friction_coefficient: float = SIMULATOR["friction_coefficient"].default
    tracking_error: float = search_defaults.TRACKING_ERROR
    leg_length: float = SIMULATOR["leg_length"].default

    def violations(self, m: Metrics) -> dict[str, float]:
        """Relative violation of each constraint (0 where it holds)."""
        return {
            "leg speed": max(0.0, m.peak_leg_speed / self.max_leg_speed - 1.0),
            "floor clearance": max(0.0, (self.clearance - m.min_leg_clearance) / self.clearance),
            "friction": max(0.0, m.peak_friction_ratio / self.friction_coefficient - 1.0),
            "tracking": max(0.0, m.max_tracking_error / self.tracking_error - 1.0),
            "body clearance": max(0.0, -m.body_clearance / self.leg_length),
        }

    def feasible(self, m: Metrics) -> bool:
        return m.stopped is None and not any(self.violations(m).values())

    def penalty(self, m: Metrics) -> float:
        return PENALTY * sum(self.violations(m).values())


@dataclass
class Candidate:
    gait: FourierGait
    metrics: Metrics
    score: float
    feasible: bool


@dataclass
class History:
    """Per generation: its best score, and the best feasible score so far (m/s)."""

    best: list[float] = field(default_factory=list)
    best_feasible: list[float] = field(default_factory=list)


@dataclass(frozen=True, kw_only=True)
class Settings:
    """One optimisation: what, how hard, from where."""

    name: str
    objective: Objective
    space: FourierSpace = FourierSpace()
    limits: Limits = Limits()
    window: Window = field(default_factory=Window)
    population: int = search_defaults.POPULATION
    generations: int = search_defaults.GENERATIONS
    sigma: float = search_defaults.SIGMA
    seed: int = search_defaults.SEED
    start: FourierGait | None = None
    """Where the search starts (default: the best of :func:`scan_starts`)."""
    winding: bool = True
    """Whether the scan offers winding gaits (legs that turn on): False for legs whose joints
    cannot turn without limit."""

    robustness: float = search_defaults.ROBUSTNESS
    """Relative change of each body parameter in the winner's robustness check (:func:`verify`)."""

    def __post_init__(self) -> None:
        if not (self.population >= 2 and self.generations >= 1 and self.sigma > 0.0
                and self.robustness >= 0.0):
            raise GaitError(f"bad search: population {self.population} (>= 2), generations "
                            f"{self.generations} (>= 1), sigma {self.sigma} (> 0), robustness "
                            f"{self.robustness} (>= 0)")


@dataclass
class Outcome:
    best: Candidate
    history: History
    evaluations: int


def total_score(objective: Objective, limits: Limits, m: Metrics) -> float:
    if m.stopped is not None or not all(math.isfinite(v) for v in (*m.velocity, m.yaw_rate)):
        return BROKEN
    return objective.score(m) - limits.penalty(m)


SCAN_AMPLITUDE = 1.4
SCAN_FREQUENCY = 5.7
"""The scan's sinusoids: 1.4 rad at 5.7 rad/s peaks at 8 rad/s, inside the motors' 10 rad/s."""
SCAN_PHASES = tuple(k * math.pi / 4 for k in (-3, -2, -1, 1, 2, 3, 4))
SCAN_OFFSETS = tuple((a * math.pi / 4, b * math.pi / 4)
                     for a, b in ((0, 2), (2, 0), (2, 2), (0, 0), (1, 1), (3, 3), (4, 2), (2, 4)))
"""Leg 2's phase lead and the legs' mean poses (rad) of the scan's grid."""
SCAN_TURNS = ((1, 1), (-1, -1), (1, -1), (-1, 1))
SCAN_WINDING_MEANS = tuple((0.0, b * math.pi / 4) for b in range(8))
SCAN_WINDING_PERIOD = 0.8
"""The scan's winding gaits: each leg one turn per 0.8 s (7.9 rad/s), leg 2 an eighth of a
turn apart at a time."""


def scan_gaits(space: FourierSpace, name: str, winding: bool = True) -> list[FourierGait]:
    """The starts a search chooses from: Gait 3's family over a grid of phase leads and mean
    poses (:data:`SCAN_PHASES`, :data:`SCAN_OFFSETS`: both legs a sin(w t + beta_i) about
    their means), and unless ``winding`` is False legs turning steadily (:data:`SCAN_TURNS`,
    :data:`SCAN_WINDING_MEANS`)."""
    from rrrobot_gaits.gaits import SinusoidGait
    from rrrobot_gaits.periodic import sinusoid_as_fourier

    period = round(2 * math.pi / SCAN_FREQUENCY / space.step) * space.step
    gaits = []
    for lead in SCAN_PHASES:
        for offset in SCAN_OFFSETS:
            sinusoid = SinusoidGait(name=name, amplitude=SCAN_AMPLITUDE, frequency=2 * math.pi / period,
                                    phase=(0.0, lead), offset=offset, ramp_time=space.ramp_time)
            gaits.append(sinusoid_as_fourier(sinusoid))
    no_terms: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
    for turns in SCAN_TURNS if winding else ():
        for mean in SCAN_WINDING_MEANS:
            gaits.append(FourierGait(name, SCAN_WINDING_PERIOD, mean, no_terms, no_terms,
                                     ramp_time=min(space.ramp_time, SCAN_WINDING_PERIOD), turns=turns))
    return gaits


def scan_starts(settings: Settings, evaluator: Evaluator,
                done: Callable[[int], None] | None = None) -> Candidate:
    """The best gait of :func:`scan_gaits` for the objective: where CMA-ES starts by default
    (the landscape is flat far from any gait that moves, so a start in it is wasted)."""
    gaits = scan_gaits(settings.space, settings.name, settings.winding)
    metrics = evaluator.map([GaitFile(settings.name, g) for g in gaits], done=done)
    scored = [Candidate(g, m, total_score(settings.objective, settings.limits, m),
                        settings.limits.feasible(m)) for g, m in zip(gaits, metrics, strict=True)]
    return max(scored, key=lambda c: (c.feasible, c.score))


def optimize(settings: Settings, config: RunConfig, *, workers: int | None = None,
             ray_address: str | None = None,
             progress: Callable[[float, float], None] | None = None) -> Outcome:
    """CMA-ES over ``settings.space`` on ``config`` (the rolling model's parameters), from
    ``settings.start`` or else from the best of :func:`scan_starts`."""
    import cma

    space = settings.space
    scan = 1 if settings.start is not None else len(scan_gaits(space, settings.name, settings.winding))
    total = scan + settings.population * settings.generations
    history = History()
    best: Candidate | None = None
    count = 0

    def reporter(offset: int) -> Callable[[int], None]:
        return lambda k: progress(offset + k, total) if progress is not None else None

    evaluator = Evaluator(config, settings.window, workers, ray_address)
    if settings.start is None:
        best = scan_starts(settings, evaluator, done=reporter(0))
    else:  # the start itself is a candidate: the search never returns worse
        metrics = evaluator.map([GaitFile(settings.name, settings.start)], done=reporter(0))
        score = total_score(settings.objective, settings.limits, metrics[0])
        best = Candidate(settings.start, metrics[0], score, settings.limits.feasible(metrics[0]))
    count = scan
    start = settings.start or best.gait
    space = replace(space, turns=start.turns)  # the start's winding is kept
    es = cma.CMAEvolutionStrategy(list(space.encode(start)), settings.sigma, {
        "seed": settings.seed, "popsize": settings.population, "bounds": [0.0, 1.0],
        "maxiter": settings.generations, "verbose": -9, "CMA_stds": space.steps})
    for _ in range(settings.generations):
        codes = es.ask()
        gaits = [space.decode(x, settings.name) for x in codes]
        metrics = evaluator.map([GaitFile(settings.name, g) for g in gaits], done=reporter(count))
        count += len(gaits)
        scores = [total_score(settings.objective, settings.limits, m) for m in metrics]
        es.tell(codes, [-s for s in scores])
        for g, m, s in zip(gaits, metrics, scores, strict=True):
            feasible = settings.limits.feasible(m)
            # Feasible beats infeasible; among equals, the higher score.
            if best is None or (feasible, s) > (best.feasible, best.score):
                best = Candidate(g, m, s, feasible)
        history.best.append(max(scores))
        history.best_feasible.append(best.score if best is not None and best.feasible else math.nan)
    assert best is not None
    return Outcome(best, history, count)


def describe_metrics(m: Metrics) -> dict[str, Any]:
    """A metrics row for reports and CSV (mm/s, mrad/s and the raw SI peaks)."""
    return {
        "vx_mm_s": m.velocity[0] * 1e3, "vy_mm_s": m.velocity[1] * 1e3, "speed_mm_s": m.speed * 1e3,
        "yaw_rate_mrad_s": m.yaw_rate * 1e3, "peak_friction_ratio": m.peak_friction_ratio,
        "peak_torque_Nm": m.peak_torque, "peak_leg_speed_rad_s": m.peak_leg_speed,
        "min_leg_clearance_m": m.min_leg_clearance, "max_tracking_error_rad": m.max_tracking_error,
        "stopped": m.stopped or "",
    }


CHECK_WINDOW = Window(settle=6.0, measure=12.0)
"""The re-simulation's window: twice the settling, three times the measurement of the search."""
MATCH_TOLERANCE = 0.0
"""Largest relative difference accepted between the search's evaluation (the compiled batched
rollouts) and the step-by-step single-run simulator's over the same window: none, since the
compiled loop does the same operations in the same order (their bags are byte-identical), so
any difference is a bug."""


@dataclass
class Verified:
    """A gait file with its measurements: the search's (batched rollouts), the single-run
    simulator's over the same window (``replay``) and over :data:`CHECK_WINDOW` (``check``,
    the file's performance), the perturbed bodies' (label -> metrics) and the checked run."""

    gait_file: GaitFile
    search: Metrics
    replay: Metrics
    check: Metrics
    robustness: dict[str, Metrics]
    run: Any
    """The re-simulated :class:`rrrobot_bringup.offline.RunResult`."""

    @property
    def mismatch(self) -> float:
        """Relative difference of the search's figures and the single-run simulator's over
        the same window: the two engines agree or the optimiser measured something else."""
        from rrrobot_bringup.gait_report import relative_difference

        return relative_difference(self.search, self.replay)

    @property
    def settling(self) -> float:
        """Relative difference of the search's figures and the longer window's: how much the
        short window's settling leaves in."""
        from rrrobot_bringup.gait_report import relative_difference

        return relative_difference(self.search, self.check)


def verify(gait_file: GaitFile, search: Metrics, config: RunConfig, objective: str, *,
           window: Window | None = None, robustness: float = Settings.robustness,
           workers: int | None = None, ray_address: str | None = None) -> Verified:
    """Re-simulate ``gait_file`` in the step-by-step single-run simulator over the search's
    ``window`` and over :data:`CHECK_WINDOW` (whose figures become the file's
    ``performance``), and measure it on bodies with each body parameter ``robustness``
    (relative) above and below its value (on the rollouts, over the search's ``window``)."""
    if not robustness >= 0.0:
        raise GaitError(f"robustness must be >= 0 (a relative change), got {robustness}")
    import tempfile
    from dataclasses import replace
    from pathlib import Path

    from rrrobot_bringup.gait_eval import (
        BODY_PARAMETERS,
        measured_parameters,
        resolved_body,
        run_gait_file,
        with_body,
    )

    window = window or Window()
    with tempfile.TemporaryDirectory(prefix="rrrobot-verify-") as directory:
        replay, _ = run_gait_file(gait_file, config, window, Path(directory))
        check, run = run_gait_file(gait_file, config, CHECK_WINDOW, Path(directory))
    body = resolved_body(config)
    labels, configs = [], []
    for name in BODY_PARAMETERS if robustness > 0 else ():
        for sign in (+1, -1):
            labels.append(f"{name} {sign * robustness:+.0%}")
            configs.append(with_body(config, **{name: body[name] * (1 + sign * robustness)}))
    evaluator = Evaluator(config, window, workers, ray_address)  # the search's window
    perturbed = evaluator.map([gait_file] * len(configs), configs)
    performance = check.performance(measured_parameters(config), objective)
    return Verified(replace(gait_file, performance=performance), search, replay, check,
                    dict(zip(labels, perturbed, strict=True)), run)


def report(verified: Verified, out: Any, history: History | None = None,
           notes: str = "") -> list[Any]:
    """Write NAME.yaml (the gait file), NAME.png (its figures) and NAME.md (the report) into
    ``out``; returns the paths."""
    from pathlib import Path

    from rrrobot_bringup.gait_report import plot_gait, write_report
    from rrrobot_gaits.library import dump_gait_file

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f = verified.gait_file
    yaml_path = out / f"{f.name}.yaml"
    yaml_path.write_text(dump_gait_file(f))
    period = f.gait.period
    ramp = float(getattr(f.gait, "ramp_time", 0.0))
    first, _ = CHECK_WINDOW.cycles_of(period, ramp)
    figure = plot_gait(verified.run, f, out / f"{f.name}.png", first * period, history)
    sections: dict[str, Any] = {
        "Measured (rolling model)": {
            "search (batched rollouts, short window)": verified.search,
            "single-run simulator, same window": verified.replay,
            "single-run simulator, long window (the file's performance)": verified.check},
        "Agreement": f"The step-by-step single-run simulator and the optimiser's batched rollouts "
                     f"over the same window differ by {verified.mismatch:.2e} (relative; accepted "
                     f"up to {MATCH_TOLERANCE:.2e}: the same operations in the same order); "
                     f"the longer window ({CHECK_WINDOW.settle:g} s "
                     f"settling, {CHECK_WINDOW.measure:g} s measured) differs from the search's "
                     f"by {verified.settling:.2%}: what the short window's settling leaves in.",
    }
    if verified.robustness:
        sections["Robustness: each body parameter changed alone"] = verified.robustness
    if notes:
        sections["Notes"] = notes
    sections["Figures"] = f"![{f.name}]({figure.name})"
    report_path = write_report(out / f"{f.name}.md", f, sections)
    return [yaml_path, figure, report_path]
