"""The board's outputs in the simulated world: the power cut and the heater, on both faces.

Topic face: the sim node stands in for the board link, so :class:`BoardSleep` is the board's
firmware there: it takes a HIBERNATE (:class:`~hopper_core.robot.board.WakeSettings`, checked
by the rules of :class:`~hopper_core.devices.board.BoardEmulator`'s ``_hibernate`` and refused
with the same :class:`~hopper_core.drivers.board_link.BoardRefusedError`, so
:func:`~hopper_core.drivers.board_link.hibernate_answer` gives the service the driver's words),
cuts ``shutdown_s`` later, and wakes by light (the panel's voltage above the threshold for the
dwell once dark was seen; a dip below the dark level restarts it) or by time. Time is passed
in; the rules are judged at each :meth:`BoardSleep.update` (the world's frames, or each rest
step of a leap, which :meth:`BoardSleep.next_event_s` bounds so no cut or wake is stepped over).

Wire face: the board (the Python emulator or the firmware in simavr) switches its own outputs;
:func:`follow_outputs` makes the world obey them: DO_POWER_CUT sets
:attr:`~hopper_core.world.hopper.HopperWorld.power_cut` and unplugs the emulated servos (they
are unpowered: no answer, torque lost; plugged back they power up at their RAM defaults),
DO_HEATER drives the world's heater.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.drivers.board_link import BoardRefusedError
from hopper_core.protocol.hopperlink import AckStatus
from hopper_core.robot.board import (
    HIBERNATE_MAX_CUT_AFTER_S,
    HIBERNATE_MIN_DWELL_S,
    DigitalOutput,
    WakeSettings,
    spring_safe,
)
from hopper_core.world.hopper import HopperWorld

_POWER_CUT = int(DigitalOutput.POWER_CUT)
_HEATER = int(DigitalOutput.HEATER)


class SleepState(enum.Enum):
    """Where the stand-in board is in a hibernation (the emulator's ``HibState``)."""

    AWAKE = "awake"
    GRACE = "grace"  # acknowledged; the companion shuts down until the cut
    ASLEEP = "asleep"  # the companion computer and the servos are cut off


@dataclass(frozen=True)
class SleepEvent:
    """A change of :class:`BoardSleep`'s state: what and when (sim s), and why."""

    state: SleepState
    time_s: float
    why: str


class BoardSleep:
    """The topic face's board firmware for HIBERNATE and the wake; see the module docstring."""

    def __init__(self) -> None:
        self.state = SleepState.AWAKE
        self.settings: WakeSettings | None = None
        self.cut_at_s = math.inf  # GRACE: when the cut comes
        self.asleep_since_s = math.nan
        self._armed = False  # dark seen since the cut (dusk is not dawn)
        self._lit_since_s: float | None = None
        self.hibernations = 0
        self.wakes = 0
        self.wake_cause = ""

    @property
    def cut(self) -> bool:
        """DO_POWER_CUT: the companion computer and the servos are off."""
        return self.state is SleepState.ASLEEP

    def request(self, settings: WakeSettings, time_s: float, digital_inputs: int) -> None:
        """A HIBERNATE at ``time_s``: acknowledged (GRACE) or BoardRefusedError, as the board."""
        if self.state is SleepState.GRACE:
            return  # already acknowledged: the cut does not move (the board's repeat rule)
        if settings.by_light and settings.dwell_s < HIBERNATE_MIN_DWELL_S:
            raise BoardRefusedError("board refused: BAD_VALUE", AckStatus.BAD_VALUE)
        if not settings.by_light and settings.wake_after_s <= 0.0:
            raise BoardRefusedError("board refused: BAD_VALUE", AckStatus.BAD_VALUE)
        if settings.shutdown_s > HIBERNATE_MAX_CUT_AFTER_S:
            raise BoardRefusedError("board refused: BAD_VALUE", AckStatus.BAD_VALUE)
        if not spring_safe(digital_inputs):
            raise BoardRefusedError("board refused: UNSAFE", AckStatus.UNSAFE)
        self.settings = settings
        self.state = SleepState.GRACE
        self.cut_at_s = time_s + settings.shutdown_s

    def next_event_s(self) -> float:
        """The next instant (sim s) the state may change by itself: the cut, the timed wake, or
        the end of a running dwell; inf when only a change of light can wake it."""
        s = self.settings
        if self.state is SleepState.GRACE:
            return self.cut_at_s
        if self.state is not SleepState.ASLEEP or s is None:
            return math.inf
        due = math.inf
        if s.wake_after_s > 0.0:
            due = self.asleep_since_s + s.wake_after_s
        if self._lit_since_s is not None:
            due = min(due, self._lit_since_s + s.dwell_s)
        return due

    def update(self, time_s: float, solar_voltage_v: float) -> SleepEvent | None:
        """Judge the rules at ``time_s`` with the panel at ``solar_voltage_v``; the change made."""
        s = self.settings
        if s is None or self.state is SleepState.AWAKE:
            return None
        if self.state is SleepState.GRACE:
            if time_s < self.cut_at_s - 1e-9:
                return None
            self.state = SleepState.ASLEEP
            self.asleep_since_s = time_s
            self.hibernations += 1
            self._armed, self._lit_since_s = False, None
            return SleepEvent(SleepState.ASLEEP, time_s, "the cut: companion and servos off")
        if s.wake_after_s > 0.0 and time_s >= self.asleep_since_s + s.wake_after_s - 1e-9:
            return self._wake(time_s, "timer")
        if not s.by_light:
            return None
        if solar_voltage_v < s.wake_above_v - s.hysteresis_v:
            self._armed, self._lit_since_s = True, None
        elif self._armed and self._lit_since_s is None and solar_voltage_v > s.wake_above_v:
            self._lit_since_s = time_s
        if self._lit_since_s is not None and time_s >= self._lit_since_s + s.dwell_s - 1e-9:
            return self._wake(time_s, "light")
        return None

    def wake_by_hello(self, time_s: float) -> SleepEvent | None:
        """A companion that talks is powered (the board's HELLO rule)."""
        if self.state is not SleepState.ASLEEP:
            return None
        return self._wake(time_s, "hello")

    def _wake(self, time_s: float, cause: str) -> SleepEvent:
        self.state = SleepState.AWAKE
        self.settings = None
        self.cut_at_s = math.inf
        self.wakes += 1
        self.wake_cause = cause
        self._lit_since_s = None
        return SleepEvent(SleepState.AWAKE, time_s, f"woken by {cause}")


def follow_outputs(world: HopperWorld, outputs: int, bus: ServoBusEmulator | None = None) -> bool:
    """The wire face: the world (and the emulated servos on ``bus``) obey the board's
    DO_POWER_CUT and DO_HEATER; True when the power cut changed."""
    cut = bool(outputs & _POWER_CUT)
    world.set_heater(bool(outputs & _HEATER))
    if cut == world.power_cut:
        return False
    world.power_cut = cut
    if bus is not None:
        for servo in bus.servos.values():
            if cut:
                bus.unplug(servo)
            else:
                bus.plug(servo)
    return True


__all__ = ["BoardSleep", "SleepEvent", "SleepState", "follow_outputs"]
