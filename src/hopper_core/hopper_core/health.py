"""Topic health: message rate and staleness, computed from times the caller passes in.

The monitor node and the drivers' diagnostics use this to say whether a stream is alive. Pure
logic: every method takes the current time, nothing reads a clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import IntEnum


class Level(IntEnum):
    """Diagnostic level, numerically equal to diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class HealthReport:
    """What a :class:`StreamHealth` says about its stream at one instant."""

    level: Level
    message: str
    count: int
    rate_hz: float  # messages per second over the window; NaN before two arrivals
    age_s: float  # seconds since the latest message; inf before the first


class StreamHealth:
    """Rate and staleness of one message stream.

    ``expected_rate_hz`` is the nominal rate; the stream is WARN below ``warn_fraction`` of it
    and STALE when nothing arrived for ``stale_after_s`` seconds.
    """

    def __init__(
        self,
        expected_rate_hz: float,
        stale_after_s: float,
        warn_fraction: float = 0.5,
        window: int = 50,
    ) -> None:
        if not expected_rate_hz > 0.0 or not math.isfinite(expected_rate_hz):
            raise ValueError(
                f"expected_rate_hz must be a positive number, got {expected_rate_hz!r}"
            )
        if not stale_after_s > 0.0:
            raise ValueError(f"stale_after_s must be positive, got {stale_after_s!r}")
        self.expected_rate_hz = expected_rate_hz
        self.stale_after_s = stale_after_s
        self.warn_fraction = warn_fraction
        self._arrivals: deque[float] = deque(maxlen=max(2, window))
        self.count = 0

    def arrived(self, now_s: float) -> None:
        """Record one message received at ``now_s`` (seconds, monotonic)."""
        self._arrivals.append(now_s)
        self.count += 1

    def report(self, now_s: float) -> HealthReport:
        """Assess the stream at ``now_s``."""
        if not self._arrivals:
            return HealthReport(Level.STALE, "no message yet", 0, math.nan, math.inf)
        age = now_s - self._arrivals[-1]
        rate = math.nan
        if len(self._arrivals) >= 2:
            span = self._arrivals[-1] - self._arrivals[0]
            if span > 0.0:
                rate = (len(self._arrivals) - 1) / span
        if age > self.stale_after_s:
            return HealthReport(
                Level.STALE, f"stale: last message {age:.2f} s ago", self.count, rate, age
            )
        if math.isfinite(rate) and rate < self.warn_fraction * self.expected_rate_hz:
            return HealthReport(
                Level.WARN,
                f"slow: {rate:.1f} Hz, expected {self.expected_rate_hz:.1f} Hz",
                self.count,
                rate,
                age,
            )
        shown = "n/a" if math.isnan(rate) else f"{rate:.1f} Hz"
        return HealthReport(Level.OK, f"ok: {shown}", self.count, rate, age)
