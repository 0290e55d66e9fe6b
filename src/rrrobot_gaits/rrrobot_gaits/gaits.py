"""Leg reference trajectories phi(t), phi_dot(t), phi_ddot(t) for the paper's gaits.

Time is an argument: ``reference(t)`` takes seconds since the gait started. Every gait starts
at rest at its :attr:`Gait.start_pose`; a gait run for a finite number of ``cycles`` ends at
rest at its start pose and holds it.

Square gaits (Sec. 2.3 Table 2, Figs. 10, 13, 15) are four back-to-back 1 s cubic moves with
zero end velocity: first leg start -> extreme, second leg start -> extreme, first leg back,
second leg back; while one leg moves the other dwells. Gait 3 (Table 3) is
phi_i = gamma_i + e(t) a sin(omega t + beta_i) with an envelope e that ramps 0 -> 1 over
``ramp_time`` (and back to 0 over ``ramp_time`` after the last cycle) with zero rate and
acceleration at both ends, so the legs leave and return to the start pose from rest, for any
ramp time and number of cycles.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py.names import GAIT_NAMES
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER

HALF_PI = math.pi / 2
QUARTER_PI = math.pi / 4
_GAIT3_DEFAULTS: dict[str, Any] = {
    name: (tuple(GAIT_CONTROLLER[name].default) if name in ("phase", "offset")
           else GAIT_CONTROLLER[name].default)
    for name in ("amplitude", "frequency", "phase", "offset", "ramp_time")}
"""Gait 3's Table-3 defaults, from the parameter table (their one home)."""


class GaitError(ValueError):
    """An unknown gait name or an out-of-range gait parameter."""


@dataclass(frozen=True)
class LegReference:
    """Reference for both legs: angles (rad), rates (rad/s), accelerations (rad/s^2)."""

    position: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    acceleration: tuple[float, float] = (0.0, 0.0)


References = NDArray[np.float64]
"""A reference sampled at many times: one row per time, columns (position 1, position 2,
velocity 1, velocity 2, acceleration 1, acceleration 2) in rad, rad/s, rad/s^2."""


def reference_rows(reference: LegReference) -> tuple[float, float, float, float, float, float]:
    """One :data:`References` row."""
    return (*reference.position, *reference.velocity, *reference.acceleration)


def sampled(reference: Any, times: NDArray[np.float64]) -> References:
    """``reference(t)`` at each time, one call each: what any gait can do (exact, slower)."""
    rows = np.empty((len(times), 6))
    for k, t in enumerate(times.tolist()):
        rows[k] = reference_rows(reference(t))
    return rows


def _check_cycles(cycles: int) -> int:
    if not isinstance(cycles, int) or cycles < 0:
        raise GaitError(f"cycles must be an integer >= 0 (0 = forever), got {cycles!r}")
    return cycles


# Powers are spelled as products here: numpy's array power and CPython's pow can differ in
# the last bit, and the arrays of Gait.references must equal Gait.reference exactly.

def cubic_move(start: float, end: float, u: float, duration: float) -> tuple[float, float, float]:
    """Cubic rest-to-rest move at normalized time u in [0, 1] lasting ``duration`` s.

    Outside [0, 1] the legs rest at the start or end: no rate, no acceleration. At the ends
    themselves the acceleration is the one-sided value of the move, so a controller sampling
    the first instant of a move already feeds its acceleration forward.
    """
    if u < 0.0:
        return (start, 0.0, 0.0)
    if u > 1.0:
        return (end, 0.0, 0.0)
    delta = end - start
    return (
        start + delta * (3.0 * u * u - 2.0 * u * u * u),
        delta * (6.0 * u - 6.0 * u * u) / duration,
        delta * (6.0 - 12.0 * u) / (duration * duration),
    )


def quintic_ramp(u: float) -> tuple[float, float, float]:
    """Smooth step 10u^3 - 15u^4 + 6u^5 and its first two derivatives in u (clamped)."""
    if u <= 0.0:
        return (0.0, 0.0, 0.0)
    if u >= 1.0:
        return (1.0, 0.0, 0.0)
    return (
        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u),
        30.0 * u * u * ((1.0 - u) * (1.0 - u)),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )


def _quintic_ramps(u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                      NDArray[np.float64]]:
    """:func:`quintic_ramp` at each of ``u``, by the same formulas."""
    inside = (u > 0.0) & (u < 1.0)
    v = np.where(inside, u, 0.0)
    value = np.where(inside, v * v * v * (10.0 - 15.0 * v + 6.0 * v * v), np.where(u >= 1.0, 1.0, 0.0))
    rate = np.where(inside, 30.0 * v * v * ((1.0 - v) * (1.0 - v)), 0.0)
    acceleration = np.where(inside, 60.0 * v * (1.0 - v) * (1.0 - 2.0 * v), 0.0)
    return value, rate, acceleration


class Gait(ABC):
    """A leg reference generator. ``cycles`` = 0 runs forever."""

    name: str
    start_pose: tuple[float, float]
    cycles: int = 0

    @property
    @abstractmethod
    def period(self) -> float | None:
        """Duration of one cycle, s (None for gaits without cycles)."""

    @property
    def duration(self) -> float | None:
        """Time after which the legs rest at the start pose, s (None = never)."""
        if self.cycles == 0 or self.period is None:
            return None
        return self.cycles * self.period

    @abstractmethod
    def reference(self, t: float) -> LegReference:
        """The reference at ``t`` s since the gait started."""

    def references(self, times: NDArray[np.float64]) -> References:
        """:meth:`reference` at each of ``times`` (s since the gait started), as rows.

        This default calls :meth:`reference` once per time; gaits override it with array
        arithmetic giving the same values (the compiled closed loop's whole-run reference).
        """
        return sampled(self.reference, times)


@dataclass(frozen=True)
class SquareGait(Gait):
    """Smoothed square wave between ``start`` and ``extreme`` for both legs.

    Parameters
    ----------
    name:
        Contract name of the gait.
    start, extreme:
        The two leg angles the square wave moves between, rad.
    first_leg:
        1 or 2: the leg that moves first.
    move_time:
        Duration of each of the four moves of a cycle, s.
    cycles:
        Number of cycles, 0 = forever.
    """

    name: str
    start: float
    extreme: float
    first_leg: int = 1
    move_time: float = 1.0
    cycles: int = 0

    def __post_init__(self) -> None:
        if self.first_leg not in (1, 2):
            raise GaitError(f"first_leg must be 1 or 2, got {self.first_leg}")
        if not (math.isfinite(self.move_time) and self.move_time > 0.0):
            raise GaitError(f"move_time must be > 0 s, got {self.move_time}")
        _check_cycles(self.cycles)

    @property
    def start_pose(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.start, self.start)

    @property
    def period(self) -> float:
        return 4.0 * self.move_time

    def reference(self, t: float) -> LegReference:
        duration = self.duration
        if t <= 0.0 or (duration is not None and t >= duration):
            return LegReference(self.start_pose)
        local = math.fmod(t, self.period)
        phase = min(int(local // self.move_time), 3)
        u = (local - phase * self.move_time) / self.move_time
        # Phases 0 and 2 move the first leg out and back, 1 and 3 the second leg; the resting
        # leg is out at the extreme only in the phase right after its own outbound move.
        moving_first = phase in (0, 2)
        outbound = phase in (0, 1)
        a, b = (self.start, self.extreme) if outbound else (self.extreme, self.start)
        pos, vel, acc = cubic_move(a, b, u, self.move_time)
        first_rest = self.extreme if phase == 1 else self.start
        second_rest = self.extreme if phase == 2 else self.start
        if moving_first:
            first = (pos, vel, acc)
            second = (second_rest, 0.0, 0.0)
        else:
            first = (first_rest, 0.0, 0.0)
            second = (pos, vel, acc)
        leg1, leg2 = (first, second) if self.first_leg == 1 else (second, first)
        return LegReference((leg1[0], leg2[0]), (leg1[1], leg2[1]), (leg1[2], leg2[2]))


@dataclass(frozen=True)
class SinusoidGait(Gait):
    """Gait 3 (Table 3): phi_i = offset_i + e(t) amplitude sin(frequency t + phase_i).

    Parameters
    ----------
    amplitude:
        a, rad (same for both legs, as in Table 3).
    frequency:
        omega, rad/s.
    phase:
        (beta_1, beta_2), rad.
    offset:
        (gamma_1, gamma_2), rad: the start ("home") pose.
    ramp_time:
        Envelope ramp duration at the start (and at the end of a finite run), s.
    cycles:
        Number of periods 2 pi / omega before ramping down, 0 = forever.
    """

    name: str = "gait3"
    amplitude: float = _GAIT3_DEFAULTS["amplitude"]
    frequency: float = _GAIT3_DEFAULTS["frequency"]
    phase: tuple[float, float] = _GAIT3_DEFAULTS["phase"]
    offset: tuple[float, float] = _GAIT3_DEFAULTS["offset"]
    ramp_time: float = _GAIT3_DEFAULTS["ramp_time"]
    cycles: int = 0

    def __post_init__(self) -> None:
        values = (self.amplitude, self.frequency, *self.phase, *self.offset, self.ramp_time)
        if not all(math.isfinite(v) for v in values):
            raise GaitError("gait3 parameters must be finite")
        if not 0.0 <= self.amplitude <= math.pi:
            raise GaitError(f"amplitude must be in [0, pi] rad, got {self.amplitude}")
        if self.frequency <= 0.0:
            raise GaitError(f"frequency must be > 0 rad/s, got {self.frequency}")
        if self.ramp_time <= 0.0:
            raise GaitError(f"ramp_time must be > 0 s, got {self.ramp_time}")
        if len(self.phase) != 2 or len(self.offset) != 2:
            raise GaitError("phase and offset need one value per leg")
        _check_cycles(self.cycles)

    @property
    def start_pose(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.offset[0], self.offset[1])

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.frequency

    @property
    def duration(self) -> float | None:
        return None if self.cycles == 0 else self.cycles * self.period + self.ramp_time

    def envelope(self, t: float) -> tuple[float, float, float]:
        """e(t), e_dot(t), e_ddot(t): the product of a ramp up from 0 over [0, r] and, in a
        finite run, a ramp down to 0 over [T, T + r] (T = cycles x period, r = ramp_time).

        Where the ramps do not overlap (T >= r) the product is one ramp or the other; where
        they do (a short run, a long ramp) it still starts and ends at rest with continuous
        rate and acceleration, instead of jumping from the unfinished ramp up to 1.
        """
        r = self.ramp_time
        up, d_up, dd_up = quintic_ramp(t / r)
        if not self.cycles:
            return (up, d_up / r, dd_up / (r * r))
        q, dq, ddq = quintic_ramp((t - self.cycles * self.period) / r)
        down, d_down, dd_down = 1.0 - q, -dq, -ddq
        return (up * down, (d_up * down + up * d_down) / r,
                (dd_up * down + 2.0 * d_up * d_down + up * dd_down) / (r * r))

    def references(self, times: NDArray[np.float64]) -> References:
        """:meth:`reference` at each time, by the same formulas on arrays."""
        t = np.asarray(times, dtype=np.float64)
        r = self.ramp_time
        up, d_up, dd_up = _quintic_ramps(t / r)
        if not self.cycles:
            e, de, dde = up, d_up / r, dd_up / (r * r)
        else:
            q, dq, ddq = _quintic_ramps((t - self.cycles * self.period) / r)
            down, d_down, dd_down = 1.0 - q, -dq, -ddq
            e = up * down
            de = (d_up * down + up * d_down) / r
            dde = (dd_up * down + 2.0 * d_up * d_down + up * dd_down) / (r * r)
        a, w = self.amplitude, self.frequency
        rows = np.empty((len(t), 6))
        for leg, (beta, gamma) in enumerate(zip(self.phase, self.offset, strict=True)):
            s, c = np.sin(w * t + beta), np.cos(w * t + beta)
            rows[:, leg] = gamma + e * a * s
            rows[:, 2 + leg] = de * a * s + e * a * w * c
            rows[:, 4 + leg] = dde * a * s + 2.0 * de * a * w * c - e * a * w * w * s
        rows[t <= 0.0] = (*self.start_pose, 0.0, 0.0, 0.0, 0.0)
        return rows

    def reference(self, t: float) -> LegReference:
        if t <= 0.0:
            return LegReference(self.start_pose)
        e, de, dde = self.envelope(t)
        a, w = self.amplitude, self.frequency
        legs = []
        for beta, gamma in zip(self.phase, self.offset, strict=True):
            s, c = math.sin(w * t + beta), math.cos(w * t + beta)
            legs.append((
                gamma + e * a * s,
                de * a * s + e * a * w * c,
                dde * a * s + 2.0 * de * a * w * c - e * a * w * w * s,
            ))
        return LegReference(
            (legs[0][0], legs[1][0]), (legs[0][1], legs[1][1]), (legs[0][2], legs[1][2])
        )


@dataclass(frozen=True)
class HoldGait(Gait):
    """Keep the legs at ``pose`` (the pose they had when the gait was selected)."""

    pose: tuple[float, float] = (0.0, 0.0)
    name: str = "hold"
    cycles: int = 0

    @property
    def start_pose(self) -> tuple[float, float]:  # type: ignore[override]
        return self.pose

    @property
    def period(self) -> None:
        return None

    def reference(self, t: float) -> LegReference:
        return LegReference(self.pose)

    def references(self, times: NDArray[np.float64]) -> References:
        rows = np.zeros((len(times), 6))
        rows[:, :2] = self.pose
        return rows


@dataclass(frozen=True)
class TransitionMove:
    """Rest-to-rest cubic move of both legs together from one pose to another."""

    start: tuple[float, float]
    end: tuple[float, float]
    duration: float

    def reference(self, t: float) -> LegReference:
        u = t / self.duration
        m1 = cubic_move(self.start[0], self.end[0], u, self.duration)
        m2 = cubic_move(self.start[1], self.end[1], u, self.duration)
        return LegReference((m1[0], m2[0]), (m1[1], m2[1]), (m1[2], m2[2]))


def transition_time(start: Sequence[float], end: Sequence[float], max_rate: float = 1.0) -> float:
    """Duration of a cubic move whose peak rate (1.5 x mean) is at most ``max_rate`` rad/s."""
    distance = max(abs(e - s) for s, e in zip(start, end, strict=True))
    return max(0.0, 1.5 * distance / max_rate)


@dataclass(frozen=True)
class SequenceGait(Gait):
    """Gaits run one after another, joined by rest-to-rest moves between their start poses.

    Each segment is (gait, cycles). The joining moves go both legs together along a straight
    line in shape space and the sequence returns along the same lines, so in the yaw model
    (where net yaw is a line integral over the shape path) they add nothing net.
    """

    name: str
    segments: tuple[tuple[Gait, int], ...]
    cycles: int = 0
    _timeline: tuple[tuple[float, Gait | TransitionMove], ...] = field(init=False, repr=False)
    _period: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.segments:
            raise GaitError("a sequence needs at least one segment")
        _check_cycles(self.cycles)
        timeline: list[tuple[float, Gait | TransitionMove]] = []
        t = 0.0
        pose = self.segments[0][0].start_pose
        for gait, count in (*self.segments, (self.segments[0][0], 0)):
            if gait.start_pose != pose:
                move = TransitionMove(pose, gait.start_pose, transition_time(pose, gait.start_pose))
                timeline.append((t, move))
                t += move.duration
            if count == 0:
                break
            if gait.period is None:
                raise GaitError(f"gait {gait.name!r} has no cycles and cannot be sequenced")
            segment = replace(gait, cycles=count)  # type: ignore[type-var]
            timeline.append((t, segment))
            t += segment.duration or 0.0
            pose = gait.start_pose
        object.__setattr__(self, "_timeline", tuple(timeline))
        object.__setattr__(self, "_period", t)

    @property
    def start_pose(self) -> tuple[float, float]:  # type: ignore[override]
        return self.segments[0][0].start_pose

    @property
    def period(self) -> float:
        return self._period

    def reference(self, t: float) -> LegReference:
        duration = self.duration
        if t <= 0.0 or (duration is not None and t >= duration):
            return LegReference(self.start_pose)
        local = math.fmod(t, self._period)
        begin, piece = self._timeline[0]
        for entry_begin, entry in self._timeline:
            if entry_begin > local:
                break
            begin, piece = entry_begin, entry
        return piece.reference(local - begin)


# -- the contract's gait names ---------------------------------------------------------------

SQUARE_GAITS = {
    # name: (start, extreme, first leg)
    "yaw_bracket": (0.0, HALF_PI, 1),
    "gait1": (0.0, QUARTER_PI, 1),
    "gait1_prime": (0.0, QUARTER_PI, 2),
    "gait2": (HALF_PI, math.pi, 1),
    "gait2_prime": (math.pi, HALF_PI, 1),
}
if set(GAIT_NAMES) != {*SQUARE_GAITS, "gait3", "translate", "hold", "manual"}:
    raise ImportError("rrrobot_gaits.make_gait and the contract's GAIT_NAMES disagree")

TRANSLATE_ROUNDS = 2
"""Rounds per Table-1 phase of :func:`translate_gait`; each round is two bracket cycles."""


def bracket(first_leg: int, extreme: float) -> SquareGait:
    """A Lie-bracket square gait from (0, 0): legs 0 <-> ``extreme`` with ``first_leg`` first."""
    return SquareGait(f"bracket_leg{first_leg}_{extreme:+.3f}", 0.0, extreme, first_leg)


def translate_gait(cycles: int = 0) -> SequenceGait:
    """The roll/yaw sequence of Table 1 (+roll, +yaw, -roll, -yaw), from yaw_bracket variants.

    The model has two reflection symmetries (no gravity): y -> -y swaps the legs and negates
    roll and yaw; z -> -z maps phi -> -phi and negates roll only. So if ``yaw_bracket`` (leg 1
    first, 0 <-> pi/2) yields (r, y) per cycle, its mirror images yield (-r, -y), (-r, y) and
    (r, -y), and pairing cycles cancels one component to first order:

    - +roll: bracket(leg 1, +pi/2) then bracket(leg 2, -pi/2)  -> (2r, 0)
    - +yaw:  bracket(leg 2, +pi/2) then bracket(leg 2, -pi/2)  -> (0, -2y)
    - -roll: bracket(leg 2, +pi/2) then bracket(leg 1, -pi/2)  -> (-2r, 0)
    - -yaw:  bracket(leg 1, +pi/2) then bracket(leg 1, -pi/2)  -> (0, 2y)

    The signs hold for docs/interface.md's conventions, where r > 0 and y < 0 (see
    docs/paper-reproduction.md). All four pairs start and end at (0, 0) at rest, so no joining
    moves are needed. Each phase runs its pair ``TRANSLATE_ROUNDS`` times, in palindromic
    order (A B, B A, ...), which cancels the second-order (commutator) drift of the unwanted
    axis that a plain repetition accumulates.
    """
    up1, down1 = bracket(1, HALF_PI), bracket(1, -HALF_PI)
    up2, down2 = bracket(2, HALF_PI), bracket(2, -HALF_PI)
    phases = ((up1, down2), (up2, down2), (up2, down1), (up1, down1))
    segments = tuple(
        (gait, 1)
        for first, second in phases
        for round_index in range(TRANSLATE_ROUNDS)
        for gait in ((first, second) if round_index % 2 == 0 else (second, first))
    )
    return SequenceGait("translate", segments, cycles=cycles)


@dataclass(frozen=True, kw_only=True)
class Gait3Settings:
    """Gait 3 parameters (Table 3 defaults), as the ``gait3`` ROS parameters set them."""

    amplitude: float = _GAIT3_DEFAULTS["amplitude"]
    frequency: float = _GAIT3_DEFAULTS["frequency"]
    phase: tuple[float, float] = _GAIT3_DEFAULTS["phase"]
    offset: tuple[float, float] = _GAIT3_DEFAULTS["offset"]
    ramp_time: float = _GAIT3_DEFAULTS["ramp_time"]



def make_gait(
    name: str,
    *,
    cycles: int = 0,
    gait3: Gait3Settings | None = None,
    pose: tuple[float, float] = (0.0, 0.0),
) -> Gait:
    """Build the gait called ``name`` (one of :data:`GAIT_NAMES`).

    ``pose`` is where ``hold`` and ``manual`` keep the legs until told otherwise.

    Raises
    ------
    GaitError
        For an unknown name (the message lists the valid ones) or a bad parameter.
    """
    _check_cycles(cycles)
    if name in SQUARE_GAITS:
        start, extreme, first = SQUARE_GAITS[name]
        return SquareGait(name, start, extreme, first, cycles=cycles)
    if name == "gait3":
        s = gait3 or Gait3Settings()
        return SinusoidGait(amplitude=s.amplitude, frequency=s.frequency, phase=s.phase,
                            offset=s.offset, ramp_time=s.ramp_time, cycles=cycles)
    if name == "translate":
        return translate_gait(cycles)
    if name in ("hold", "manual"):
        return HoldGait(pose=pose, name=name)
    raise GaitError(f"unknown gait {name!r}; valid gaits: {', '.join(GAIT_NAMES)}")


DEFAULT_CYCLES = {"gait3": 80, "translate": 1}
"""Cycles a run takes when none are asked for: Gait 3's 80 are the paper's Sec. 4 run, one
``translate`` is the whole Table-1 sequence; every other cyclic gait runs 10 (its figures)."""


def default_cycles(name: str) -> int:
    """Cycles of a run of gait ``name`` when none are given; 0 (forever) for hold and manual."""
    if name in ("hold", "manual"):
        return 0
    return DEFAULT_CYCLES.get(name, 10)
