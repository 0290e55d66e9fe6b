"""The simulator node's policies, free of ROS: lockstep, the command watchdog, the realtime
loop statistics and command validation. Wall times are arguments (seconds, monotonic).

- :class:`Lockstep`: after publishing the state at t_k the simulator steps only on the
  command stamped t_k; unanswered, the state is sent again (a controller that joined late,
  a lost sample), and an answer that does not come for :attr:`Lockstep.stall_after` seconds
  is a stall to report.
- :class:`CommandWatchdog`: in realtime a command older than ``timeout`` becomes zero torque.
- :class:`LoopStatistics`: period jitter and the fate of commands in bounded memory.
- :func:`command_torques`: a ``joint_commands`` message's efforts, by joint name, or the reason
  it cannot be integrated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rrrobot_msgs_py.names import LEG_JOINTS
from rrrobot_sim.simulation import CommandError


def command_torques(joints: Sequence[str], efforts: Sequence[float]) -> tuple[float, float]:
    """(leg 1, leg 2) torques of a command, N m.

    Raises
    ------
    CommandError
        For unknown or missing joints, names and efforts of different lengths, or
        non-finite efforts; the message says which.
    """
    if len(efforts) != len(joints):
        raise CommandError(f"{len(joints)} joint names but {len(efforts)} efforts")
    unknown = set(joints) - set(LEG_JOINTS)
    if unknown:
        raise CommandError(f"unknown joints {sorted(unknown)}; expected {list(LEG_JOINTS)}")
    by_name = dict(zip(joints, efforts, strict=True))
    missing = [joint for joint in LEG_JOINTS if joint not in by_name]
    if missing:
        raise CommandError(f"command must set both {list(LEG_JOINTS)}, got {list(joints)}")
    torques = (float(by_name[LEG_JOINTS[0]]), float(by_name[LEG_JOINTS[1]]))
    if not all(math.isfinite(t) for t in torques):
        raise CommandError(f"non-finite torque command {torques}")
    return torques


class Lockstep:
    """Which command steps the simulation, when to resend the state, when to call it a stall.

    Parameters
    ----------
    resend_after:
        Wall seconds without an answer before the same state is published again.
    first_resend_after:
        The same before the first answer of a run: discovery takes tens of milliseconds.
    stall_after:
        Wall seconds without an answer after which the loop counts as stalled.
    """

    def __init__(self, *, resend_after: float = 0.5, first_resend_after: float = 0.05,
                 stall_after: float = 2.0) -> None:
        self.resend_after = resend_after
        self.first_resend_after = first_resend_after
        self.stall_after = stall_after
        self.answered_once = False
        self.awaited_ns: int | None = None
        self._published_wall = -math.inf
        self._waiting_since = math.inf

    def published(self, stamp_ns: int, wall: float) -> None:
        """The state at ``stamp_ns`` went out at ``wall`` (first time or resent)."""
        if stamp_ns != self.awaited_ns:
            self._waiting_since = wall
        self.awaited_ns = stamp_ns
        self._published_wall = wall

    def steps_on(self, stamp_ns: int) -> bool:
        """True if a command stamped ``stamp_ns`` answers the awaited state (then step)."""
        if self.awaited_ns is None or stamp_ns != self.awaited_ns:
            return False  # an answer to an older state, or a stray command
        self.answered_once = True
        self.awaited_ns = None
        self._waiting_since = math.inf
        return True

    def resend_due(self, wall: float) -> bool:
        """True if the awaited state should be published again."""
        if self.awaited_ns is None:
            return False
        wait = self.resend_after if self.answered_once else self.first_resend_after
        return wall - self._published_wall >= wait

    def stalled_for(self, wall: float) -> float | None:
        """Seconds the awaited state has gone unanswered, once that exceeds ``stall_after``."""
        waited = wall - self._waiting_since
        return waited if waited >= self.stall_after else None

    def pause(self) -> None:
        """Time stopped: nothing is awaited, so nothing can stall."""
        self.awaited_ns = None
        self._waiting_since = math.inf


class CommandWatchdog:
    """Zero torque for a command older than ``timeout`` wall seconds (realtime mode)."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.trips = 0
        self._received = -math.inf
        self._tripped = False

    def received(self, wall: float) -> None:
        self._received = wall

    def rearm(self, wall: float) -> None:
        """Count from ``wall`` as if a command had come (after a pause or a reset)."""
        self._received = wall
        self._tripped = False

    def age(self, wall: float) -> float:
        """Seconds since the last command, inf before the first."""
        return wall - self._received

    def expired(self, wall: float) -> tuple[bool, bool]:
        """(stale, newly tripped): stale commands give way to zero torque; a trip is counted
        once per stale spell, and not before the first command arrived."""
        stale = self.age(wall) > self.timeout
        newly = stale and not self._tripped and math.isfinite(self._received)
        if newly:
            self.trips += 1
        self._tripped = stale
        return stale, newly


HISTOGRAM_BIN = 1e-5
"""Resolution of the period-jitter histogram, s."""
HISTOGRAM_BINS = 10_000
"""Bins up to 0.1 s; larger deviations land in the last bin (their maximum is kept exactly)."""


class LoopStatistics:
    """Realtime loop period jitter and the fate of each command, in constant memory.

    A command is *dropped* when a newer one replaces it before any step used it, and a step
    is *late* when the newest command it has answers a state older than the previous one.
    Jitter |period - nominal| goes into a fixed histogram, so percentiles cost no sort and
    memory stays flat however long the node runs.
    """

    def __init__(self) -> None:
        self._histogram = np.zeros(HISTOGRAM_BINS, dtype=np.int64)
        self._jitter_max = 0.0
        self._last_tick: float | None = None
        self.ticks = 0
        self.dropped = 0
        self.late = 0
        self.commands = 0
        self._pending = False
        self._latest_stamp = -1
        self._previous_state_ns = -1

    def command_received(self, stamp_ns: int) -> None:
        self.commands += 1
        if self._pending:
            self.dropped += 1
        self._pending = True
        self._latest_stamp = stamp_ns

    def tick(self, wall: float, period: float, state_ns: int) -> None:
        """A step of the loop at ``wall`` s, nominally ``period`` s after the last one."""
        if self._last_tick is not None:
            jitter = abs(wall - self._last_tick - period)
            self._histogram[min(int(jitter / HISTOGRAM_BIN), HISTOGRAM_BINS - 1)] += 1
            self._jitter_max = max(self._jitter_max, jitter)
        if self._previous_state_ns >= 0 and self._latest_stamp < self._previous_state_ns:
            self.late += 1
        self.ticks += 1
        self._last_tick = wall
        self._pending = False
        self._previous_state_ns = state_ns

    def jitter_quantile(self, fraction: float) -> float:
        """Upper edge of the histogram bin holding the ``fraction`` quantile of jitter, s."""
        counts = np.cumsum(self._histogram)
        total = int(counts[-1])
        if total == 0:
            return 0.0
        index = int(np.searchsorted(counts, math.ceil(fraction * total)))
        return min((index + 1) * HISTOGRAM_BIN, self._jitter_max)

    def values(self) -> dict[str, str]:
        return {"period_jitter_p99_ms": f"{self.jitter_quantile(0.99) * 1e3:.4f}",
                "period_jitter_max_ms": f"{self._jitter_max * 1e3:.4f}",
                "ticks": str(self.ticks), "commands": str(self.commands),
                "dropped_commands": str(self.dropped), "late_steps": str(self.late)}
