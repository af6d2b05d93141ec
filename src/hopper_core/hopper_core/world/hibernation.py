"""The board's outputs in the simulated world: the power cut and the heater, on both faces.

Topic face: the sim node stands in for the board link, so :class:`BoardSleep` is the board's
firmware there: it takes a HIBERNATE (:class:`~hopper_core.robot.board.WakeSettings`, judged
by the board emulator's own rules, :func:`~hopper_core.devices.board.hibernate_status` and
:class:`~hopper_core.devices.board.Hibernation`, in volts instead of the wake channel's
counts, and refused with the same :class:`~hopper_core.drivers.board_link.BoardRefusedError`, so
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
from dataclasses import dataclass

from hopper_core.devices.board import (
    HibernateRule,
    Hibernation,
    HibState,
    WakeCause,
    hibernate_status,
)
from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.drivers.board_link import BoardRefusedError
from hopper_core.protocol.hopperlink import AckStatus
from hopper_core.robot.board import DigitalOutput, WakeSettings
from hopper_core.world.hopper import HopperWorld

_POWER_CUT = int(DigitalOutput.POWER_CUT)
_HEATER = int(DigitalOutput.HEATER)


class SleepState(enum.Enum):
    """Where the stand-in board is in a hibernation (the emulator's ``HibState``)."""

    AWAKE = "awake"
    GRACE = "grace"  # acknowledged; the companion shuts down until the cut
    ASLEEP = "asleep"  # the companion computer and the servos are cut off


_SLEEP_STATE = {
    HibState.AWAKE: SleepState.AWAKE,
    HibState.GRACE: SleepState.GRACE,
    HibState.ASLEEP: SleepState.ASLEEP,
}


@dataclass(frozen=True)
class SleepEvent:
    """A change of :class:`BoardSleep`'s state: what and when (sim s), and why."""

    state: SleepState
    time_s: float
    why: str


class BoardSleep:
    """The topic face's board firmware for HIBERNATE and the wake; see the module docstring.
    The rules are the board emulator's :class:`~hopper_core.devices.board.Hibernation` and
    :func:`~hopper_core.devices.board.hibernate_status`, judged in volts."""

    def __init__(self) -> None:
        self.rules = Hibernation()
        self.settings: WakeSettings | None = None

    @property
    def state(self) -> SleepState:
        return _SLEEP_STATE[self.rules.state]

    @property
    def cut(self) -> bool:
        """DO_POWER_CUT: the companion computer and the servos are off."""
        return self.rules.state is HibState.ASLEEP

    @property
    def cut_at_s(self) -> float:
        """GRACE: when the cut comes (inf otherwise)."""
        return self.rules.cut_at_s

    @property
    def asleep_since_s(self) -> float:
        return self.rules.asleep_at_s

    @property
    def hibernations(self) -> int:
        return self.rules.hibernations

    @property
    def wakes(self) -> int:
        return self.rules.wakes

    @property
    def wake_cause(self) -> str:
        """'light', 'timer' or 'hello'; '' before the first wake."""
        cause = self.rules.wake_cause
        return "" if cause is WakeCause.NONE else cause.name.lower()

    def request(self, settings: WakeSettings, time_s: float, digital_inputs: int) -> None:
        """A HIBERNATE at ``time_s``: acknowledged (GRACE) or BoardRefusedError, as the board."""
        if self.rules.state is HibState.GRACE:
            return  # already acknowledged: the cut does not move (the board's repeat rule)
        rule = HibernateRule(
            by_light=settings.by_light,
            wake_level=settings.wake_above_v,
            hysteresis=settings.hysteresis_v,
            dwell_s=settings.dwell_s,
            wake_after_s=settings.wake_after_s,
            cut_after_s=settings.shutdown_s,
        )
        status = hibernate_status(rule, digital_inputs)
        if status is not AckStatus.OK:
            raise BoardRefusedError(f"board refused: {status.name}", status)
        self.settings = settings
        self.rules.acknowledge(rule, time_s)

    def next_event_s(self) -> float:
        """The next instant (sim s) the state may change by itself: the cut, the timed wake, or
        the end of a running dwell; inf when only a change of light can wake it."""
        return self.rules.next_event_s()

    def update(self, time_s: float, solar_voltage_v: float) -> SleepEvent | None:
        """Judge the rules at ``time_s`` with the panel at ``solar_voltage_v``; the change made."""
        entered = self.rules.step(time_s, solar_voltage_v)
        if entered is HibState.ASLEEP:
            return SleepEvent(SleepState.ASLEEP, time_s, "the cut: companion and servos off")
        if entered is HibState.AWAKE:
            return self._woken(time_s)
        return None

    def wake_by_hello(self, time_s: float) -> SleepEvent | None:
        """A companion that talks is powered (the board's HELLO rule)."""
        if self.rules.wake_by_hello() is None:
            return None
        return self._woken(time_s)

    def _woken(self, time_s: float) -> SleepEvent:
        self.settings = None
        return SleepEvent(SleepState.AWAKE, time_s, f"woken by {self.wake_cause}")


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
