"""What a gait does on the rolling model in steady state: the measurement behind a gait file's
``performance`` and the optimiser's objective.

A gait runs from rest at its start pose (gait time = run time); after its envelope and a
settling time the attitude oscillation repeats every cycle, so the rest-equivalent position of
B (docs/paper-reproduction.md) sampled at cycle boundaries moves by the net locomotion of one
cycle, whatever the rocking. :func:`measure` turns a run into :class:`Metrics`: each steady
cycle's displacement turned into the heading at the cycle's start (base_link), averaged, per
second; the net yaw per second; and the worst values of what the hardware and the model allow.
:class:`Evaluator` runs gait files on the batched rollouts (the compiled closed loop, every core);
:func:`run_gait_file` in the step-by-step single-run simulator, which the optimiser's winner is
checked against.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rrrobot_bringup import search_defaults
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import RunResult, run_offline
from rrrobot_bringup.rollouts import RolloutResult
from rrrobot_gaits.library import GaitFile, Performance, dump_gait_file
from rrrobot_sim import configure as sim_configure

ROLLING_BASE = {"model": "rolling", "kp": 20.0, "kd": 0.4, "roll_damping": 1.0,
                "pitch_damping": 1.0, "yaw_damping": 1.0}
"""The conditions of the library's measurements (issue 14's targets): the rolling model with
damping 1 N m s/rad on roll, pitch and yaw and the rolling model's PD gains (kp 20, kd 0.4),
every other parameter at its default."""

MEASURED_PARAMETERS = ("model", "body_mass", "leg_mass", "leg_length", "hip_offset", "hull_radius",
                       "hull_mass", "hull_com_depth", "hull_inertia", "gravity", "roll_damping",
                       "pitch_damping", "yaw_damping", "torque_limit", "max_leg_speed",
                       "friction_coefficient", "physics_rate", "publish_rate", "kp", "kd",
                       "feedforward_inertia")
"""The parameters a gait file's ``performance.parameters`` records."""


@dataclass(frozen=True, kw_only=True)
class Window:
    """When to measure: ``settle`` s after the envelope, then ``cycles`` whole cycles."""

    settle: float = search_defaults.SETTLE
    measure: float = search_defaults.MEASURE
    """At least this many seconds of measured cycles (and at least two cycles)."""

    def cycles_of(self, period: float, ramp: float) -> tuple[int, int]:
        """(first, last) cycle boundary measured, in cycles since the gait started."""
        first = math.ceil((ramp + self.settle) / period - 1e-9)
        return first, first + max(2, math.ceil(self.measure / period - 1e-9))

    def duration(self, period: float, ramp: float) -> float:
        """Sim seconds a run needs (a step beyond the last boundary)."""
        return self.cycles_of(period, ramp)[1] * period + 0.01


@dataclass(frozen=True)
class Metrics:
    """A gait's steady-state locomotion and the worst of its constraints (SI units).

    ``velocity`` is rest-equivalent, in base_link; ``yaw_rate`` net; the peaks are over the
    whole run (envelope included). ``stopped`` says why a run broke the model (lift-off,
    tip-over, a leg in the floor), in which case the locomotion figures are NaN.
    """

    velocity: tuple[float, float]
    yaw_rate: float
    peak_friction_ratio: float
    peak_torque: float
    peak_leg_speed: float
    min_leg_clearance: float
    max_tracking_error: float
    body_clearance: float
    """Lowest leg-mass height above the hull's flat face while the hips sit inside the hull's
    sphere (hull_radius > hip_offset); +inf when they do not (the legs cannot reach the hull)."""
    cycles: int
    stopped: str | None = None

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)

    def performance(self, parameters: Mapping[str, Any], objective: str) -> Performance:
        return Performance(velocity=self.velocity, yaw_rate=self.yaw_rate,
                           parameters=dict(parameters), objective=objective,
                           peak_friction_ratio=self.peak_friction_ratio, peak_torque=self.peak_torque,
                           peak_leg_speed=self.peak_leg_speed,
                           min_leg_clearance=self.min_leg_clearance)


def leg_heights(result: RunResult) -> NDArray[np.float64]:
    """Each leg mass's height above the floor over the run, m (two columns)."""
    assert result.pitch is not None
    p = sim_configure.rolling_parameters(result.config.simulator)
    r = p.robot
    roll, pitch = result.roll[:, None], result.pitch[:, None]
    px = r.leg_length * np.cos(result.legs)
    pz = r.leg_length * np.sin(result.legs)
    py = np.array([r.hip_offset, -r.hip_offset])[None, :]
    return np.asarray(p.radius + (-np.sin(pitch) * px + np.sin(roll) * np.cos(pitch) * py
                                  + np.cos(roll) * np.cos(pitch) * pz))


def measure(result: RunResult, period: float, ramp: float, window: Window) -> Metrics:
    """The metrics of a rolling run of a gait of ``period`` s started at t = 0."""
    sim = result.config.simulator
    params = sim_configure.rolling_parameters(sim)
    legs = result.legs
    body = (np.inf if params.radius <= params.robot.hip_offset
            else float(np.min(params.robot.leg_length * np.sin(legs))))
    worst: dict[str, Any] = {
        "peak_friction_ratio": float(result.peak_friction_ratio),
        "peak_torque": float(np.max(np.abs(result.torque))),
        "peak_leg_speed": float(np.max(np.abs(result.leg_rates))),
        "min_leg_clearance": float(np.min(leg_heights(result))),
        "max_tracking_error": result.tracking_error,
        "body_clearance": body,
    }
    first, last = window.cycles_of(period, ramp)
    if result.stopped is not None:
        return Metrics(velocity=(math.nan, math.nan), yaw_rate=math.nan, cycles=0,
                       stopped=result.stopped, **worst)
    rest = result.rest_position
    assert rest is not None
    boundaries = np.arange(first, last + 1) * period + float(result.config.gait["start_delay"])
    if boundaries[-1] > result.time[-1] + 1e-9:
        raise ValueError(f"the run ends at {result.time[-1]:.3f} s, before the last measured "
                         f"cycle boundary {boundaries[-1]:.3f} s")
    x = np.interp(boundaries, result.time, rest[:, 0])
    y = np.interp(boundaries, result.time, rest[:, 1])
    yaw = np.interp(boundaries, result.time, np.unwrap(result.yaw))
    dx, dy = np.diff(x), np.diff(y)
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    along, across = c * dx + s * dy, -s * dx + c * dy
    cycles = last - first
    return Metrics(velocity=(float(np.sum(along) / (cycles * period)),
                             float(np.sum(across) / (cycles * period))),
                   yaw_rate=float((yaw[-1] - yaw[0]) / (cycles * period)), cycles=cycles, **worst)


def base_config(assignments: Sequence[str] = (), overrides: Mapping[str, Any] | None = None) -> RunConfig:
    """:data:`ROLLING_BASE`, then ``NAME:=VALUE`` assignments, then ``overrides``."""
    pairs = [f"{k}:={v}" for k, v in ROLLING_BASE.items()] + list(assignments)
    return RunConfig.from_cli(pairs, [], dict(overrides or {}))


def measured_parameters(config: RunConfig) -> dict[str, Any]:
    """The values of :data:`MEASURED_PARAMETERS` in ``config`` (the simulator's where both have one)."""
    merged = {**config.gait, **config.simulator}
    return {name: merged[name] for name in MEASURED_PARAMETERS}


def gait_period_and_ramp(gait_file: GaitFile) -> tuple[float, float]:
    return gait_file.gait.period, float(getattr(gait_file.gait, "ramp_time", 0.0))


def gait_config(gait_file: GaitFile, config: RunConfig, directory: Path | None = None) -> RunConfig:
    """``config`` running ``gait_file`` by name as a library gait: with ``directory``, the file
    written there and selected through ``gait_path``, exactly as a user selects it; without,
    the gait comes with the run (a rollout's ``gait_file``)."""
    selection: dict[str, Any] = {"gait": gait_file.name, "cycles": 0}
    if directory is not None:
        directory.mkdir(parents=True, exist_ok=True)
        (directory / f"{gait_file.name}.yaml").write_text(dump_gait_file(gait_file))
        selection["gait_path"] = str(directory)
    return RunConfig.from_cli([], [], selection,
                              base={f"{node}.{name}": value for node, table in config.values.items()
                                    for name, value in table.items()
                                    if not (node == "gait_controller" and name == "gait")})


def run_gait_file(gait_file: GaitFile, config: RunConfig, window: Window,
                  directory: Path) -> tuple[Metrics, RunResult]:
    """Run ``gait_file`` in the single-run simulator, step by step (``run_offline``, the
    readable reference of the compiled loop the rollouts use), and measure it."""
    run_config = gait_config(gait_file, config, directory)
    period, ramp = gait_period_and_ramp(gait_file)
    result = run_offline(run_config, window.duration(period, ramp), stepwise=True)
    return measure(result, period, ramp, window), result


def unmeasured(stopped: str) -> Metrics:
    """The metrics of a run that left nothing to measure (it diverged, or the rolling model
    was broken at rest): every figure NaN, ``stopped`` why."""
    nan = math.nan
    return Metrics(velocity=(nan, nan), yaw_rate=nan, peak_friction_ratio=nan, peak_torque=nan,
                   peak_leg_speed=nan, min_leg_clearance=nan, max_tracking_error=nan,
                   body_clearance=nan, cycles=0, stopped=stopped)


def result_of_rollout(config: RunConfig, rollout: RolloutResult) -> RunResult:
    """The RunResult of a rollout run with ``sample_every`` 1 (every sample)."""
    s = rollout.samples
    friction = rollout.summary.get("peak_friction_ratio", math.nan)
    return RunResult(config=config, time=s["time"], legs=s["legs"], leg_rates=s["leg_rates"],
                     roll=s["roll"], yaw=s["yaw"], reference=s["reference"], torque=s["torque"],
                     odom=s["odom"], wall_seconds=0.0, pitch=s.get("pitch"), position=s.get("position"),
                     peak_friction_ratio=float(friction), stopped=rollout.stopped)


class Evaluator:
    """Measures batches of gait files on the batched rollouts (``run_rollouts``: the compiled
    closed loop on ``workers`` processes, default every core, or on Ray at ``ray_address``).

    Each candidate travels with its rollout as its gait file's text and is read on the
    worker, where the run selects it by name: no file system is shared with the workers, so
    the nodes of a Ray cluster run what this process sent them."""

    def __init__(self, config: RunConfig, window: Window, workers: int | None = None,
                 ray_address: str | None = None) -> None:
        self.config = config
        self.window = window
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.ray_address = ray_address

    def map(self, gait_files: Sequence[GaitFile], configs: Sequence[RunConfig] | None = None,
            done: Callable[[int], None] | None = None) -> list[Metrics]:
        """Metrics of each file, in order, each on its config (default: the evaluator's);
        ``done(k)`` after each batch of ``4 x workers``."""
        from rrrobot_bringup.rollouts import Rollout, run_rollouts

        jobs = []
        for gait_file, config in zip(gait_files, configs or [self.config] * len(gait_files), strict=True):
            period, ramp = gait_period_and_ramp(gait_file)
            jobs.append((gait_config(gait_file, config), dump_gait_file(gait_file), period, ramp))
        results: list[Metrics] = []
        batch = 4 * self.workers
        for begin in range(0, len(jobs), batch):
            chunk = jobs[begin:begin + batch]
            rollouts = [Rollout(c, self.window.duration(period, ramp), sample_every=1, gait_file=text)
                        for c, text, period, ramp in chunk]
            outcomes = run_rollouts(rollouts, workers=self.workers, ray_address=self.ray_address)
            for (c, _, period, ramp), outcome in zip(chunk, outcomes, strict=True):
                if not outcome.samples:
                    assert outcome.stopped is not None
                    results.append(unmeasured(outcome.stopped))
                    continue
                results.append(measure(result_of_rollout(c, outcome), period, ramp, self.window))
            if done is not None:
                done(len(results))
        return results


def evaluate(gait_file: GaitFile, config: RunConfig, window: Window) -> Metrics:
    """The metrics of one gait file (on the rollouts, in this process)."""
    return Evaluator(config, window, workers=1).map([gait_file])[0]


def renamed(gait_file: GaitFile, name: str) -> GaitFile:
    return replace(gait_file, name=name, gait=replace(gait_file.gait, name=name))


BODY_PARAMETERS = ("hull_radius", "hull_mass", "hull_com_depth", "leg_mass", "leg_length",
                   "hip_offset", "body_mass")
"""The body parameters ``rrrobot sweep`` and the robustness check vary."""


def resolved_body(config: RunConfig) -> dict[str, float]:
    """The body parameters with the derived defaults made explicit (R = b, d_h = 3R/8), so
    varying one leaves the others where they were; the hull's inertia stays a hemisphere's."""
    p = sim_configure.rolling_parameters(config.simulator)
    assert p.hull_com_depth is not None
    return {"hull_radius": p.radius, "hull_mass": p.hull_mass, "hull_com_depth": p.hull_com_depth,
            "leg_mass": p.robot.leg_mass, "leg_length": p.robot.leg_length,
            "hip_offset": p.robot.hip_offset, "body_mass": p.robot.body_mass}


def with_body(config: RunConfig, **changes: float) -> RunConfig:
    """``config`` with body parameters changed (the rest of the body as resolved)."""
    body = {**resolved_body(config), **changes}
    return RunConfig.from_cli([], [], {f"simulator.{k}": v for k, v in body.items()},
                              base={f"{node}.{name}": value for node, table in config.values.items()
                                    for name, value in table.items()})
