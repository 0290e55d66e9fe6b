#!/usr/bin/env python3
"""Offline speed: Gait 3, 100 s of sim time, roll-yaw model, RK4 at 1 kHz, PD at 200 Hz.

Prints real-time factors (sim seconds per wall second) of, in one process:

- physics only: the RK4 integrator fed the recorded torques (no controller),
- closed loop: `rrrobot simulate --no-record` (gait + PD + model + odometry),
- closed loop with the MCAP bag it normally writes,
- MuJoCo (optional: ``pip install -r requirements-bench.txt``): the same point-mass model as
  MJCF, RK4 at 1 ms, driven by the same gait controller, as the baseline of the ratios. Its
  final attitude is printed beside ours as an independent check of the physics.

Target (issue 2): closed loop >= 50x real time. Run: ``.venv/bin/python benchmarks/offline_speed.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from rrrobot_bags import BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import run_offline
from rrrobot_gaits.configure import controller as make_controller
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.simulation import Simulation

SIM_SECONDS = 100.0
DAMPING = 1.0


def config() -> RunConfig:
    return RunConfig.from_cli([], [], {"model": "roll_yaw", "gait": "gait3", "cycles": 0,
                                       "roll_damping": DAMPING, "yaw_damping": DAMPING})


def mjcf(p: RobotParameters) -> str:
    """RRRobot's roll-yaw model in MJCF: world -yaw-> frame -roll-> body -phi_i-> legs."""
    tiny = 1e-10
    body_inertia = 2 * p.body_mass * p.hip_offset**2
    legs = ""
    for name, side in (("leg1", 1), ("leg2", -1)):
        legs += f"""
        <body name="{name}" pos="0 {side * p.hip_offset} 0">
          <joint name="{name}_joint" type="hinge" axis="0 -1 0"/>
          <inertial pos="{p.leg_length} 0 0" mass="{p.leg_mass}" diaginertia="{tiny} {tiny} {tiny}"/>
        </body>"""
    return f"""
<mujoco model="rrrobot_roll_yaw">
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="yaw_frame">
      <joint name="yaw" type="hinge" axis="0 0 1" damping="{p.yaw_damping}"/>
      <inertial pos="0 0 0" mass="{tiny}" diaginertia="{tiny} {tiny} {tiny}"/>
      <body name="body">
        <joint name="roll" type="hinge" axis="1 0 0" damping="{p.roll_damping}"/>
        <inertial pos="0 0 0" mass="{3 * p.body_mass}"
                  diaginertia="{body_inertia} {1e-6} {body_inertia}"/>{legs}
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="leg1_joint" ctrlrange="-1 1"/>
    <motor joint="leg2_joint" ctrlrange="-1 1"/>
  </actuator>
</mujoco>"""


def run_mujoco(cfg: RunConfig) -> tuple[float, float, float]:
    import mujoco

    p = RobotParameters(roll_damping=DAMPING, yaw_damping=DAMPING)
    model = mujoco.MjModel.from_xml_string(mjcf(p))
    data = mujoco.MjData(model)
    controller = make_controller(cfg.gait)
    yaw, roll, leg1, leg2 = (model.joint(n).qposadr[0] for n in ("yaw", "roll", "leg1_joint", "leg2_joint"))
    data.qpos[leg2] = np.pi / 2  # Gait 3 start pose (0, pi/2)
    substeps = round(1.0 / (200.0 * model.opt.timestep))
    start = time.perf_counter()
    for k in range(round(SIM_SECONDS * 200)):
        torques, _ = controller.command(k / 200.0, (float(data.qpos[leg1]), float(data.qpos[leg2])),
                                        (float(data.qvel[model.joint("leg1_joint").dofadr[0]]),
                                         float(data.qvel[model.joint("leg2_joint").dofadr[0]])))
        data.ctrl[:] = torques
        for _ in range(substeps):
            mujoco.mj_step(model, data)
    wall = time.perf_counter() - start
    return wall, float(data.qpos[roll]), float(data.qpos[yaw])


def physics_only(torques: np.ndarray) -> float:
    sim = Simulation(Model("roll_yaw", RobotParameters(roll_damping=DAMPING, yaw_damping=DAMPING)),
                     initial_legs=(0.0, np.pi / 2))
    start = time.perf_counter()
    for tau in torques:
        sim.advance((float(tau[0]), float(tau[1])), 5_000_000)
    return time.perf_counter() - start


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    cfg = config()
    rows: list[tuple[str, float, str]] = []
    closed = run_offline(cfg, SIM_SECONDS)
    rows.append(("closed loop, no bag", closed.wall_seconds, ""))
    rows.append(("physics only (RK4 1 kHz)", physics_only(closed.torque[:-1]), ""))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        start = time.perf_counter()
        with BagWriter(path, run_metadata=cfg.flat()) as bag:
            run_offline(cfg, SIM_SECONDS, bag=bag)
        rows.append(("closed loop + MCAP bag", time.perf_counter() - start,
                     f"{path.stat().st_size / 2**20:.1f} MiB"))
    try:
        wall, roll, yaw = run_mujoco(cfg)
        rows.append(("MuJoCo RK4 1 ms + same PD", wall, ""))
        baseline: float | None = wall
    except ImportError:
        baseline = None
        print("MuJoCo not installed: .venv/bin/pip install -r requirements-bench.txt for the baseline")
    print(f"Gait 3, roll_yaw, {SIM_SECONDS:.0f} s sim, damping {DAMPING} N m s/rad, PD at 200 Hz")
    print(f"{'run':<30} {'wall [s]':>9} {'x real time':>12} {'vs MuJoCo':>10}")
    for name, wall, note in rows:
        ratio = f"{baseline / wall:.3f}" if baseline else "n/a"
        print(f"{name:<30} {wall:9.3f} {SIM_SECONDS / wall:12.1f} {ratio:>10} {note}")
    if baseline is not None:
        print(f"final roll, yaw: ours {closed.roll[-1]:+.6e}, {closed.yaw[-1]:+.6e} rad; "
              f"MuJoCo {roll:+.6e}, {yaw:+.6e} rad")


if __name__ == "__main__":
    main()
