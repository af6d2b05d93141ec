"""Which teleop commands the cycle obeys: duplicates, the deadman, and what each action asks.

Pure logic for the cycle node: it filters delayed duplicates (sequence and stamp not newer; a
restarted teleop counts from 1 again with newer stamps), refuses motion without the deadman
(abort always passes), and supervises the operation a teleop command started: it stays alive
only while commands keep arriving with the deadman held. Times are the receiver's own clock
(``steady_s``: arrival, so a teleop on another clock cannot fool it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hopper_core.teleop.keys import (
    ACTION_ABORT,
    ACTION_CHARGE,
    ACTION_DISCHARGE,
    ACTION_HOP,
    ACTION_NONE,
    ACTION_RELEASE,
    ACTION_SELF_RIGHT,
    ACTION_STEER,
)

#: teleop action -> cycle operation name (hopper_core.cycle.Operation values)
OPERATIONS = {
    ACTION_STEER: "steer",
    ACTION_CHARGE: "charge",
    ACTION_RELEASE: "release",
    ACTION_HOP: "hop",
    ACTION_DISCHARGE: "discharge",
    ACTION_SELF_RIGHT: "self_right",
}


@dataclass(frozen=True)
class TeleopInput:
    sequence: int
    stamp_s: float  # sender's stamp, only compared with the sender's own earlier stamps
    action: int
    heading_rad: float
    charge_level: float
    deadman: bool


@dataclass(frozen=True)
class Decision:
    """What to do with one command: ``kind`` is "none", "abort", "start" or "refuse"."""

    kind: str
    operation: str = ""
    heading_rad: float = math.nan
    charge_level: float = math.nan
    reason: str = ""


class TeleopArbiter:
    def __init__(self, timeout_s: float) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
        self.timeout_s = timeout_s
        self._last: TeleopInput | None = None
        self._last_arrival_s = -math.inf
        self.supervising = False  # the running operation was started by teleop

    def receive(self, cmd: TeleopInput, steady_s: float, running: str | None) -> Decision:
        """Judge one command arriving at ``steady_s``; ``running`` is the current operation."""
        last = self._last
        if last is not None and cmd.sequence <= last.sequence and cmd.stamp_s <= last.stamp_s:
            return Decision("none", reason="delayed duplicate")
        self._last, self._last_arrival_s = cmd, steady_s
        if cmd.action == ACTION_ABORT:
            return Decision("abort", reason="teleop abort")  # stopping needs no deadman
        if cmd.action == ACTION_NONE:
            return Decision("none")
        operation = OPERATIONS.get(cmd.action)
        if operation is None:
            return Decision("refuse", reason=f"teleop action {cmd.action} unknown")
        if not cmd.deadman:
            return Decision("refuse", reason=f"teleop {operation} refused: deadman not held")
        if running == operation:
            return Decision("none", reason="held key: already running")
        return Decision("start", operation, cmd.heading_rad, cmd.charge_level)

    def started(self) -> None:
        """A teleop command started the running operation: supervise it."""
        self.supervising = True

    def idle(self) -> None:
        """No operation runs any more."""
        self.supervising = False

    def deadman(self, steady_s: float) -> bool:
        """False when a supervised operation lost its operator (deadman up, or silence)."""
        if not self.supervising or self._last is None:
            return True
        return self._last.deadman and steady_s - self._last_arrival_s <= self.timeout_s
