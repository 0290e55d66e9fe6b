"""Time policies shared by the nodes and the offline runner; times are arguments (ns of sim time).

``RateLimiter`` decides which samples of a stream to act on at most ``rate`` times per
second; ``TimeJump`` notices a clock that went backwards (a restarted simulator, a replayed
or looped bag), which every consumer of sim time must treat as a new run rather than as a
sample to refuse or to skip.
"""

from __future__ import annotations

NANOSECONDS = 1_000_000_000
RATE_SLACK_NS = 1_000
"""Samples closer than one period by at most this much still count as a period apart, so a
stream at exactly the limiting rate is not thinned by rounding."""


class RateLimiter:
    """Accepts a sample at most every 1/``rate`` seconds of sample time."""

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self.reset()

    @property
    def rate(self) -> float:
        """Largest accepted rate, Hz."""
        return self._rate

    @rate.setter
    def rate(self, value: float) -> None:
        if not value > 0.0:
            raise ValueError(f"rate must be > 0 Hz, got {value}")
        self._rate = float(value)
        self._period_ns = NANOSECONDS / self._rate

    def reset(self) -> None:
        """Forget the last accepted sample: the next one is accepted."""
        self.last_ns: int | None = None

    def due(self, stamp_ns: int) -> bool:
        """True if a sample at ``stamp_ns`` is a period after the last accepted one."""
        return self.last_ns is None or stamp_ns - self.last_ns >= self._period_ns - RATE_SLACK_NS

    def accept(self, stamp_ns: int) -> bool:
        """Like :meth:`due`, and remember the sample as accepted when it is."""
        if self.due(stamp_ns):
            self.last_ns = stamp_ns
            return True
        return False


class TimeJump:
    """Notices time going backwards; the caller resets what it integrated or scheduled."""

    def __init__(self) -> None:
        self.latest_ns: int | None = None
        self.jumps = 0

    def went_back(self, stamp_ns: int) -> bool:
        """True if ``stamp_ns`` is earlier than any time seen since the last jump."""
        jumped = self.latest_ns is not None and stamp_ns < self.latest_ns
        if jumped:
            self.jumps += 1
            self.latest_ns = stamp_ns
        elif self.latest_ns is None or stamp_ns > self.latest_ns:
            self.latest_ns = stamp_ns
        return jumped
