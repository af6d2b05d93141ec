"""How often a driver polls: at its full rate while something moves, slower while all rests.

The robot spends most of its day at rest (recharging from the sun between hops); polling the
servo bus and publishing ``servo/states`` at the control rate then buys nothing and costs the
companion computer a wake of every subscriber 50 times a second. :class:`RestPacer` lets a
driver's fast loop keep its period but skip polls while every servo is known to rest and no
command came for ``rest_after_s``. Anything unknown (a servo offline, a NaN speed) counts as
moving: the slow rate is earned by knowledge, never assumed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from hopper_core.errors import CommandError
from hopper_core.robot.servo import ServoReading

#: A servo turning slower than this (rad/s) is at rest (the CDS5500 reports speed in steps of
#: about 0.012 rad/s; a held position reads 0).
REST_SPEED_RAD_S = 0.05


def at_rest(readings: Iterable[ServoReading]) -> bool:
    """Every servo online, not moving, and its speed known and below REST_SPEED_RAD_S."""
    for r in readings:
        if not r.online or r.moving or not (abs(r.velocity) < REST_SPEED_RAD_S):
            return False  # NaN fails the comparison: unknown is not rest
    return True


@dataclass
class RestPacer:
    """Decides at each fast-loop turn whether to poll (times in s on the caller's clock)."""

    rest_period_s: float
    rest_after_s: float = 1.0
    #: A poll this much early still counts as due at rest: the fast loop that asks, woken at
    #: the rest period, may come a little early (its schedule is nominal, the poll's time is
    #: when it ran).
    slack_s: float = 0.0
    _last_poll_s: float = -math.inf
    _busy_until_s: float = -math.inf
    _resting: bool = False

    def __post_init__(self) -> None:
        if not (self.rest_period_s > 0.0 and self.rest_after_s >= 0.0):
            raise CommandError(
                f"rest period {self.rest_period_s!r} s must be > 0 and rest_after_s "
                f"{self.rest_after_s!r} s >= 0"
            )

    @property
    def resting(self) -> bool:
        """True while the last decision was made at rest (for diagnostics)."""
        return self._resting

    def commanded(self, now_s: float) -> None:
        """A command went out: poll at the full rate for at least ``rest_after_s``."""
        self._busy_until_s = max(self._busy_until_s, now_s + self.rest_after_s)

    def due(self, now_s: float, still: bool) -> bool:
        """Poll now? ``still``: the last readings were :func:`at_rest`."""
        self._resting = still and now_s >= self._busy_until_s
        if self._resting and now_s - self._last_poll_s < self.rest_period_s - self.slack_s:
            return False
        self._last_poll_s = now_s
        return True
