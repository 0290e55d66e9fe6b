#!/usr/bin/env python3
"""Offline speed: Gait 3, 80 cycles (101.5 s of sim time), roll-yaw model, damping 1 N m s/rad,
RK4 at 1 kHz, PD at 200 Hz; every figure beside MuJoCo's in the same run.

Rows (wall seconds, real-time factor, speed relative to the MuJoCo anchors):

- ``rrrobot simulate`` from the shell, as issue 10 states it: with the MCAP bag written, and
  with ``--no-record``: process start, imports, the numba cache, the run, the bag (best of
  :data:`REPEATS`, as MuJoCo's Python loop);
- in this process: ``offline.run_offline`` (compiled) with and without the bag;
- the core loop alone: ``closed_loop.simulate`` (the gait's reference for the run, then the
  compiled closed loop: PD, zero-order hold, drive, RK4 with adaptive substeps);
- the step-by-step Python run (``offline.run_offline(stepwise=True)``), the readable reference;
- MuJoCo (``pip install -r requirements-bench.txt``), the same point masses as MJCF, RK4 at
  1 ms: (a) driven from Python by the same gait controller (benchmarks/common.py), no bag;
  (b) native: ``mujoco.rollout`` with the PD as MuJoCo position actuators (kp, kd, the
  torque limit; the reference as the control sequence; no feed-forward).

Targets (issue 10): the shell run with the bag faster than (a); the core loop >= 10x (b).
Also printed: numba's one-off compile of the kernels and a cached first call, each in a
fresh process. Run: ``.venv/bin/python benchmarks/offline_speed.py``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import MJCF_TINY, mjcf_legs, mujoco_closed_loop

from rrrobot_bags import BagWriter
from rrrobot_bringup import closed_loop
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import default_duration, run_offline
from rrrobot_gaits.configure import controller as make_controller
from rrrobot_sim.parameters import RobotParameters

DAMPING = 1.0
ARGUMENTS = ["--model", "roll_yaw", "--gait", "gait3", "--cycles", "80", "--settle", "0",
             "-p", f"roll_damping:={DAMPING}", "-p", f"yaw_damping:={DAMPING}"]
"""Issue 10's command line."""
RRROBOT = Path(sys.executable).with_name("rrrobot")
REPEATS = 3
"""The shell runs and MuJoCo's Python loop each count their best of this many: on a shared
machine one sample of a 1-s run moves by half with the load, and both sides alike."""


def config() -> RunConfig:
    return RunConfig.from_cli([], [], {"model": "roll_yaw", "gait": "gait3", "cycles": 80,
                                       "roll_damping": DAMPING, "yaw_damping": DAMPING})


def mjcf(p: RobotParameters, actuators: str) -> str:
    """RRRobot's roll-yaw model in MJCF: world -yaw-> frame -roll-> body -phi_i-> legs."""
    body_inertia = 2 * p.body_mass * p.hip_offset**2
    legs = mjcf_legs(p.hip_offset, p.leg_length, p.leg_mass)
    return f"""
<mujoco model="rrrobot_roll_yaw">
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="yaw_frame">
      <joint name="yaw" type="hinge" axis="0 0 1" damping="{p.yaw_damping}"/>
      <inertial pos="0 0 0" mass="{MJCF_TINY}" diaginertia="{MJCF_TINY} {MJCF_TINY} {MJCF_TINY}"/>
      <body name="body">
        <joint name="roll" type="hinge" axis="1 0 0" damping="{p.roll_damping}"/>
        <inertial pos="0 0 0" mass="{3 * p.body_mass}"
                  diaginertia="{body_inertia} {1e-6} {body_inertia}"/>{legs}
      </body>
    </body>
  </worldbody>
  <actuator>{actuators}
  </actuator>
</mujoco>"""


MOTORS = """
    <motor joint="leg1_joint" ctrlrange="-1 1"/>
    <motor joint="leg2_joint" ctrlrange="-1 1"/>"""


def position_actuators(cfg: RunConfig) -> str:
    g = cfg.gait
    return "".join(f"""
    <position joint="leg{i}_joint" kp="{g['kp']}" kv="{g['kd']}" forcelimited="true"
              forcerange="{-g['torque_limit']} {g['torque_limit']}"/>""" for i in (1, 2))


def robot() -> RobotParameters:
    return RobotParameters(roll_damping=DAMPING, yaw_damping=DAMPING)


def run_mujoco_python(cfg: RunConfig, seconds: float) -> tuple[float, float, float]:
    """(wall, final roll, final yaw) of MuJoCo driven by our gait controller from Python."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf(robot(), MOTORS))
    data = mujoco.MjData(model)
    legs0 = cfg.initial_legs()
    for i in (1, 2):
        data.qpos[model.joint(f"leg{i}_joint").qposadr[0]] = legs0[i - 1]
    rate = float(cfg.simulator["publish_rate"])
    wall = mujoco_closed_loop(model, data, make_controller(cfg.gait), seconds, rate)
    roll, yaw = (float(data.qpos[model.joint(name).qposadr[0]]) for name in ("roll", "yaw"))
    return wall, roll, yaw


def run_mujoco_native(cfg: RunConfig, seconds: float) -> float:
    """Wall seconds of mujoco.rollout stepping the model with the PD as position actuators."""
    import mujoco
    from mujoco import rollout

    model = mujoco.MjModel.from_xml_string(mjcf(robot(), position_actuators(cfg)))
    data = mujoco.MjData(model)
    legs0 = cfg.initial_legs()
    for i in (1, 2):
        data.qpos[model.joint(f"leg{i}_joint").qposadr[0]] = legs0[i - 1]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    controller = make_controller(cfg.gait)
    controller.command(0.0, legs0, (0.0, 0.0))
    steps = round(seconds / model.opt.timestep)
    control = controller.references(np.arange(steps) * model.opt.timestep)[:, :2]
    start = time.perf_counter()
    rollout.rollout(model, data, state[None, :], control[None, :, :])
    return time.perf_counter() - start


def shell(*extra: str) -> float:
    """The best of REPEATS wall times of ``rrrobot simulate`` as a new process."""
    walls = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        subprocess.run([str(RRROBOT), "simulate", *ARGUMENTS, "-q", *extra], check=True,
                       stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - start)
    return min(walls)


FIRST_CALL = """
import time
start = time.perf_counter()
from rrrobot_bringup import closed_loop
from rrrobot_bringup.config import RunConfig
imported = time.perf_counter()
closed_loop.simulate(RunConfig.from_cli(["model:=roll_yaw"], []), 0.01)
print(imported - start, time.perf_counter() - imported)
"""


def first_call(cache: str) -> tuple[float, float]:
    """(imports, first simulate call) of a fresh process with numba's cache in ``cache``."""
    out = subprocess.run([sys.executable, "-c", FIRST_CALL], check=True, capture_output=True, text=True,
                         env={**os.environ, "NUMBA_CACHE_DIR": cache})
    imports, call = out.stdout.split()
    return float(imports), float(call)


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    cfg = config()
    seconds = default_duration(cfg, 0.0)
    rows: list[tuple[str, float, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "numba-cache")
        compile_imports, compile_call = first_call(cache)
        cached_imports, cached_call = first_call(cache)
        shell("--no-record")  # the first run of this checkout fills numba's cache
        bag_path = Path(tmp) / "shell.mcap"
        rows.append(("shell: rrrobot simulate + bag", shell("--output", str(bag_path)),
                     f"{bag_path.stat().st_size / 2**20:.1f} MiB"))
        rows.append(("shell: rrrobot simulate --no-record", shell("--no-record"), ""))
        start = time.perf_counter()
        with BagWriter(Path(tmp) / "in-process.mcap", run_metadata=cfg.flat()) as bag:
            ours = run_offline(cfg, seconds, bag=bag)
        rows.append(("run_offline + bag (first call)", time.perf_counter() - start, ""))
        start = time.perf_counter()
        with BagWriter(Path(tmp) / "again.mcap", run_metadata=cfg.flat()) as bag:
            run_offline(cfg, seconds, bag=bag)
        rows.append(("run_offline + bag", time.perf_counter() - start, ""))
        rows.append(("run_offline, no bag", run_offline(cfg, seconds).wall_seconds, ""))
    start = time.perf_counter()
    closed_loop.simulate(cfg, seconds)
    core = time.perf_counter() - start
    rows.append(("core loop (closed_loop.simulate)", core, ""))
    rows.append(("step by step (run_offline(stepwise=True))",
                 run_offline(cfg, seconds, stepwise=True).wall_seconds, ""))
    anchors: dict[str, float] = {}
    try:
        mujoco_runs = [run_mujoco_python(cfg, seconds) for _ in range(REPEATS)]
        wall = min(run[0] for run in mujoco_runs)
        _, roll, yaw = mujoco_runs[0]
        anchors = {"python": wall, "native": run_mujoco_native(cfg, seconds)}
        rows.append(("MuJoCo (a) Python loop + same PD", anchors["python"], ""))
        rows.append(("MuJoCo (b) mujoco.rollout, PD actuators", anchors["native"], ""))
    except ImportError:
        print("MuJoCo not installed: .venv/bin/pip install -r requirements-bench.txt for the anchors")
    print(f"Gait 3, roll_yaw, {seconds:.1f} s sim, damping {DAMPING} N m s/rad, PD at 200 Hz, RK4 at 1 kHz")
    print(f"{'run':<42} {'wall [s]':>9} {'x real time':>12} {'vs (a)':>8} {'vs (b)':>8}")
    for name, wall, note in rows:
        ratios = [f"{anchors[k] / wall:8.2f}" if k in anchors else f"{'n/a':>8}"
                  for k in ("python", "native")]
        print(f"{name:<42} {wall:9.3f} {seconds / wall:12.1f} {' '.join(ratios)} {note}")
    print(f"numba, fresh process: one-off compile {compile_call:.2f} s (imports {compile_imports:.2f} s); "
          f"cached first call {cached_call:.2f} s (imports {cached_imports:.2f} s)")
    if anchors:
        print(f"final roll, yaw: ours {ours.roll[-1]:+.6e}, {ours.yaw[-1]:+.6e} rad; "
              f"MuJoCo (a) {roll:+.6e}, {yaw:+.6e} rad")
        print(f"targets: shell + bag faster than (a): {anchors['python'] / rows[0][1]:.2f}x; "
              f"core loop vs (b): {anchors['native'] / core:.1f}x (>= 10x)")


if __name__ == "__main__":
    main()
