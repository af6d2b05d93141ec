"""The board's outputs in the world: the topic face's stand-in firmware (:class:`BoardSleep`,
the rules of the board emulator) and the wire face's :func:`follow_outputs`; time is the
test's."""

from __future__ import annotations

import random

import pytest
from _world_helpers import table

from hopper_core.devices.board import (
    BoardEmulator,
    HibernateRule,
    Hibernation,
    HibState,
    WakeCause,
    hibernate_status,
)
from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.drivers.board_link import BoardRefusedError
from hopper_core.protocol.hopperlink import AckStatus
from hopper_core.robot import DigitalInput, DigitalOutput, WakeSettings
from hopper_core.world import EmulatedServos, HopperWorld, WorldParams
from hopper_core.world.hibernation import BoardSleep, SleepState, follow_outputs

LIGHT, DARK, DIM = 8.4, 0.0, 6.5  # V: the panel lit, dark, and between the two levels
FREE = int(DigitalInput.FOOT_CONTACT | DigitalInput.UPRIGHT)
HELD = int(DigitalInput.PAWL_ENGAGED | DigitalInput.UPRIGHT)


def asleep(settings: WakeSettings | None = None) -> BoardSleep:
    s = BoardSleep()
    s.request(settings or WakeSettings(shutdown_s=20.0, dwell_s=300.0), 100.0, FREE)
    assert s.state is SleepState.GRACE and s.next_event_s() == pytest.approx(120.0)
    assert s.update(119.9, LIGHT) is None
    event = s.update(120.0, LIGHT)
    assert event is not None and event.state is SleepState.ASLEEP and s.cut
    return s


def test_dusk_is_not_dawn_and_a_dip_restarts_the_dwell() -> None:
    s = asleep()
    assert s.update(1000.0, LIGHT) is None  # light at bedtime: no dark seen yet
    assert s.next_event_s() == float("inf")
    assert s.update(2000.0, DARK) is None
    assert s.update(3000.0, LIGHT) is None  # dawn: the dwell starts
    assert s.next_event_s() == pytest.approx(3300.0)
    assert s.update(3100.0, DIM) is None  # noise between the levels: the dwell goes on
    assert s.update(3200.0, DARK) is None  # a dip to dark: a flicker, the dwell restarts
    assert s.update(3400.0, LIGHT) is None
    assert s.update(3699.0, LIGHT) is None
    event = s.update(3700.0, LIGHT)
    assert event is not None and event.state is SleepState.AWAKE
    assert s.wake_cause == "light" and not s.cut and s.wakes == 1


def test_the_timer_wakes_it_and_a_repeat_does_not_move_the_cut() -> None:
    s = BoardSleep()
    timed = WakeSettings(by_light=False, wake_after_s=600.0, shutdown_s=10.0)
    s.request(timed, 0.0, FREE)
    s.request(timed, 5.0, FREE)  # a repeat (a lost ACK): the cut stays at 10 s
    assert s.next_event_s() == pytest.approx(10.0)
    s.update(10.0, DARK)
    assert s.next_event_s() == pytest.approx(610.0)
    assert s.update(609.0, LIGHT) is None
    event = s.update(610.0, DARK)
    assert event is not None and s.wake_cause == "timer"


def test_a_held_spring_is_unsafe_as_the_board_says() -> None:
    s = BoardSleep()
    held = int(DigitalInput.PAWL_ENGAGED | DigitalInput.UPRIGHT)
    with pytest.raises(BoardRefusedError) as e:
        s.request(WakeSettings(), 0.0, held)
    assert e.value.status is AckStatus.UNSAFE and s.state is SleepState.AWAKE
    s.request(WakeSettings(), 0.0, held | int(DigitalInput.NUT_RETRACTED))  # at its preload stop
    assert s.state is SleepState.GRACE


def test_the_wire_face_obeys_the_boards_cut_and_heater() -> None:
    t = table()
    bus = ServoBusEmulator(t.ids, random.Random(0))
    world = HopperWorld(t, EmulatedServos(bus, t), params=WorldParams(heater_power_w=1.0))
    board = BoardEmulator(random.Random(0))
    board.outputs = int(DigitalOutput.POWER_CUT)
    assert follow_outputs(world, board.outputs, bus)
    assert world.power_cut and not any(s.plugged for s in bus.servos.values())
    assert not world.heater_on  # 20 degC: the board's thermostat keeps it off, and so the world
    board.outputs |= int(DigitalOutput.HEATER)
    assert not follow_outputs(world, board.outputs, bus)  # the cut did not change
    assert world.heater_on
    load0, heater0 = world.load_j, world.heater_j
    world.rest(600.0, 60.0)
    assert world.heater_j - heater0 == pytest.approx(600.0, rel=1e-6)  # 1 W for 600 s
    # Cut, the board alone draws its sleep power.
    assert world.load_j - load0 == pytest.approx(world.params.sleep_power_w * 600.0, rel=1e-6)
    board.outputs = 0
    assert follow_outputs(world, board.outputs, bus)
    assert not world.power_cut and not world.heater_on
    assert all(s.plugged and s.power_cycles == 1 for s in bus.servos.values())
    # None hands the heater back to the world's own thermostat (the board's thresholds).
    world.set_heater(None)
    assert not world.heater_on


def test_both_faces_judge_one_set_of_rules() -> None:
    """The topic face's BoardSleep and the wire emulator share Hibernation and
    hibernate_status (the board's rules), each in its own units: volts there, counts here."""
    sleep = asleep(WakeSettings(shutdown_s=20.0, dwell_s=300.0, wake_after_s=5000.0))
    assert type(sleep.rules) is Hibernation
    board = BoardEmulator(random.Random(0))
    assert type(board.hibernation) is Hibernation
    counts = Hibernation()
    counts.acknowledge(HibernateRule(True, 700, 100, 300.0, 5000.0, 20.0), 100.0)
    assert counts.step(120.0, 1000) is HibState.ASLEEP
    # The same light, in volts for the one and counts for the other: the same changes.
    for t, volts, raw in [(1000.0, DARK, 0), (3000.0, LIGHT, 900), (3200.0, DIM, 650)]:
        assert sleep.update(t, volts) is None and counts.step(t, raw) is None
        assert sleep.next_event_s() == counts.next_event_s()
    assert counts.next_event_s() == 3300.0  # the dwell from the dawn, before the timer
    event = sleep.update(3300.0, LIGHT)
    assert event is not None and counts.step(3300.0, 900) is HibState.AWAKE
    assert sleep.wake_cause == "light" and counts.wake_cause is WakeCause.LIGHT


@pytest.mark.parametrize(
    ("rule", "inputs", "status"),
    [
        (HibernateRule(True, 7.0, 1.0, 0.5, 0.0, 20.0), HELD, AckStatus.BAD_VALUE),  # dwell
        (HibernateRule(True, 7.0, 8.0, 300.0, 0.0, 20.0), FREE, AckStatus.BAD_VALUE),  # crossed
        (HibernateRule(False, 7.0, 1.0, 300.0, 0.0, 20.0), FREE, AckStatus.BAD_VALUE),  # no wake
        (HibernateRule(False, 7.0, 1.0, 300.0, 1.0, 60.5), FREE, AckStatus.BAD_VALUE),  # grace
        (HibernateRule(False, 7.0, 1.0, 0.0, 1.0, 60.0), HELD, AckStatus.UNSAFE),
        (HibernateRule(True, 7.0, 1.0, 1.0, 0.0, 0.0), FREE, AckStatus.OK),
    ],
)
def test_the_boards_answer_to_a_hibernate(
    rule: HibernateRule, inputs: int, status: AckStatus
) -> None:
    """A value the board cannot use is BAD_VALUE before a held spring is UNSAFE."""
    assert hibernate_status(rule, inputs) is status
    assert hibernate_status(rule, inputs, level_range=(1, 1023)) is status
