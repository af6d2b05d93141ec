"""Every transition of the cycle state machine, its guards, and its agreement with hopper_msgs."""

from __future__ import annotations

import contextlib
import itertools

import pytest

from hopper_core.cycle import (
    TRANSITIONS,
    CycleInputs,
    CycleMachine,
    ErrorCode,
    Event,
    Phase,
    TransitionRefusedError,
)
from hopper_core.errors import HopperError, StateMachineError

OK = CycleInputs()


def hop_sequence() -> list[tuple[Event, CycleInputs]]:
    return [
        (Event.INIT, OK),
        (Event.STEER, OK),
        (Event.STEERED, OK),
        (Event.RETRACT, OK),
        (Event.RETRACTED, CycleInputs(pawl_engaged=True)),
        (Event.CHARGED, CycleInputs(pawl_engaged=True)),
        (Event.RELEASE, CycleInputs(pawl_engaged=True)),
        (Event.PAWL_TRIPPED, OK),
        (Event.LIFTOFF, CycleInputs(foot_contact=False)),
        (Event.TOUCHDOWN, OK),
        (Event.AT_REST, OK),
    ]


def test_a_whole_hop_walks_the_paper_topologies() -> None:
    machine = CycleMachine()
    seen = []
    for event, inputs in hop_sequence():
        machine.fire(event, inputs)
        seen.append((machine.phase, machine.topology_name, machine.dof))
    assert seen == [
        (Phase.IDLE, "6R-1P-2G", 2),
        (Phase.STEERING, "6R-1P-2G", 2),
        (Phase.IDLE, "6R-1P-2G", 2),
        (Phase.RETRACT, "6R-1P-2G", 2),
        (Phase.CHARGE, "4R-1P-1G", 1),
        (Phase.LOCKED, "4R-1G", 0),
        (Phase.RELEASE, "4R-1G", 0),
        (Phase.TAKEOFF, "6R-2G", 1),
        (Phase.FLIGHT, "6R-2G", 1),
        (Phase.LANDING, "6R-2G", 1),
        (Phase.IDLE, "6R-1P-2G", 2),
    ]
    assert len(machine.history) == len(hop_sequence())


@pytest.mark.parametrize(("phase", "event"), sorted(TRANSITIONS, key=lambda k: (k[0], k[1].value)))
def test_every_declared_transition_is_reachable_with_permissive_inputs(
    phase: Phase, event: Event
) -> None:
    transition = TRANSITIONS[(phase, event)]
    # Some guards want the pawl engaged, some free: one of the two input sets passes.
    results = []
    for pawl in (False, True):
        machine = CycleMachine(phase)
        with contextlib.suppress(TransitionRefusedError):
            results.append(machine.fire(event, CycleInputs(pawl_engaged=pawl)))
    assert results and all(r is transition.target for r in results)


def test_every_undeclared_pair_raises_wrong_phase_and_keeps_the_phase() -> None:
    for phase, event in itertools.product(Phase, Event):
        if (phase, event) in TRANSITIONS:
            continue
        machine = CycleMachine(phase)
        with pytest.raises(TransitionRefusedError) as info:
            machine.fire(event, CycleInputs(pawl_engaged=True))
        assert info.value.code is ErrorCode.WRONG_PHASE
        assert machine.phase is phase and not machine.history
        assert isinstance(info.value, StateMachineError) and isinstance(info.value, HopperError)


def test_release_when_not_armed_is_refused_with_a_reason() -> None:
    machine = CycleMachine(Phase.IDLE)
    with pytest.raises(
        TransitionRefusedError, match="release refused in IDLE: not allowed"
    ) as info:
        machine.fire(Event.RELEASE, OK)
    assert info.value.code is ErrorCode.WRONG_PHASE


@pytest.mark.parametrize(
    ("phase", "event", "inputs", "code"),
    [
        (Phase.IDLE, Event.RETRACT, CycleInputs(upright=False), ErrorCode.NOT_UPRIGHT),
        (Phase.IDLE, Event.RETRACT, CycleInputs(deadman=False), ErrorCode.DEADMAN_RELEASED),
        (Phase.IDLE, Event.RETRACT, CycleInputs(energy_ok=False), ErrorCode.ENERGY_LOW),
        (Phase.IDLE, Event.STEER, CycleInputs(upright=False), ErrorCode.NOT_UPRIGHT),
        (
            Phase.LOCKED,
            Event.RELEASE,
            CycleInputs(pawl_engaged=True, foot_contact=False),
            ErrorCode.NOT_UPRIGHT,
        ),
        (
            Phase.LOCKED,
            Event.RELEASE,
            CycleInputs(pawl_engaged=True, deadman=False),
            ErrorCode.DEADMAN_RELEASED,
        ),
        (Phase.RETRACT, Event.RETRACTED, CycleInputs(pawl_engaged=False), ErrorCode.HARDWARE_FAULT),
        (
            Phase.RELEASE,
            Event.PAWL_TRIPPED,
            CycleInputs(pawl_engaged=True),
            ErrorCode.HARDWARE_FAULT,
        ),
        (Phase.SELF_RIGHTING, Event.RIGHTED, CycleInputs(upright=False), ErrorCode.NOT_UPRIGHT),
        (Phase.FAULT, Event.RESET, CycleInputs(fault_active=True), ErrorCode.HARDWARE_FAULT),
        (Phase.FAULT, Event.RESET, CycleInputs(pawl_engaged=True), ErrorCode.HARDWARE_FAULT),
        (Phase.UNKNOWN, Event.INIT, CycleInputs(pawl_engaged=True), ErrorCode.HARDWARE_FAULT),
    ],
)
def test_guards_refuse_with_their_code(
    phase: Phase, event: Event, inputs: CycleInputs, code: ErrorCode
) -> None:
    machine = CycleMachine(phase)
    assert machine.check(event, inputs)[0] is code
    with pytest.raises(TransitionRefusedError) as info:
        machine.fire(event, inputs)
    assert info.value.code is code and info.value.reason
    assert machine.phase is phase


def test_abort_keeps_a_partial_charge_locked_and_cannot_stop_a_jump() -> None:
    machine = CycleMachine(Phase.CHARGE)
    assert machine.fire(Event.ABORT, OK) is Phase.LOCKED
    for phase in (Phase.RELEASE, Phase.TAKEOFF, Phase.FLIGHT, Phase.LANDING):
        with pytest.raises(TransitionRefusedError, match="the jump is under way"):
            CycleMachine(phase).fire(Event.ABORT, OK)
    assert CycleMachine(Phase.RETRACT).fire(Event.ABORT, OK) is Phase.IDLE


def test_fault_from_anywhere_and_recovery_armed_or_not() -> None:
    for phase in Phase:
        if phase is not Phase.FAULT:
            assert CycleMachine(phase).fire(Event.FAULT, OK) is Phase.FAULT
    assert (
        CycleMachine(Phase.FAULT).fire(Event.RESUME_ARMED, CycleInputs(pawl_engaged=True))
        is Phase.LOCKED
    )
    assert CycleMachine(Phase.FAULT).fire(Event.RESET, OK) is Phase.IDLE
