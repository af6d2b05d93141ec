"""The night: when the cycle discharges and asks the board to hibernate, and when it is awake.

The rule alone (:class:`Hibernation`, node seconds passed in), then the supervisor on its
simulated world: a held spring discharged, the board asked, silence that is not a fault, the
requests refused while asleep, the wake.
"""

from __future__ import annotations

import math

import pytest
from test_cycle_supervisor import Rig

from hopper_core.cycle import ErrorCode, Operation, Phase
from hopper_core.cycle.hibernation import NEVER_CUT_GRACE_S, Hibernation, SleepAction, SleepState

NIGHT = "hibernate: the pack cannot carry the night awake"


def test_the_planner_must_say_it_without_a_break_before_the_cycle_acts() -> None:
    h = Hibernation(after_s=60.0, retry_s=300.0, shutdown_s=20.0)
    h.on_decision(True, NIGHT, 0.0)
    assert h.step(59.0, idle=True, held=False) is None
    h.on_decision(False, "", 59.5)  # a word of hop breaks it
    h.on_decision(True, NIGHT, 60.0)
    assert h.step(110.0, idle=True, held=False) is None
    assert h.step(120.0, idle=False, held=False) is None  # something runs: not now
    assert h.step(120.0, idle=True, held=False) is SleepAction.ASK
    assert h.state is SleepState.ASKED and h.words == NIGHT
    assert h.step(121.0, idle=True, held=False) is None  # asked once


def test_a_held_spring_is_discharged_first_and_a_failure_waits_for_the_retry() -> None:
    h = Hibernation(60.0, 300.0, 20.0)
    h.on_decision(True, NIGHT, 0.0)
    assert h.step(60.0, idle=True, held=True) is SleepAction.DISCHARGE
    assert h.step(61.0, idle=True, held=True) is None  # its outcome is awaited
    h.discharge_failed(62.0)
    assert h.step(100.0, idle=True, held=True) is None
    assert h.step(362.0, idle=True, held=True) is SleepAction.DISCHARGE
    assert h.step(370.0, idle=True, held=False) is SleepAction.ASK  # discharged: ask


def test_a_refusal_is_asked_again_later_and_off_means_never() -> None:
    h = Hibernation(60.0, 300.0, 20.0)
    h.on_decision(True, NIGHT, 0.0)
    assert h.step(60.0, True, False) is SleepAction.ASK
    h.answered(False, 61.0)
    assert h.state is SleepState.AWAKE and h.step(300.0, True, False) is None
    assert h.step(361.0, True, False) is SleepAction.ASK and h.asked == 2
    off = Hibernation(0.0, 300.0, 20.0)
    off.on_decision(True, NIGHT, 0.0)
    assert off.step(1e6, True, False) is None


def test_asleep_the_board_is_awake_again_when_heard_after_its_silence() -> None:
    h = Hibernation(60.0, 300.0, 20.0)
    h.on_decision(True, NIGHT, 0.0)
    h.step(60.0, True, False)
    h.answered(True, 61.0)
    assert h.asleep
    assert h.on_board(True, 0.05, 70.0) == ""  # the grace before the cut: still up
    assert h.on_board(False, 0.05, 90.0) == ""  # the link goes down with the cut
    assert h.asleep
    assert "awake" in h.on_board(True, 0.05, 40_000.0)
    assert h.state is SleepState.AWAKE and h.wakes == 1
    # A new night needs the planner's word again, after_s of it.
    h.on_decision(True, NIGHT, 40_001.0)
    assert h.step(40_002.0, True, False) is None
    # Silence (no report at all) then a report: awake as well.
    h.step(40_061.0, True, False)
    h.answered(True, 40_062.0)
    assert "awake" in h.on_board(True, 3600.0, 43_662.0)


def test_a_board_that_acknowledged_but_never_cut_is_awake_after_the_grace() -> None:
    h = Hibernation(60.0, 300.0, 20.0)
    h.on_decision(True, NIGHT, 0.0)
    h.step(60.0, True, False)
    h.answered(True, 61.0)
    assert h.on_board(True, 0.05, 61.0 + 20.0 + NEVER_CUT_GRACE_S - 1.0) == ""
    assert "did not cut" in h.on_board(True, 0.05, 61.0 + 20.0 + NEVER_CUT_GRACE_S + 1.0)


def _night(rig: Rig) -> None:
    rig.sup.on_budget(False, rig.t(), NIGHT, math.inf, hibernate=True)


def _asked(rig: Rig) -> bool:
    return any(fx.hibernate is not None for fx in rig.effects)


def test_the_supervisor_discharges_asks_sleeps_without_a_fault_and_wakes() -> None:
    rig = Rig(hibernate_after_s=5.0).ready()
    assert rig.begin(Operation.CHARGE, charge_level=0.5)
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.LOCKED and not rig.sup.ctl.busy, 60.0)
    _night(rig)
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.DISCHARGE, 10.0)  # the spring first
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.IDLE, 60.0)
    # (the budget is re-sent: a silent power monitor would make the energy unknown)
    rig.run_until(lambda: (_night(rig), _asked(rig))[1], 10.0)
    assert rig.world.jumps == []  # discharged, never thrown
    assert [e.args[0] for e in rig.events("hibernation")] == ["asked"]
    rig.sup.on_hibernate_answer(ErrorCode.NONE, "", rig.t())
    rig.apply()
    assert rig.sup.hibernation.asleep
    assert [e.args[0] for e in rig.events("hibernation")] == ["asked", "asleep"]
    # The cut: the board and the servos fall silent. Not a fault; requests are refused.
    rig.inputs_alive = False
    end = rig.steady + 30.0
    rig.run_until(lambda: rig.steady >= end, 31.0)
    assert rig.sup.ctl.phase is Phase.IDLE, rig.sup.ctl.fault_text
    refused = rig.sup.begin(Operation.CHARGE, rig.t(), charge_level=0.3)
    assert refused.code == ErrorCode.ENERGY_LOW and "hibernates" in refused.message
    # A hop goal too, before its heading is checked against a steering servo with no power.
    goal = rig.sup.hop_goal(0.0, 0, 0.5, math.nan, rig.t()).first().result
    assert goal is not None and goal.error_code == ErrorCode.ENERGY_LOW, goal
    assert "hibernates" in goal.error_msg
    # Dawn: the board is heard again; the robot is awake and takes requests.
    rig.inputs_alive = True
    rig.run_until(lambda: not rig.sup.hibernation.asleep, 5.0)
    assert [e.args[0] for e in rig.events("hibernation")] == ["asked", "asleep", "awake"]
    rig.sup.on_budget(True, rig.t(), "", 0.0)
    assert rig.sup.begin(Operation.CHARGE, rig.t(), charge_level=0.3).ok


def test_the_board_is_asked_to_wake_for_the_planners_next_hop_too() -> None:
    """A robot put to sleep by day to charge must wake for its hop: a board cut in daylight
    waits for dark before light can wake it. The planner's time to the next hop is the wake."""
    rig = Rig(hibernate_after_s=1.0).ready()

    def dawn() -> bool:
        rig.sup.on_budget(False, rig.t(), "hibernate: charge asleep", 8640.0, hibernate=True)
        return _asked(rig)

    rig.run_until(dawn, 10.0)
    wake = next(fx.hibernate for fx in rig.effects if fx.hibernate is not None)
    assert wake is not None and wake.by_light
    assert wake.wake_after_s == pytest.approx(8640.0, abs=0.05)  # from the last budget
    # No time from the planner (not in its forecast): by light alone.
    other = Rig(hibernate_after_s=1.0).ready()
    other.run_until(lambda: (_night(other), _asked(other))[1], 10.0)
    night = next(fx.hibernate for fx in other.effects if fx.hibernate is not None)
    assert night is not None and night.wake_after_s == 0.0 and night.by_light


def test_a_refused_hibernation_is_said_and_asked_again_after_the_retry() -> None:
    rig = Rig(hibernate_after_s=1.0, hibernate_retry_s=4.0).ready()
    rig.run_until(lambda: (_night(rig), _asked(rig))[1], 10.0)
    rig.effects.clear()
    rig.sup.on_hibernate_answer(ErrorCode.WRONG_PHASE, "board refused: UNSAFE", rig.t())
    rig.apply()
    assert any("board refused: UNSAFE" in text for text in rig.logs("warning"))
    assert not rig.sup.hibernation.asleep
    start = rig.t().node_s
    rig.run_until(lambda: (_night(rig), _asked(rig))[1], 10.0)
    assert rig.t().node_s - start == pytest.approx(4.0, abs=0.2)


def test_the_night_waits_for_the_hop_under_way() -> None:
    rig = Rig(hibernate_after_s=0.5).ready()
    hop = rig.begin(Operation.HOP, charge_level=0.5, heading_rad=0.0)
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.LOCKED, 60.0)
    _night(rig)  # dusk while it is armed: the hop goes on (the release needs no energy)
    outcome = rig.outcome(hop)
    assert outcome.code is ErrorCode.NONE, outcome
    assert len(rig.world.jumps) == 1  # it flew
    # Nothing was asked while it ran: the ask comes with the hop's end at the earliest.
    ended = next(i for i, fx in enumerate(rig.effects) if fx.outcomes)
    rig.run_until(lambda: (_night(rig), _asked(rig))[1], 10.0)
    asked = next(i for i, fx in enumerate(rig.effects) if fx.hibernate is not None)
    assert asked >= ended and rig.sup.ctl.phase is Phase.IDLE
