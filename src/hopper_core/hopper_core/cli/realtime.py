"""The wall-clock edge of hopper_core.

This module is the one place in the package allowed to read the system clock: command-line
tools (emulators, benchmarks) build a :class:`SystemClock` here and pass it into the core.
"""

from __future__ import annotations

import time


class SystemClock:
    """``time.monotonic`` as a :class:`hopper_core.timebase.Clock`."""

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        """Block for ``seconds`` (>= 0)."""
        if seconds > 0.0:
            time.sleep(seconds)
