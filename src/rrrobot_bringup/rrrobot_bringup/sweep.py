"""``rrrobot sweep``: how the body changes what gaits do on the rolling model.

Each body parameter (:data:`rrrobot_bringup.gait_eval.BODY_PARAMETERS`) is scaled alone by
each factor, the others kept at their resolved values; every gait runs on every body (on all
cores), optionally re-optimised for that body from its own shape (a short CMA-ES with the
objective its file records). The table (CSV) has one row per (parameter, factor, gait); the
figures plot translation speed, turning rate and the friction needed against each parameter.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from rrrobot_bringup import search_defaults
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.gait_eval import (
    BODY_PARAMETERS,
    Evaluator,
    Metrics,
    Window,
    resolved_body,
    with_body,
)
from rrrobot_bringup.optimize import (
    FourierSpace,
    Limits,
    Objective,
    Settings,
    describe_metrics,
    optimize,
)
from rrrobot_gaits.gaits import GaitError
from rrrobot_gaits.library import GaitFile
from rrrobot_gaits.periodic import FourierGait


@dataclass(frozen=True)
class Row:
    parameter: str
    factor: float
    value: float
    gait: str
    metrics: Metrics
    feasible: bool
    """Whether the run kept every constraint of :class:`rrrobot_bringup.optimize.Limits` on
    its body (leg speed, clearance, friction, tracking)."""
    reoptimized: bool = False


def objective_of(gait_file: GaitFile) -> Objective:
    """The objective a library gait was optimised for (its ``performance.objective``)."""
    text = gait_file.performance.objective if gait_file.performance else ""
    words = text.split()
    if len(words) == 3 and words[0] == "translate":
        return Objective(kind="translate", direction=(float(words[1]), float(words[2])))
    if len(words) == 2 and words[0] == "turn":
        return Objective(kind="turn", sense=float(words[1]))
    raise GaitError(f"gait {gait_file.name}: no objective to re-optimise for (performance.objective "
                    f"{text!r})")


def sweep(gait_files: Sequence[GaitFile], config: RunConfig, *,
          parameters: Sequence[str] = BODY_PARAMETERS,
          factors: Sequence[float] = search_defaults.SWEEP_FACTORS, window: Window | None = None,
          reoptimize: Sequence[str] = (), budget: tuple[int, int] = search_defaults.REOPTIMIZE_BUDGET,
          workers: int | None = None, ray_address: str | None = None,
          progress: Callable[[float, float], None] | None = None) -> list[Row]:
    """Every gait on every body; gaits named in ``reoptimize`` also re-optimised per body with
    ``budget`` = (population, generations)."""
    window = window or Window()
    unknown = set(parameters) - set(BODY_PARAMETERS)
    if unknown:
        raise GaitError(f"unknown body parameter(s) {', '.join(sorted(unknown))}; "
                        f"sweepable: {', '.join(BODY_PARAMETERS)}")
    if not all(f > 0 and math.isfinite(f) for f in factors):
        raise GaitError(f"factors must be positive, got {list(factors)}")
    body = resolved_body(config)
    bodies = [(p, f, with_body(config, **{p: body[p] * f})) for p in parameters for f in factors]

    def limits_of(c: RunConfig) -> Limits:
        sim = c.simulator
        return Limits(max_leg_speed=sim["max_leg_speed"], leg_length=sim["leg_length"],
                      friction_coefficient=sim["friction_coefficient"])

    jobs = [(p, f, c, g) for p, f, c in bodies for g in gait_files]
    names = {g.name for g in gait_files}
    missing = set(reoptimize) - names
    if missing:
        raise GaitError(f"--reoptimize {', '.join(sorted(missing))}: not among the swept gaits")
    population, generations = budget
    total = len(jobs) + len(bodies) * len(reoptimize) * population * generations
    rows: list[Row] = []
    evaluator = Evaluator(config, window, workers, ray_address)
    metrics = evaluator.map([j[3] for j in jobs], [j[2] for j in jobs],
                            done=lambda k: progress(k, total) if progress else None)
    for (p, f, c, g), m in zip(jobs, metrics, strict=True):
        rows.append(Row(p, f, body[p] * f, g.name, m, limits_of(c).feasible(m)))
    done = len(jobs)
    for name in reoptimize:
        gait_file = next(g for g in gait_files if g.name == name)
        if not isinstance(gait_file.gait, FourierGait):
            raise GaitError(f"--reoptimize {name}: a keyframe gait has no Fourier code to search")
        objective = objective_of(gait_file)
        space = FourierSpace(harmonics=max(len(c) for c in (*gait_file.gait.cos, *gait_file.gait.sin)),
                             step=config.step_ns / 1e9)
        for p, f, c in bodies:
            limits = limits_of(c)
            settings = Settings(name=name, objective=objective, space=space, limits=limits,
                                window=window, population=population, generations=generations,
                                sigma=0.1, seed=1, start=gait_file.gait)

            def step(k: float, _: float, offset: int = done) -> None:
                if progress is not None:
                    progress(offset + k, total)

            outcome = optimize(settings, c, workers=workers, ray_address=ray_address, progress=step)
            done += population * generations
            rows.append(Row(p, f, body[p] * f, f"{name} (re-optimised)", outcome.best.metrics,
                            outcome.best.feasible, True))
    return rows


def write_csv(rows: Sequence[Row], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        first = describe_metrics(rows[0].metrics) if rows else {}
        writer.writerow(["parameter", "factor", "value", "gait", "reoptimized", "feasible", *first])
        for r in rows:
            writer.writerow([r.parameter, r.factor, r.value, r.gait, r.reoptimized, r.feasible,
                             *describe_metrics(r.metrics).values()])
    return path


FIGURES = (("speed_mm_s", "translation speed [mm/s]", "sweep_speed.png"),
           ("yaw_rate_mrad_s", "yaw rate [mrad/s]", "sweep_turning.png"),
           ("peak_friction_ratio", "peak |F_t|/F_n", "sweep_friction.png"))


def plot_sweep(rows: Sequence[Row], out: Path) -> list[Path]:
    """One figure per quantity, one panel per body parameter, one line per gait; a cross marks
    a run that broke a constraint on its body."""
    parameters = list(dict.fromkeys(r.parameter for r in rows))
    gaits = list(dict.fromkeys(r.gait for r in rows))
    paths = []
    for key, label, filename in FIGURES:
        columns = min(4, len(parameters))
        lines = math.ceil(len(parameters) / columns)
        fig, axes = plt.subplots(lines, columns, figsize=(4.0 * columns, 3.2 * lines), squeeze=False)
        for ax, parameter in zip(axes.ravel(), parameters, strict=False):
            for gait in gaits:
                points = sorted((r.value, describe_metrics(r.metrics)[key], r.feasible) for r in rows
                                if r.parameter == parameter and r.gait == gait)
                ax.plot([p[0] for p in points], [p[1] for p in points], "o-", ms=3, label=gait)
                broken = [p for p in points if not p[2]]
                if broken:
                    ax.plot([p[0] for p in broken], [p[1] for p in broken], "kx", ms=7)
            ax.set(xlabel=parameter, ylabel=label)
        for ax in axes.ravel()[len(parameters):]:
            ax.axis("off")
        axes.ravel()[0].legend(fontsize=6)
        fig.tight_layout()
        out.mkdir(parents=True, exist_ok=True)
        fig.savefig(out / filename, dpi=100)
        plt.close(fig)
        paths.append(out / filename)
    return paths
