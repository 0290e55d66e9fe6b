"""A dependency-free progress line on stderr for long commands."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """``update(done, total)`` redraws a bar on a terminal; elsewhere prints every 10 %."""

    def __init__(self, label: str, unit: str = "s", stream: TextIO | None = None,
                 enabled: bool = True) -> None:
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self._tty = self.stream.isatty()
        self._last_decile = -1
        self._start = time.perf_counter()

    def update(self, done: float, total: float) -> None:
        if not self.enabled or total <= 0:
            return
        fraction = min(1.0, done / total)
        if self._tty:
            width = 30
            filled = int(width * fraction)
            elapsed = time.perf_counter() - self._start
            self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                              f"{fraction:5.1%} {done:.1f}/{total:.1f} {self.unit} ({elapsed:.1f} s)")
            self.stream.flush()
        elif int(fraction * 10) > self._last_decile:
            self._last_decile = int(fraction * 10)
            self.stream.write(f"{self.label}: {fraction:.0%} ({done:.1f}/{total:.1f} {self.unit})\n")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()
