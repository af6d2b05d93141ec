"""Time sources passed into the core.

The core never reads the clock itself: code that needs time takes a :class:`Clock`. Nodes and command-line
tools pass :class:`hopper_core.cli.realtime.SystemClock` or a ROS-clock adapter; tests pass a
:class:`ManualClock`.
"""

from __future__ import annotations

from typing import Protocol


class Clock(Protocol):
    """A monotonic time source in seconds."""

    def monotonic(self) -> float:
        """Return the current time in seconds; never goes backwards."""
        ...


class ManualClock:
    """A clock a test or a simulator advances by hand."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)

    def monotonic(self) -> float:
        return self._now

    def advance(self, dt: float) -> None:
        """Move time forward by ``dt`` seconds (``dt`` >= 0)."""
        if not dt >= 0.0:
            raise ValueError(f"time cannot go backwards (dt={dt!r})")
        self._now += dt
