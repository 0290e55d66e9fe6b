#!/usr/bin/env python3
"""The rolling model against MuJoCo, and its speed: Gait 3, 100 s, RK4 at 1 kHz, PD at 200 Hz.

MuJoCo gets the same robot as a free body: a sphere geom of radius R centred at B on a
plane (condim 3: sliding friction, free pivoting, no rolling resistance), the body's point
masses and the hull lumped into one inertial, the legs as hinge bodies with point masses,
driven by the same gait controller (kp 20, kd 0.4) through the same zero-order hold.
MuJoCo's contact is soft (it lets the sphere sink and slip a little, by an amount set by
``solref``'s time constant), so the cross-check stiffens it step by step and prints how its
final position and attitude approach ours. Then the speed: our closed loop
(``rrrobot simulate --no-record``'s compiled run, in this process) against MuJoCo's time for
the same run, both driven by the PD loop of benchmarks/common.py.

Target (issue 10): ours >= 200x real time. Needs MuJoCo: ``.venv/bin/pip install -r
requirements-bench.txt``. Run: ``.venv/bin/python benchmarks/rolling_mujoco.py``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from common import mjcf_legs, mujoco_closed_loop

from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import run_offline
from rrrobot_gaits.configure import controller as make_controller
from rrrobot_sim import configure
from rrrobot_sim.rolling import RollingModel, RollingParameters

SIM_SECONDS = 100.0
CONTROL_RATE = 200.0


def config() -> RunConfig:
    return RunConfig.from_cli([], [], {"model": "rolling", "gait": "gait3", "cycles": 0,
                                       "kp": 20.0, "kd": 0.4})


def body_inertial(p: RollingParameters) -> tuple[float, list[float], list[float]]:
    """Mass, centre of mass and full inertia (about that centre) of the body without legs."""
    r = p.robot
    assert p.hull_com_depth is not None and p.hull_inertia is not None
    points = [(r.body_mass, np.zeros(3)), (r.body_mass, np.array([0, r.hip_offset, 0])),
              (r.body_mass, np.array([0, -r.hip_offset, 0])),
              (p.hull_mass, np.array([0, 0, -p.hull_com_depth]))]
    mass = sum(m for m, _ in points)
    com = sum(m * x for m, x in points) / mass
    inertia = np.diag(p.hull_inertia).astype(float)
    for m, x in points:
        d = x - com
        inertia += m * (d @ d * np.eye(3) - np.outer(d, d))
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    return mass, list(com), full


def mjcf(p: RollingParameters, timeconst: float, timestep: float) -> str:
    r = p.robot
    mass, com, full = body_inertial(p)
    legs = mjcf_legs(r.hip_offset, r.leg_length, r.leg_mass)
    return f"""
<mujoco model="rrrobot_rolling">
  <option timestep="{timestep}" integrator="RK4" gravity="0 0 {-p.gravity}" cone="elliptic"
          impratio="100" noslip_iterations="20"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="10 0 0" solref="{timeconst} 1"/>
    <body name="body" pos="0 0 {p.radius}">
      <freejoint name="free"/>
      <geom name="hull" type="sphere" size="{p.radius}" friction="10 0 0" solref="{timeconst} 1"/>
      <inertial pos="{com[0]} {com[1]} {com[2]}" mass="{mass}"
                fullinertia="{' '.join(f'{v:.17g}' for v in full)}"/>{legs}
    </body>
  </worldbody>
  <actuator>
    <motor joint="leg1_joint" ctrlrange="-1 1"/>
    <motor joint="leg2_joint" ctrlrange="-1 1"/>
  </actuator>
</mujoco>"""


def euler_zyx(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll) from a unit quaternion."""
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def run_mujoco(cfg: RunConfig, timeconst: float, timestep: float, seconds: float) -> tuple[float, np.ndarray]:
    """Wall seconds and the final (x, y, roll, pitch, yaw)."""
    import mujoco

    ours = configure.model(cfg.simulator)
    assert isinstance(ours, RollingModel)
    p = ours.parameters
    model = mujoco.MjModel.from_xml_string(mjcf(p, timeconst, timestep))
    data = mujoco.MjData(model)
    legs0 = cfg.initial_legs()
    pitch = ours.rest_state(legs0)[3]
    data.qpos[3:7] = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    for i in (1, 2):
        data.qpos[model.joint(f"leg{i}_joint").qposadr[0]] = legs0[i - 1]
    mujoco.mj_forward(model, data)
    wall = mujoco_closed_loop(model, data, make_controller(cfg.gait), seconds, CONTROL_RATE)
    return wall, np.array([data.qpos[0], data.qpos[1], *euler_zyx(*data.qpos[3:7])])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=SIM_SECONDS, help="sim seconds per run")
    args = parser.parse_args()
    seconds = args.seconds
    cfg = config()
    run_offline(cfg, 1.0)  # numba's cache, once per process (benchmarks/offline_speed.py reports it)
    ours = run_offline(cfg, seconds)
    final = np.array([*ours.position[-1], ours.roll[-1], ours.pitch[-1], ours.yaw[-1]])
    print(f"Gait 3, rolling, {seconds:.0f} s sim, kp 20, kd 0.4, PD at {CONTROL_RATE:.0f} Hz")
    print(f"ours: x {final[0] * 1e3:+.4f} mm, y {final[1] * 1e3:+.4f} mm, roll {final[2]:+.6f}, "
          f"pitch {final[3]:+.6f}, yaw {final[4]:+.6f} rad")
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("MuJoCo not installed: .venv/bin/pip install -r requirements-bench.txt")
        return
    print("MuJoCo as its contact stiffens (solref time constant; timestep):")
    print(f"{'timeconst [s]':>14} {'dt [ms]':>8} {'|dxy| [mm]':>11} {'|dyaw| [rad]':>13} {'wall [s]':>9}")
    walls = {}
    for timeconst, timestep in ((0.04, 1e-3), (0.02, 1e-3), (0.01, 1e-3), (0.005, 1e-3),
                                (0.002, 1e-3), (0.001, 2.5e-4)):
        wall, theirs = run_mujoco(cfg, timeconst, timestep, seconds)
        walls[(timeconst, timestep)] = wall
        print(f"{timeconst:14.3f} {timestep * 1e3:8.2f} {np.hypot(*(theirs[:2] - final[:2])) * 1e3:11.4f} "
              f"{abs(theirs[4] - final[4]):13.2e} {wall:9.2f}")
    mujoco_wall = walls[(0.002, 1e-3)]
    print(f"speed, {seconds:.0f} s sim at 1 kHz: ours {ours.wall_seconds:.3f} s wall "
          f"({ours.real_time_factor:.0f}x real time; target >= 200x), MuJoCo (timeconst 0.002) "
          f"{mujoco_wall:.2f} s ({seconds / mujoco_wall:.0f}x); ours / MuJoCo speed "
          f"{mujoco_wall / ours.wall_seconds:.1f}")


if __name__ == "__main__":
    main()
