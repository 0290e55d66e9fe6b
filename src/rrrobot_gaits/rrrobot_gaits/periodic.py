"""Periodic gaits given as data: a truncated Fourier series per leg, or keyframes.

These are the shapes a gait file holds (docs/gait-files.md) and the optimiser searches over.

- :class:`FourierGait`: phi_i(t) = mean_i + 2 pi turns_i s(t) / T
  + e(t) sum_k (cos_ik cos(k w t) + sin_ik sin(k w t)), w = 2 pi / T, with the quintic envelope
  e of Gait 3 (0 -> 1 over ``ramp_time``, and back to 0 after the last cycle) and s(t) its
  integral, so the legs leave and return to ``mean`` (plus whole turns) at rest with
  continuous rate and acceleration. Gait 3 is the one-harmonic case without turns, exactly.
- :class:`KeyframeGait`: poses at given times of the cycle, joined by cubic rest-to-rest moves
  (zero rate at every keyframe): the square gaits and ``translate`` are such gaits exactly.

:func:`export_builtin` turns a built-in gait into one of these, with the same reference.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rrrobot_gaits.gaits import (
    Gait,
    GaitError,
    LegReference,
    References,
    SequenceGait,
    SinusoidGait,
    SquareGait,
    _check_cycles,
    cubic_move,
    make_gait,
    ramp_envelopes,
    transition_time,
)

Harmonics = tuple[tuple[float, ...], tuple[float, ...]]
"""Per leg, the coefficients of harmonics 1, 2, ..., K (rad)."""


@dataclass(frozen=True)
class FourierGait(Gait):
    """A truncated Fourier series per leg inside a smooth envelope.

    Parameters
    ----------
    name:
        The gait's name.
    cycle_time:
        The period T, s.
    mean:
        (mean_1, mean_2): the constant terms, rad; the gait starts and ends at rest there.
    cos, sin:
        Per leg, the coefficients of cos(k w t) and sin(k w t), k = 1 .. K, rad (the two legs
        and the two kinds may have different lengths; missing ones are 0).
    ramp_time:
        Envelope ramp at the start and after the last cycle, s.
    cycles:
        Cycles before ramping down, 0 = forever.
    turns:
        Whole turns each leg makes per cycle (a winding gait: the legs rotate on, their speed
        following the envelope); a finite run ends ``turns x cycles`` turns from ``mean``, the
        same pose. Needs ``ramp_time`` <= the period, so the ramps never overlap.
    """

    name: str
    cycle_time: float
    mean: tuple[float, float]
    cos: Harmonics
    sin: Harmonics
    ramp_time: float = 1.0
    cycles: int = 0
    turns: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cycle_time) and self.cycle_time > 0.0):
            raise GaitError(f"period must be > 0 s, got {self.cycle_time}")
        if not (math.isfinite(self.ramp_time) and self.ramp_time > 0.0):
            raise GaitError(f"ramp_time must be > 0 s, got {self.ramp_time}")
        if len(self.mean) != 2 or len(self.cos) != 2 or len(self.sin) != 2:
            raise GaitError("mean, cos and sin need one entry per leg")
        values = (*self.mean, *(c for leg in (*self.cos, *self.sin) for c in leg))
        if not all(math.isfinite(v) for v in values):
            raise GaitError("Fourier coefficients must be finite")
        if len(self.turns) != 2 or not all(isinstance(n, int) and not isinstance(n, bool)
                                           for n in self.turns):
            raise GaitError(f"turns must be two integers, got {self.turns!r}")
        if any(self.turns) and self.ramp_time > self.cycle_time:
            raise GaitError(f"a winding gait needs ramp_time <= period ({self.cycle_time} s), "
                            f"got {self.ramp_time} s")
        _check_cycles(self.cycles)

    @property
    def start_pose(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.mean[0], self.mean[1])

    @property
    def period(self) -> float:
        return self.cycle_time

    @property
    def duration(self) -> float | None:
        return None if self.cycles == 0 else self.cycles * self.cycle_time + self.ramp_time

    def phase_times(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """s(t), the integral of the envelope from 0 (s = t once ramped up; cycles x period at
        the end of a finite run), s."""
        r = self.ramp_time
        ramped = r * _ramp_integrals(t / r)
        if not self.cycles:
            return ramped
        return np.asarray(ramped - r * _ramp_integrals((t - self.cycles * self.cycle_time) / r))

    def reference(self, t: float) -> LegReference:
        row = self.references(np.array([t]))[0]
        return LegReference((float(row[0]), float(row[1])), (float(row[2]), float(row[3])),
                            (float(row[4]), float(row[5])))

    def references(self, times: NDArray[np.float64]) -> References:
        """The reference at each time (the step-by-step loop asks for one at a time, the
        compiled one for the whole run: the same arithmetic, so the same values)."""
        t = np.asarray(times, dtype=np.float64)
        e, de, dde = ramp_envelopes(t, self.ramp_time,
                                    self.cycles * self.cycle_time if self.cycles else None)
        turning = self.phase_times(t) if any(self.turns) else np.zeros(len(t))
        w = 2.0 * math.pi / self.cycle_time
        rows = np.empty((len(t), 6))
        for leg in (0, 1):
            value, rate, acceleration = np.zeros(len(t)), np.zeros(len(t)), np.zeros(len(t))
            for k, c in enumerate(self.cos[leg], start=1):
                kw = k * w
                ck, sk = np.cos(kw * t), np.sin(kw * t)
                value += c * ck
                rate -= c * kw * sk
                acceleration -= c * kw * kw * ck
            for k, sn in enumerate(self.sin[leg], start=1):
                kw = k * w
                ck, sk = np.cos(kw * t), np.sin(kw * t)
                value += sn * sk
                rate += sn * kw * ck
                acceleration -= sn * kw * kw * sk
            spin = 2.0 * math.pi * self.turns[leg] / self.cycle_time
            rows[:, leg] = self.mean[leg] + spin * turning + e * value
            rows[:, 2 + leg] = spin * e + de * value + e * rate
            rows[:, 4 + leg] = spin * de + dde * value + 2.0 * de * rate + e * acceleration
        rows[t <= 0.0] = (*self.start_pose, 0.0, 0.0, 0.0, 0.0)
        return rows


def _ramp_integrals(u: NDArray[np.float64]) -> NDArray[np.float64]:
    """The integral of :func:`rrrobot_gaits.gaits.quintic_ramp` from 0 to each u (the ramp
    clamped: 0 before, 1 after)."""
    inside = np.clip(u, 0.0, 1.0)
    squared = inside * inside
    return np.asarray(np.where(u >= 1.0, u - 0.5, squared * squared * (2.5 - 3.0 * inside + squared)))


@dataclass(frozen=True)
class KeyframeGait(Gait):
    """Poses at times of the cycle joined by cubic rest-to-rest moves (zero rate at each).

    Parameters
    ----------
    name:
        The gait's name.
    cycle_time:
        The period T, s; the last move goes from the last keyframe back to the first at T.
    times:
        Keyframe times in [0, T), strictly increasing, the first 0, s.
    poses:
        (phi1, phi2) at each keyframe, rad.
    cycles:
        Cycles before holding the first pose, 0 = forever.
    """

    name: str
    cycle_time: float
    times: tuple[float, ...]
    poses: tuple[tuple[float, float], ...]
    cycles: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cycle_time) and self.cycle_time > 0.0):
            raise GaitError(f"period must be > 0 s, got {self.cycle_time}")
        if len(self.times) < 2 or len(self.times) != len(self.poses):
            raise GaitError("a keyframe gait needs at least two keyframes, each a time and a pose")
        if self.times[0] != 0.0:
            raise GaitError(f"the first keyframe must be at t = 0, got {self.times[0]}")
        ends = (*self.times, self.cycle_time)
        if not all(a < b for a, b in itertools.pairwise(ends)):
            raise GaitError(f"keyframe times must increase within [0, period = {self.cycle_time}) s")
        if not all(len(p) == 2 and all(math.isfinite(v) for v in p) for p in self.poses):
            raise GaitError("each keyframe pose needs two finite leg angles")
        _check_cycles(self.cycles)

    @property
    def start_pose(self) -> tuple[float, float]:  # type: ignore[override]
        return self.poses[0]

    @property
    def period(self) -> float:
        return self.cycle_time

    def reference(self, t: float) -> LegReference:
        duration = self.duration
        if t <= 0.0 or (duration is not None and t >= duration):
            return LegReference(self.start_pose)
        local = math.fmod(t, self.cycle_time)
        index = max(i for i, begin in enumerate(self.times) if begin <= local)
        end_time = self.times[index + 1] if index + 1 < len(self.times) else self.cycle_time
        start, end = self.poses[index], self.poses[(index + 1) % len(self.poses)]
        move = end_time - self.times[index]
        u = (local - self.times[index]) / move
        m1 = cubic_move(start[0], end[0], u, move)
        m2 = cubic_move(start[1], end[1], u, move)
        return LegReference((m1[0], m2[0]), (m1[1], m2[1]), (m1[2], m2[2]))


def sinusoid_as_fourier(gait: SinusoidGait) -> FourierGait:
    """Gait 3 as a one-harmonic Fourier gait: a sin(w t + b) = a sin b cos w t + a cos b sin w t."""
    a = gait.amplitude
    return FourierGait(
        gait.name, gait.period, gait.offset,
        cos=((a * math.sin(gait.phase[0]),), (a * math.sin(gait.phase[1]),)),
        sin=((a * math.cos(gait.phase[0]),), (a * math.cos(gait.phase[1]),)),
        ramp_time=gait.ramp_time, cycles=gait.cycles)


def _square_keyframes(gait: SquareGait) -> list[tuple[float, tuple[float, float]]]:
    """One cycle of a square gait as (duration of the move that leaves it, pose) pairs."""
    s, e = gait.start, gait.extreme
    poses = ([(s, s), (e, s), (e, e), (s, e)] if gait.first_leg == 1
             else [(s, s), (s, e), (e, e), (e, s)])
    return [(gait.move_time, p) for p in poses]


def _sequence_keyframes(gait: SequenceGait) -> list[tuple[float, tuple[float, float]]]:
    frames: list[tuple[float, tuple[float, float]]] = []
    pose = gait.segments[0][0].start_pose
    for piece, count in (*gait.segments, (gait.segments[0][0], 0)):
        if piece.start_pose != pose:  # SequenceGait's joining move: rest to rest as well
            frames.append((transition_time(pose, piece.start_pose), pose))
        if count == 0:
            break
        if not isinstance(piece, SquareGait):
            raise GaitError(f"a sequence of {type(piece).__name__} has no keyframe form")
        frames.extend(_square_keyframes(piece) * count)
        pose = piece.start_pose
    return frames


def as_keyframes(name: str, frames: Sequence[tuple[float, tuple[float, float]]],
                 cycles: int) -> KeyframeGait:
    """A keyframe gait from (duration of the move that leaves the pose, pose) pairs."""
    times, t = [], 0.0
    for move, _ in frames:
        times.append(t)
        t += move
    return KeyframeGait(name, t, tuple(times), tuple(p for _, p in frames), cycles=cycles)


def export_builtin(name: str, gait: Gait | None = None) -> FourierGait | KeyframeGait:
    """The built-in gait ``name`` (or the given instance of it) as data, with the same reference.

    Raises
    ------
    GaitError
        For ``hold`` and ``manual`` (they have no cycle) and unknown names.
    """
    gait = gait or make_gait(name)
    if isinstance(gait, SinusoidGait):
        return sinusoid_as_fourier(gait)
    if isinstance(gait, SquareGait):
        return as_keyframes(gait.name, _square_keyframes(gait), gait.cycles)
    if isinstance(gait, SequenceGait):
        return as_keyframes(gait.name, _sequence_keyframes(gait), gait.cycles)
    raise GaitError(f"gait {name!r} has no cycle to export (it holds a pose)")


def mirrored(gait: FourierGait | KeyframeGait, name: str, *, swap_legs: bool = False,
             reflect_x: bool = False) -> FourierGait | KeyframeGait:
    """The gait of the robot's mirror image, which moves as the mirror image of the original
    (the symmetries of docs/paper-reproduction.md, exact for the rolling model):

    - ``swap_legs`` (y -> -y): leg 1 does what leg 2 did; base_link velocity (vx, -vy), yaw
      rate negated;
    - ``reflect_x`` (x -> -x): phi -> pi - phi for both legs; velocity (-vx, vy), yaw rate
      negated;
    - both (a half turn about z): velocity (-vx, -vy), the same yaw rate.
    """
    order = (1, 0) if swap_legs else (0, 1)
    sign = -1.0 if reflect_x else 1.0
    offset = math.pi if reflect_x else 0.0

    def pose(p: tuple[float, float]) -> tuple[float, float]:
        return (offset + sign * p[order[0]], offset + sign * p[order[1]])

    if isinstance(gait, FourierGait):
        cos = tuple(tuple(sign * c for c in gait.cos[leg]) for leg in order)
        sin = tuple(tuple(sign * s for s in gait.sin[leg]) for leg in order)
        turns = tuple(int(sign) * gait.turns[leg] for leg in order)
        return FourierGait(name, gait.cycle_time, pose(gait.mean), (cos[0], cos[1]), (sin[0], sin[1]),
                           ramp_time=gait.ramp_time, cycles=gait.cycles, turns=(turns[0], turns[1]))
    return KeyframeGait(name, gait.cycle_time, gait.times, tuple(pose(p) for p in gait.poses),
                        cycles=gait.cycles)
