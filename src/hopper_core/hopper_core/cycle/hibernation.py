"""When the cycle puts the robot to sleep for the night, and when it is awake again.

The power monitor's energy planner says HIBERNATE when the pack cannot carry the robot awake
to the next light (:mod:`hopper_core.lunar.planner`). The cycle acts on it, not the planner:
only the cycle knows whether the spring is held and whether anything runs. Once the planner
has said HIBERNATE for ``after_s`` of node time without a break (one word is not a night):

1. a held spring is discharged first (the board refuses HIBERNATE while the spring is charged,
   and a robot must not spend the night on 12 J);
2. at rest in IDLE with nothing running, the board is asked to HIBERNATE (``board/hibernate``:
   it cuts the companion computer and the servos ``shutdown_s`` after its ACK and wakes them by
   light);
3. after the ACK the inputs' silence is the board's doing, not a fault; a request is refused
   (the servos have no power); the robot is awake again when the board's link is heard up
   after it was down or silent, or if the board never cut within ``shutdown_s`` and a grace.
   A refusal or no answer is asked again ``retry_s`` later.

On the robot the wake is a new boot: the cycle starts from its durable record. In the
simulator the nodes run on, so the wake is seen here. Pure: times are node seconds passed in.
"""

from __future__ import annotations

import math
from enum import Enum

__all__ = ["Hibernation", "SleepAction", "SleepState"]

#: After the cut should have come (the ACK + shutdown_s), how long a board still heard up means
#: it never cut (s of node time).
NEVER_CUT_GRACE_S = 60.0


class SleepState(Enum):
    AWAKE = "awake"
    DISCHARGING = "discharging"  # a held spring being unloaded before the ask
    ASKED = "asked"  # board/hibernate called, no answer yet
    ASLEEP = "asleep"  # the board acknowledged: the cut is coming or came


class SleepAction(Enum):
    DISCHARGE = "discharge"
    ASK = "ask"


class Hibernation:
    """See the module docstring. ``after_s`` <= 0 turns it off (the cycle never asks)."""

    def __init__(self, after_s: float, retry_s: float, shutdown_s: float) -> None:
        self.after_s = after_s
        self.retry_s = retry_s
        self.shutdown_s = shutdown_s
        self.state = SleepState.AWAKE
        self._said_since_s = math.nan  # when the planner began to say HIBERNATE (node s)
        self._next_try_s = -math.inf
        self._acked_s = math.nan
        self._down_seen = False
        self.words = ""  # the planner's words for the night
        self.asked = 0
        self.wakes = 0

    @property
    def asleep(self) -> bool:
        """The board acknowledged: silence is expected, requests are refused."""
        return self.state is SleepState.ASLEEP

    def on_decision(self, hibernate: bool, words: str, node_s: float) -> None:
        """The planner's latest word: HIBERNATE (with its words) or not."""
        if not hibernate:
            self._said_since_s = math.nan
            if self.state is SleepState.DISCHARGING:
                self.state = SleepState.AWAKE  # the night was called off: the spring stays
            return
        self.words = words
        if math.isnan(self._said_since_s):
            self._said_since_s = node_s

    def step(self, node_s: float, idle: bool, held: bool) -> SleepAction | None:
        """What to do now: discharge a held spring, ask the board, or nothing. ``idle``: at
        rest in IDLE or LOCKED with nothing running; ``held``: the pawl holds a charge."""
        if self.after_s <= 0.0 or self.state in (SleepState.ASKED, SleepState.ASLEEP):
            return None
        due = not math.isnan(self._said_since_s) and node_s - self._said_since_s >= self.after_s
        if not due or not idle or node_s < self._next_try_s:
            return None
        if held:
            if self.state is SleepState.DISCHARGING:
                return None  # asked already: its outcome brings the robot to IDLE
            self.state = SleepState.DISCHARGING
            return SleepAction.DISCHARGE
        self.state = SleepState.ASKED
        self.asked += 1
        return SleepAction.ASK

    def discharge_failed(self, node_s: float) -> None:
        """The discharge before the night did not end in IDLE: tried again after retry_s."""
        self.state = SleepState.AWAKE
        self._next_try_s = node_s + self.retry_s

    def answered(self, ok: bool, node_s: float) -> None:
        """The board's answer to HIBERNATE: acknowledged, or refused / not answered."""
        if ok:
            self.state = SleepState.ASLEEP
            self._acked_s = node_s
            self._down_seen = False
        else:
            self.state = SleepState.AWAKE
            self._next_try_s = node_s + self.retry_s

    def on_board(self, link_up: bool, silent_s: float, node_s: float) -> str:
        """A board report (``silent_s``: how long none had come before it). Asleep, the words
        of the wake once the board is heard up after it was down or silent ("" otherwise)."""
        if not self.asleep:
            return ""
        if not link_up:
            self._down_seen = True
            return ""
        if self._down_seen or silent_s > self.shutdown_s:
            return self._wake("the board is heard again: awake")
        if node_s - self._acked_s > self.shutdown_s + NEVER_CUT_GRACE_S:
            return self._wake(
                f"the board acknowledged HIBERNATE but did not cut within {self.shutdown_s:.0f} s "
                f"+ {NEVER_CUT_GRACE_S:.0f} s: awake"
            )
        return ""

    def _wake(self, words: str) -> str:
        self.state = SleepState.AWAKE
        self._said_since_s = math.nan  # a new night needs the planner's word again
        self.wakes += 1
        return words
