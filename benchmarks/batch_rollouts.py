#!/usr/bin/env python3
"""Batched rollouts: rollouts per second of rrrobot_bringup.rollouts.run_rollouts against
mujoco.rollout on the same model, gait and PD, both on every core, from 1 to 1000 rollouts.

Each rollout is 2 s of Gait 3 on the roll-yaw model (damping 1 N m s/rad, RK4 at 1 kHz, PD
at 200 Hz) with its own amplitude. Ours returns each rollout's final state and the summary of
``rrrobot simulate`` (net roll and yaw, eq. (5)'s odometry...); MuJoCo's rollout returns the
states only, its PD being position actuators fed the same reference (benchmarks/offline_speed.py,
anchor (b)), one MjData per thread. Configurations and control sequences are built before the
clock starts. Target (issue 10): ours >= 5x mujoco.rollout's rollouts per second.
Run: ``.venv/bin/python benchmarks/batch_rollouts.py``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from offline_speed import DAMPING, mjcf, position_actuators, robot

from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.rollouts import Rollout, run_rollouts
from rrrobot_gaits.configure import controller as make_controller

SECONDS = 2.0
COUNTS = (1, 10, 100, 1000)


def configs(count: int) -> list[RunConfig]:
    return [RunConfig.from_cli([], [], {"model": "roll_yaw", "gait": "gait3", "cycles": 0,
                                        "roll_damping": DAMPING, "yaw_damping": DAMPING,
                                        "amplitude": 0.4 + 0.6 * k / max(1, count - 1)})
            for k in range(count)]


def mujoco_rollouts(batch: list[RunConfig], threads: int) -> float:
    """Wall seconds of one mujoco.rollout call over the batch, ``threads`` MjData."""
    import mujoco
    from mujoco import rollout

    model = mujoco.MjModel.from_xml_string(mjcf(robot(), position_actuators(batch[0])))
    data = [mujoco.MjData(model) for _ in range(threads)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    steps = round(SECONDS / model.opt.timestep)
    states = np.empty((len(batch), mujoco.mj_stateSize(model, spec)))
    controls = np.empty((len(batch), steps, 2))
    for k, cfg in enumerate(batch):
        legs0 = cfg.initial_legs()
        for i in (1, 2):
            data[0].qpos[model.joint(f"leg{i}_joint").qposadr[0]] = legs0[i - 1]
        mujoco.mj_getState(model, data[0], states[k], spec)
        controller = make_controller(cfg.gait)
        controller.command(0.0, legs0, (0.0, 0.0))
        controls[k] = controller.references(np.arange(steps) * model.opt.timestep)[:, :2]
    start = time.perf_counter()
    rollout.rollout(model, data, states, controls)
    return time.perf_counter() - start


def ours(batch: list[RunConfig], workers: int | None) -> float:
    rollouts = [Rollout(cfg, SECONDS) for cfg in batch]
    start = time.perf_counter()
    run_rollouts(rollouts, workers=workers)
    return time.perf_counter() - start


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    cores = os.cpu_count() or 1
    ours(configs(2), 1)  # numba's cache, once (benchmarks/offline_speed.py reports it)
    try:
        import mujoco  # noqa: F401
        have_mujoco = True
    except ImportError:
        have_mujoco = False
        print("MuJoCo not installed: .venv/bin/pip install -r requirements-bench.txt for the anchor")
    print(f"{SECONDS:.0f} s Gait 3 rollouts, roll_yaw, RK4 1 kHz, PD 200 Hz, {cores} cores")
    print(f"{'rollouts':>9} {'ours [s]':>9} {'ours [1/s]':>11} {'MuJoCo [s]':>11} {'MuJoCo [1/s]':>13} "
          f"{'ours / MuJoCo':>14}")
    for count in COUNTS:
        batch = configs(count)
        wall = ours(batch, None)
        line = f"{count:9d} {wall:9.3f} {count / wall:11.1f}"
        if have_mujoco:
            theirs = mujoco_rollouts(batch, cores)
            line += f" {theirs:11.3f} {count / theirs:13.1f} {theirs / wall:14.2f}"
        print(line)
    batch = configs(COUNTS[-1])
    serial = ours(batch, 1)
    print(f"ours, {COUNTS[-1]} rollouts in one process (workers=1): {serial:.3f} s "
          f"({COUNTS[-1] / serial:.1f}/s): the processes' speed-up on {cores} cores is "
          f"{serial / ours(batch, None):.2f}x")


if __name__ == "__main__":
    main()
