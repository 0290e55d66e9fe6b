"""Batched closed-loop rollouts, free of ROS: many independent runs on all cores, or on a Ray
cluster.

Each :class:`Rollout` is a whole :class:`~rrrobot_bringup.config.RunConfig` (gait and its
parameters, PD gains, body parameters, initial legs and pitch: every run parameter) and a
duration; its run is :func:`rrrobot_bringup.offline.run_offline`'s, so a single rollout
equals ``rrrobot simulate`` of the same parameters. Rollouts go to worker processes (the
compiled loop holds the interpreter lock, so threads would not run side by side), in order;
the results come back in the rollouts' order; the processes stay for the next call. With
``ray_address`` the same rollouts go to a Ray cluster (``ray.init(address=...)``; install the
optional ``ray`` extra).

Example::

    from rrrobot_bringup.config import RunConfig
    from rrrobot_bringup.rollouts import Rollout, run_rollouts

    batch = [Rollout(RunConfig.from_cli(["model:=roll_yaw", f"amplitude:={a}", "cycles:=10"], []), 15.0)
             for a in (0.4, 0.6, 0.8)]
    for result in run_rollouts(batch):
        print(result.summary["net_yaw_rad"], result.final_state)
"""

from __future__ import annotations

import atexit
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rrrobot_bringup.config import RunConfig

SAMPLE_COLUMNS = ("time", "legs", "leg_rates", "roll", "yaw", "reference", "torque", "odom",
                  "pitch", "position")
"""The RunResult columns a rollout can return (decimated)."""


@dataclass(frozen=True)
class Rollout:
    """One run: every parameter in ``config``, ``duration`` sim seconds.

    ``sample_every`` > 0 returns every ``sample_every``-th lockstep sample of the run (its
    columns, see :data:`SAMPLE_COLUMNS`), 0 none. A rollout runs a gait open loop (the compiled
    loop): a ``goal`` in ``config`` is refused (GaitError) when it runs.

    ``gait_file`` is the text of a gait file (``rrrobot_gaits.library.dump_gait_file``) that
    comes with the rollout: read where the rollout runs, it is the only library gait the run
    selects from (``config``'s ``gait`` names it), so the run needs no file of this machine's
    (a Ray cluster's nodes see neither its directories nor its library). Empty: the gait comes
    from ``config`` as ``rrrobot simulate`` finds it (built-in, ``gait_path``, installed).
    """

    config: RunConfig
    duration: float
    sample_every: int = 0
    gait_file: str = ""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"rollout duration must be > 0 s, got {self.duration}")
        if not (isinstance(self.sample_every, int) and self.sample_every >= 0):
            raise ValueError(f"sample_every must be an integer >= 0, got {self.sample_every!r}")


@dataclass(frozen=True)
class RolloutResult:
    """What one rollout ended with.

    ``final_state`` is the model's last (q, q_dot) or (q, u) (``rrrobot_sim`` coordinate
    order); ``summary`` is :func:`rrrobot_bringup.offline.summary` of the run (net roll and
    yaw, eq. (5)'s translation; the rolling model's true and rest-equivalent translation...)
    without its wall-clock ``real_time_factor``;
    ``samples`` the decimated columns (empty unless asked for); ``stopped`` why the run ended
    early (the rolling model's assumptions broke), else None. A run that never got going
    (the rolling model broken at rest) or that diverged (a state the integrator cannot follow,
    not a tip-over) has only ``stopped``, the error's words: empty ``final_state``, ``summary``
    and ``samples``.
    """

    final_state: tuple[float, ...]
    summary: dict[str, float | str]
    samples: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    stopped: str | None = None


def run_rollout(rollout: Rollout) -> RolloutResult:
    """One rollout, here (what every worker runs)."""
    from rrrobot_bringup import closed_loop, offline
    from rrrobot_sim.rolling import AssumptionError
    from rrrobot_sim.simulation import DivergenceError

    gait_library = None
    if rollout.gait_file:
        from rrrobot_gaits.library import GaitLibrary, parse_gait_file

        gait_library = GaitLibrary((), [parse_gait_file(rollout.gait_file, "the rollout's gait file")])
    try:
        trajectory = closed_loop.simulate(rollout.config, rollout.duration, gait_library)
    except (DivergenceError, AssumptionError) as exc:  # this run is over, not the whole batch
        return RolloutResult(final_state=(), summary={}, stopped=str(exc))
    result = offline.result_of(rollout.config, trajectory)
    samples: dict[str, NDArray[np.float64]] = {}
    if rollout.sample_every:
        for name in SAMPLE_COLUMNS:
            column = getattr(result, name)
            if column is not None:
                samples[name] = np.ascontiguousarray(column[::rollout.sample_every])
    summary = offline.summary(result)
    del summary["real_time_factor"]  # a wall-clock figure: results must not depend on the machine
    return RolloutResult(final_state=tuple(trajectory.states[-1].tolist()), summary=summary,
                         samples=samples, stopped=trajectory.stopped)


def _run_chunk(rollouts: Sequence[Rollout]) -> list[RolloutResult]:
    return [run_rollout(r) for r in rollouts]


def _chunks(rollouts: Sequence[Rollout], count: int) -> list[list[Rollout]]:
    """``rollouts`` in about ``count`` contiguous chunks (few round trips, order kept)."""
    size = max(1, -(-len(rollouts) // count))
    return [list(rollouts[i:i + size]) for i in range(0, len(rollouts), size)]


def run_rollouts(rollouts: Sequence[Rollout], *, workers: int | None = None,
                 ray_address: str | None = None) -> list[RolloutResult]:
    """Run every rollout; results in the rollouts' order.

    Parameters
    ----------
    workers:
        Processes on this machine (default: every core; 1 runs them here, in this process).
    ray_address:
        Run on the Ray cluster at this address instead (``ray.init(address=...)``; ``"local"``
        starts a Ray instance on this machine). The results equal a local run's, bit for bit.
    """
    rollouts = list(rollouts)
    if not rollouts:
        return []
    if ray_address is not None:
        return _run_on_ray(rollouts, ray_address)
    count = os.cpu_count() or 1 if workers is None else workers
    if count < 1:
        raise ValueError(f"workers must be >= 1, got {count}")
    if count == 1 or len(rollouts) == 1:
        return _run_chunk(rollouts)
    first: list[RolloutResult] = []
    if count not in _POOLS:
        # One rollout here first: the workers are forked from this process and so start with
        # the compiled kernels loaded, instead of each loading them (about 0.5 s).
        first, rollouts = [run_rollout(rollouts[0])], rollouts[1:]
    # Several chunks per worker, so that uneven rollouts still keep every worker busy (a batch
    # smaller than that is one rollout a chunk, on the same pool: one pool per worker count).
    chunks = _chunks(rollouts, 4 * count)
    return first + [result for chunk in _pool(count).map(_run_chunk, chunks) for result in chunk]


_POOLS: dict[int, ProcessPoolExecutor] = {}


def _pool(workers: int) -> ProcessPoolExecutor:
    """The worker processes, kept for the next call: an optimizer runs batch after batch,
    and starting the processes (about 0.1 s) would dominate small batches."""
    pool = _POOLS.get(workers)
    if pool is None:
        pool = _POOLS[workers] = ProcessPoolExecutor(max_workers=workers)
        if len(_POOLS) == 1:
            atexit.register(_shutdown)
    return pool


def _shutdown() -> None:
    for pool in _POOLS.values():
        pool.shutdown(cancel_futures=True)
    _POOLS.clear()


def _run_on_ray(rollouts: list[Rollout], address: str) -> list[RolloutResult]:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("run_rollouts(ray_address=...) needs Ray: pip install 'ray==2.60.0' "
                           "(requirements-dev.txt pins it)") from exc
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(_run_chunk)
        resources: Any = ray.cluster_resources()
        chunks = _chunks(rollouts, 4 * max(1, int(resources.get("CPU", 1))))
        return [result for chunk in ray.get([remote.remote(c) for c in chunks]) for result in chunk]
    finally:
        if started:
            ray.shutdown()
