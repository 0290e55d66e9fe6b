"""Gait selection, smooth hand-over between gaits, and PD tracking: the gait node's core."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rrrobot_gaits.gaits import (
    Gait,
    Gait3Settings,
    GaitError,
    LegReference,
    References,
    TransitionMove,
    make_gait,
    sampled,
    transition_time,
)
from rrrobot_gaits.pd import PDController, PDGains
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER

POSE_TOLERANCE = 1e-9
"""Legs closer than this (rad) to a gait's start pose start it without a joining move."""


@dataclass(frozen=True)
class _Schedule:
    gait: Gait
    begin: float
    transition: TransitionMove | None
    transition_begin: float
    hold: tuple[float, float]
    """Where the legs stay before ``transition_begin`` (the start delay)."""


class GaitController:
    """Tracks the selected gait with a PD law; all times are seconds of (simulated) time.

    A newly selected gait starts with a rest-to-rest move from the legs' current pose to its
    start pose (both legs together, peak rate 1 rad/s), then runs from its own t = 0. The first
    gait waits ``start_delay`` seconds with the legs held where they are (a robot at rest while
    its IMU calibrates).
    """

    def __init__(
        self,
        gait: str = "gait3",
        *,
        cycles: int = 0,
        gait3: Gait3Settings | None = None,
        gains: PDGains | None = None,
        start_delay: float = GAIT_CONTROLLER["start_delay"].default,
    ) -> None:
        if not (math.isfinite(start_delay) and start_delay >= 0.0):
            raise GaitError(f"start_delay must be >= 0 s, got {start_delay}")
        self.start_delay = start_delay
        self.gait3 = gait3 or Gait3Settings()
        self.cycles = cycles
        self.pd = PDController(gains)
        self._pending = gait
        self._schedule: _Schedule | None = None
        make_gait(gait, cycles=cycles, gait3=self.gait3)  # validate now, not at first tick

    @property
    def gait_name(self) -> str:
        return self._schedule.gait.name if self._schedule else self._pending

    @property
    def gait(self) -> Gait | None:
        return self._schedule.gait if self._schedule else None

    def select(self, name: str, t: float, pose: tuple[float, float],
               *, cycles: int | None = None) -> None:
        """Switch to gait ``name`` at time ``t`` with the legs at ``pose``.

        Raises
        ------
        GaitError
            If the name is unknown (the message lists valid names); the current gait goes on.
        """
        if cycles is not None:
            self.cycles = cycles
        gait = make_gait(name, cycles=self.cycles, gait3=self.gait3, pose=pose)
        self._start(gait, t, pose)

    def request(self, name: str, t: float, pose: tuple[float, float]) -> bool:
        """Select ``name`` unless it is the gait running now (selected, and not finished):
        a selection is a state, so hearing it again (a latched sample reaching two readers,
        the ``gait`` parameter following the topic) changes nothing. Returns whether the
        gait changed; raises GaitError as :meth:`select` does."""
        if name == self.gait_name and not self.finished(t):
            return False
        self.select(name, t, pose)
        return True

    def set_gains(self, gains: PDGains) -> None:
        self.pd = PDController(gains)

    def set_gait3(self, settings: Gait3Settings, t: float, pose: tuple[float, float]) -> None:
        """New Gait 3 parameters; a running Gait 3 restarts with them from ``pose``."""
        self.gait3 = settings
        if self.gait_name == "gait3":
            self.select("gait3", t, pose)

    def set_leg_targets(self, targets: tuple[float, float], t: float) -> None:
        """Move the legs to ``targets`` (rad) and hold them there (``manual`` gait only)."""
        if self.gait_name != "manual":
            raise GaitError(f"leg targets apply to the manual gait, not {self.gait_name!r}")
        if len(targets) != 2 or not all(math.isfinite(v) for v in targets):
            raise GaitError(f"leg targets must be two finite angles, got {targets}")
        current = self.reference(t).position
        gait = make_gait("manual", pose=(float(targets[0]), float(targets[1])))
        self._start(gait, t, current)

    def _start(self, gait: Gait, t: float, pose: tuple[float, float], delay: float = 0.0) -> None:
        transition = None
        start = t + delay
        begin = start
        if max(abs(a - b) for a, b in zip(pose, gait.start_pose, strict=True)) > POSE_TOLERANCE:
            transition = TransitionMove(pose, gait.start_pose, transition_time(pose, gait.start_pose))
            begin = start + transition.duration
        self._schedule = _Schedule(gait, begin, transition, start, (float(pose[0]), float(pose[1])))

    def gait_time(self, t: float) -> float:
        """Seconds since the current gait proper started (negative during the joining move)."""
        return t - self._schedule.begin if self._schedule else 0.0

    def finished(self, t: float) -> bool:
        """True once a finite-cycle gait has returned to rest at its start pose."""
        if self._schedule is None:
            return False
        duration = self._schedule.gait.duration
        return duration is not None and self.gait_time(t) >= duration

    def reference(self, t: float) -> LegReference:
        if self._schedule is None:
            raise GaitError("no gait started yet: call command() or select() first")
        s = self._schedule
        if t < s.transition_begin:
            return LegReference(s.hold)
        if s.transition is not None and t < s.begin:
            return s.transition.reference(t - s.transition_begin)
        return s.gait.reference(t - s.begin)

    def references(self, times: NDArray[np.float64]) -> References:
        """:meth:`reference` at each of ``times`` (rows as :data:`rrrobot_gaits.gaits.References`):
        the whole run's reference at once, the gait's own array arithmetic where it has it.
        Once a gait is started the reference depends on time alone, so a run that never
        selects another gait can be computed ahead (``rrrobot_bringup.closed_loop``)."""
        if self._schedule is None:
            raise GaitError("no gait started yet: call command() or select() first")
        s = self._schedule
        t = np.asarray(times, dtype=np.float64)
        rows = np.empty((len(t), 6))
        holding = t < s.transition_begin
        rows[holding] = (*s.hold, 0.0, 0.0, 0.0, 0.0)
        moving = ~holding & (t < s.begin) if s.transition is not None else np.zeros(len(t), bool)
        if moving.any() and s.transition is not None:
            rows[moving] = sampled(s.transition.reference, t[moving] - s.transition_begin)
        running = ~holding & ~moving
        if running.any():
            rows[running] = s.gait.references(t[running] - s.begin)
        return rows

    def command(
        self, t: float, position: tuple[float, float], velocity: tuple[float, float]
    ) -> tuple[tuple[float, float], LegReference]:
        """Torques (N m) and the reference they track, for the legs' measured state at ``t``.

        The first call starts the configured gait from the measured pose.
        """
        if self._schedule is None:
            gait = make_gait(self._pending, cycles=self.cycles, gait3=self.gait3, pose=position)
            self._start(gait, t, position, self.start_delay)
        reference = self.reference(t)
        return self.pd.compute(reference, position, velocity), reference
