"""Helpers of the benchmarks: a DDS domain of their own, process memory, and MuJoCo driven
by the stack's PD (the anchor of the offline speed figures)."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import IO, Any

from rrrobot_gaits.controller import GaitController
from rrrobot_msgs_py import domains


def claim_domain() -> IO[str]:
    """Lock a ROS domain no concurrent test or benchmark holds (rrrobot_msgs_py.domains), put
    it and localhost discovery in os.environ, and return the lock's file, to keep open as
    long as the benchmark runs."""
    try:
        domain, handle = domains.claim_domain()
    except domains.NoFreeDomainError as exc:
        raise SystemExit(str(exc)) from exc
    domains.isolate(os.environ, domain)
    return handle


MJCF_TINY = 1e-10
"""Mass and inertia MuJoCo needs where the model has none (a point mass, a massless frame)."""


def mjcf_legs(hip_offset: float, leg_length: float, leg_mass: float) -> str:
    """The two legs in MJCF: hinges at y = +-``hip_offset`` about -y, point masses at
    ``leg_length`` (the joint angle phi_i of the stack, leg 1 on the left)."""
    legs = ""
    for name, side in (("leg1", 1), ("leg2", -1)):
        legs += f"""
        <body name="{name}" pos="0 {side * hip_offset} 0">
          <joint name="{name}_joint" type="hinge" axis="0 -1 0"/>
          <inertial pos="{leg_length} 0 0" mass="{leg_mass}"
                    diaginertia="{MJCF_TINY} {MJCF_TINY} {MJCF_TINY}"/>
        </body>"""
    return legs


def rss_mib(pid: int) -> float | None:
    """Resident memory of ``pid`` in MiB (None once it has gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def children(pid: int) -> list[int]:
    """Direct children of a process this benchmark started."""
    found: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            found += [int(c) for c in (task / "children").read_text().split()]
    except FileNotFoundError:
        pass
    return found


def process_name(pid: int) -> str:
    """The node a child runs (its python -m module), or its command."""
    try:
        args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except FileNotFoundError:
        return str(pid)
    words = [a.decode(errors="replace") for a in args if a]
    if "-m" in words:
        return words[words.index("-m") + 1].rsplit(".", 1)[-1]
    return os.path.basename(words[-1]) if words else str(pid)


def mujoco_closed_loop(model: Any, data: Any, controller: GaitController, seconds: float,
                       control_rate: float) -> float:
    """MuJoCo driven from Python by the stack's own gait controller, as a user would write it:
    each control period reads the legs (joints ``leg1_joint``, ``leg2_joint``), asks the PD
    for torques, holds them on the motors (zero-order hold) for the period's ``mj_step`` calls.
    Returns the wall seconds of the loop alone."""
    import mujoco

    legs = [model.joint(f"leg{i}_joint") for i in (1, 2)]
    leg_q = [int(j.qposadr[0]) for j in legs]
    leg_v = [int(j.dofadr[0]) for j in legs]
    substeps = round(1.0 / (control_rate * model.opt.timestep))
    start = time.perf_counter()
    for k in range(round(seconds * control_rate)):
        position = (float(data.qpos[leg_q[0]]), float(data.qpos[leg_q[1]]))
        torques, _ = controller.command(k / control_rate, position,
                                        (float(data.qvel[leg_v[0]]), float(data.qvel[leg_v[1]])))
        data.ctrl[:] = torques
        for _ in range(substeps):
            mujoco.mj_step(model, data)
    return time.perf_counter() - start
