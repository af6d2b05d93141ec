"""The supervisor survives its world: internal errors, restarts, unknown charges, dead clocks."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from _world_helpers import table

from hopper_core.cycle import (
    CycleConfig,
    CycleController,
    ErrorCode,
    FaultCode,
    Operation,
    Phase,
    ScrewTurn,
    Sensors,
    TransitionRefusedError,
)
from hopper_core.cycle.persist import (
    CycleRecord,
    UnseenRelease,
    hops_after_restart,
    load,
    position_after_restart,
    save,
)
from hopper_core.errors import CommandError, ConfigError
from hopper_core.params import load_params
from hopper_core.world import nut_stroke_m


def controller() -> CycleController:
    return CycleController(CycleConfig.from_table(table(), nut_stroke_m(load_params())))


def sensors(t: float = 0.0, **kw: object) -> Sensors:
    values: dict[str, object] = dict(
        time_s=t,
        pawl_engaged=False,
        nut_retracted=False,
        nut_extended=True,
        foot_contact=True,
        upright=True,
        screw_velocity_rad_s=0.0,
        steering_rad=0.0,
    )
    values.update(kw)
    return Sensors(**values)  # type: ignore[arg-type]


def test_an_internal_error_holds_safe_latches_and_ends_the_run() -> None:
    ctl = controller()
    ctl.update(sensors())
    ctl.start(Operation.CHARGE, sensors())
    ctl.take_commands()
    hold = ctl.internal_fault("ValueError: math domain error", steering_rad=0.2)
    assert ctl.phase is Phase.FAULT and ctl.fault_code is FaultCode.INTERNAL
    assert "math domain error" in ctl.fault_text
    c = ctl.config
    assert {(sp.id, sp.goal) for sp in hold} == {
        (c.screw_id, 0.0),
        (c.pawl_id, c.pawl_rest_rad),
        (c.righting_id, c.righting_rest_rad),
        (c.steering_id, 0.2),
    }
    assert ctl.outcome is not None and ctl.outcome.code is ErrorCode.HARDWARE_FAULT
    assert not ctl.busy
    # A steering angle that is unknown or implausible is not commanded at all.
    ctl2 = controller()
    hold2 = ctl2.internal_fault("boom", steering_rad=1e308)
    assert c.steering_id not in {sp.id for sp in hold2}


def test_discharge_is_served_from_fault_and_ends_in_idle() -> None:
    ctl = controller()
    ctl.update(sensors(pawl_engaged=True, nut_extended=False))  # armed at start: charge unknown
    assert ctl.phase is Phase.LOCKED and math.isnan(ctl.charge_level)
    ctl.internal_fault("boom")
    ctl.start(Operation.DISCHARGE, sensors(pawl_engaged=True, nut_extended=False))
    assert ctl.phase is Phase.DISCHARGE
    ctl.update(sensors(1.0, pawl_engaged=True, nut_retracted=True, nut_extended=False))
    assert ctl.phase is Phase.IDLE and ctl.outcome is not None
    assert ctl.outcome.code is ErrorCode.NONE


@pytest.mark.parametrize("charge", [math.nan, 0.0])
def test_reset_never_resumes_locked_on_an_unknown_or_unloaded_charge(charge: float) -> None:
    ctl = controller()
    ctl.update(sensors(pawl_engaged=True, nut_extended=False))
    ctl.charge_level = charge
    ctl.internal_fault("boom")
    with pytest.raises(TransitionRefusedError, match="discharge it"):
        ctl.reset(sensors(pawl_engaged=True, nut_extended=False))
    assert ctl.phase is Phase.FAULT


def test_reset_resumes_locked_on_a_known_held_charge() -> None:
    ctl = controller()
    ctl.update(sensors(pawl_engaged=True, nut_extended=False))
    ctl.charge_level = 0.6
    ctl.internal_fault("boom")
    assert ctl.reset(sensors(pawl_engaged=True, nut_extended=False)) is Phase.LOCKED


def test_a_restored_heading_takes_in_the_turn_the_steering_made_while_the_cycle_was_dead() -> None:
    """Killed in STEERING (the fault matrix found it): the servo ran on to the goal the dead
    cycle gave it. The record's servo angle lets the new cycle add that turn; without it the
    heading stayed where the record left it (0.43 rad off in the matrix)."""
    c = controller().config
    ctl = controller()
    ctl.restore(0.0, 1.0, pawl_engaged=False, nut_retracted=False, steering_rad=0.1)
    ctl.update(sensors(steering_rad=0.5))
    expected = math.remainder(1.0 + c.steering_ratio * 0.4, 2 * math.pi)
    assert ctl.heading_rad == pytest.approx(expected)
    assert ctl.steering_seen_rad == 0.5
    # Unknown (an older record) or outside the servo's limits: the heading as saved.
    for bad in (math.nan, c.steering_max_rad + 1.0, math.inf):
        ctl = controller()
        ctl.restore(0.0, 1.0, pawl_engaged=False, nut_retracted=False, steering_rad=bad)
        ctl.update(sensors(steering_rad=0.5))
        assert ctl.heading_rad == pytest.approx(1.0)


def test_a_turn_the_steering_made_while_unheard_is_added_when_it_is_heard_again() -> None:
    """The servo driver killed mid-turn (the fault matrix found it 0.75 rad off): the servo ran
    on while its angle was unknown; the last known angle is kept, so the turn is not lost."""
    c = controller().config
    ctl = controller()
    ctl.update(sensors(steering_rad=0.1))
    ctl.update(sensors(t=0.1, steering_rad=math.nan))  # offline: unknown, not a new start
    ctl.update(sensors(t=0.2, steering_rad=0.5))
    expected = math.remainder(c.steering_ratio * 0.4, 2 * math.pi)
    assert ctl.heading_rad == pytest.approx(expected)


def test_a_hold_with_the_steering_angle_unknown_holds_the_last_known_one() -> None:
    """Aborted while the steering servo is unheard (its driver dead): the safe hold keeps the
    angle last seen, not 0 rad (the node once passed an unknown angle on as 0.0) and not NaN
    (a goal the driver refuses)."""
    ctl = controller()
    ctl.update(sensors(steering_rad=0.3))
    ctl.start(Operation.STEER, sensors(t=0.05, steering_rad=0.3), heading_rad=0.5)
    ctl.take_commands()
    ctl.update(sensors(t=0.1, steering_rad=math.nan))
    ctl.abort(sensors(t=0.15, steering_rad=math.nan), "probe")
    held = {c.id: c.goal for c in ctl.take_commands()}
    assert held[ctl.config.steering_id] == pytest.approx(0.3)


def test_no_heading_is_planned_from_an_unknown_steering_angle() -> None:
    ctl = controller()
    ctl.update(sensors(steering_rad=0.2))  # IDLE
    with pytest.raises(CommandError, match="steering servo's angle is unknown"):
        ctl.start(Operation.STEER, sensors(steering_rad=math.nan), heading_rad=0.5)


def test_a_restored_charge_is_believed_only_if_the_switches_agree() -> None:
    ctl = controller()
    ctl.restore(0.6, 1.0, pawl_engaged=True, nut_retracted=False)
    ctl.update(sensors(pawl_engaged=True, nut_extended=False))
    assert ctl.phase is Phase.LOCKED and ctl.charge_level == pytest.approx(0.6)
    assert ctl.heading_rad == pytest.approx(1.0)
    # The pawl no longer holds anything: the record is stale, nothing is believed.
    ctl = controller()
    ctl.restore(0.6, 0.0, pawl_engaged=False, nut_retracted=False)
    ctl.update(sensors())
    assert ctl.phase is Phase.IDLE and ctl.charge_level == 0.0
    # The nut is at its retracted stop: not a charge of 0.6 whatever the record says.
    ctl = controller()
    ctl.restore(0.6, 0.0, pawl_engaged=True, nut_retracted=True)
    ctl.update(sensors(pawl_engaged=True, nut_retracted=True, nut_extended=False))
    assert ctl.charge_level == 0.0
    # Never starts anything by itself.
    assert not ctl.busy


def test_a_blip_is_not_a_fault_but_persistent_silence_is_judged_on_the_steady_clock() -> None:
    ctl = controller()
    ctl.update(sensors(0.0, steady_s=100.0))
    after = ctl.config.fault_after_s
    # The node clock (a simulator's) stands still; the steady clock runs on.
    ctl.update(sensors(0.0, servos_online=False, steady_s=100.0 + 0.1 * after))
    assert ctl.phase is Phase.IDLE
    ctl.update(sensors(0.0, servos_online=False, steady_s=100.0 + 1.5 * after))
    assert ctl.phase is Phase.FAULT and ctl.fault_code is FaultCode.SERVO_OFFLINE


def test_durable_state_round_trips_with_unknowns(tmp_path: Path) -> None:
    path = tmp_path / "state" / "cycle.json"
    assert load(path) is None
    record = CycleRecord("LOCKED", math.nan, "unknown", 7, 0.5, fault_code=3, fault_text="x")
    save(path, record)
    got = load(path)
    assert got is not None and got.hop_count == 7 and math.isnan(got.charge_level)
    assert json.loads(path.read_text())["charge_level"] is None  # strict JSON, NaN as null
    # A torn temporary from a power cut does not touch the record.
    (path.parent / ".cycle.json.tmp123").write_text('{"schema": "hopper-cyc')
    assert load(path) == got
    path.write_text("{not json")
    with pytest.raises(ConfigError, match="unreadable"):
        load(path)


def test_the_position_resumes_only_if_no_hop_flew_unseen() -> None:
    landed = CycleRecord("IDLE", 0.0, "end stop", 3, 0.2, x_m=2.5, y_m=-0.4, odometry_hop=3)
    assert position_after_restart(landed, hops_after_restart(landed, False)) == (2.5, -0.4)
    # Killed in flight: hop 4 was counted at TAKEOFF, its landing never dead-reckoned.
    flying = CycleRecord("FLIGHT", 0.0, "end stop", 4, 0.2, x_m=2.5, y_m=-0.4, odometry_hop=3)
    assert all(math.isnan(v) for v in position_after_restart(flying, 4))
    # Killed in RELEASE and the spring went: one hop more than the record, position unknown.
    released = CycleRecord("RELEASE", 0.5, "integrated", 3, 0.2, x_m=2.5, y_m=0.0, odometry_hop=3)
    hops = hops_after_restart(released, pawl_engaged=False)
    assert hops == 4 and all(math.isnan(v) for v in position_after_restart(released, hops))
    # A record of an older writer (no odometry_hop) says nothing about where the robot is.
    old = CycleRecord("IDLE", 0.0, "end stop", 2, 0.0)
    assert all(math.isnan(v) for v in position_after_restart(old, 2))


# ----- found by the fault suite (tests/system/test_fault_matrix.py) --------------------------
def test_a_restarted_cycle_stops_what_its_predecessor_left_moving() -> None:
    """A cycle killed in CHARGE left the screw turning; its successor stops it at start-up
    (and puts the pawl servo to rest) instead of letting it run to the end stop."""
    ctl = controller()
    ctl.restore(0.3, 0.0, pawl_engaged=True, nut_retracted=False)
    running = ctl.config.screw_speed_rad_s
    out = ctl.update(sensors(pawl_engaged=True, nut_extended=False, screw_velocity_rad_s=running))
    c = ctl.config
    assert ctl.phase is Phase.LOCKED and not ctl.busy
    assert {(sp.id, sp.goal) for sp in out} >= {
        (c.screw_id, 0.0),
        (c.pawl_id, c.pawl_rest_rad),
    }
    # The record lags a screw that was still running: the charge is unknown, not 0.3 ...
    assert math.isnan(ctl.charge_level)
    with pytest.raises(TransitionRefusedError, match="unknown level"):
        ctl.internal_fault("x")
        ctl.reset(sensors(pawl_engaged=True, nut_extended=False))
    # ... until an end stop says.
    ctl.update(sensors(1.0, pawl_engaged=True, nut_extended=True))
    assert ctl.charge_level == 1.0


def test_a_held_charge_becomes_unknown_when_the_screw_runs_unseen() -> None:
    """The servo driver killed in CHARGE: the screw runs on while its reading is stale, so the
    estimate cannot be believed after a reset (it once resumed LOCKED at 0.377 with 0.495 in
    the spring)."""
    held = dict(pawl_engaged=True, nut_extended=False)
    speed = controller().config.screw_speed_rad_s
    after = controller().config.fault_after_s

    def run(offline_for: float, velocity: float) -> CycleController:
        ctl = controller()
        ctl.update(sensors(0.0, steady_s=0.0, **held))
        ctl.charge_level = 0.3
        t = 0.0
        while t < offline_for:
            t += 0.02
            ctl.update(
                sensors(t, steady_s=t, servos_online=False, screw_velocity_rad_s=velocity, **held)
            )
        ctl.update(sensors(t + 0.02, steady_s=t + 0.02, **held))  # back, the screw freed
        return ctl

    ctl = run(3 * after, speed)  # silent for good with the screw turning
    assert ctl.phase is Phase.FAULT and math.isnan(ctl.charge_level)
    with pytest.raises(TransitionRefusedError, match="unknown level"):
        ctl.reset(sensors(1.0, **held))
    # A blip (shorter than fault_after_s) is no reason to forget the charge.
    ctl = run(0.5 * after, speed)
    assert ctl.phase is Phase.LOCKED and math.isfinite(ctl.charge_level)
    # A screw at rest while its readings were silent has not moved: the charge stays known.
    ctl = run(3 * after, 0.0)
    assert ctl.phase is Phase.FAULT and ctl.charge_level == pytest.approx(0.3)
    assert ctl.reset(sensors(1.0, **held)) is Phase.LOCKED


def test_the_charge_follows_the_screw_in_fault() -> None:
    ctl = controller()
    held = dict(pawl_engaged=True, nut_extended=False)
    ctl.update(sensors(0.0, **held))
    ctl.charge_level = 0.3
    ctl.internal_fault("x")
    speed = ctl.config.screw_speed_rad_s
    ctl.update(sensors(0.0, screw_velocity_rad_s=speed, **held))
    ctl.update(sensors(0.5, screw_velocity_rad_s=speed, **held))
    assert ctl.charge_level == pytest.approx(0.3 + speed * 0.5 / ctl.config.stroke_screw_rad)


def test_a_release_ordered_before_a_restart_is_counted() -> None:
    released = CycleRecord("RELEASE", 0.5, "integrated", 3, 0.0)
    assert hops_after_restart(released, pawl_engaged=False) == 4  # the spring went
    assert hops_after_restart(released, pawl_engaged=True) == 3  # the pawl still holds it
    for phase in ("LOCKED", "TAKEOFF", "FLIGHT", "IDLE"):  # TAKEOFF counted it already
        assert hops_after_restart(CycleRecord(phase, 0.0, "integrated", 3, 0.0), False) == 3


def test_a_release_hidden_by_a_fault_is_counted_once_the_pawl_shows_free() -> None:
    """board_link killed in RELEASE: the spring went as ordered, the cycle faulted before it
    saw TAKEOFF; the hop counts once the respawned link reports the pawl free."""
    watch = UnseenRelease()
    assert not watch.update("RELEASE", pawl_engaged=True, board_live=True)
    assert not watch.update("FAULT", pawl_engaged=True, board_live=False)  # link dead
    assert watch.update("FAULT", pawl_engaged=False, board_live=True)  # back: pawl free
    assert not watch.update("FAULT", pawl_engaged=False, board_live=True)  # once
    # TAKEOFF seen: the node counted it already.
    watch = UnseenRelease()
    watch.update("RELEASE", True, True)
    assert not watch.update("TAKEOFF", False, True)
    assert not watch.update("FLIGHT", False, True)
    # The pawl never tripped: reset resumes LOCKED, no hop.
    watch = UnseenRelease()
    watch.update("RELEASE", True, True)
    assert not watch.update("FAULT", True, True)
    assert not watch.update("LOCKED", True, True)
    assert not watch.update("IDLE", False, True)


def test_a_late_tick_does_not_stretch_the_last_screw_speed() -> None:
    """Found under load: the cycle's tick came 1.3 s late just after LOCKED and integrated the
    charging speed it last heard over the whole wait (0.50 believed 0.78, 0.525 thrown). The
    charge follows the screw's readings over their own stamps instead."""
    ctl = controller()
    held = dict(pawl_engaged=True, nut_extended=False)
    speed = ctl.config.screw_speed_rad_s
    turn = ScrewTurn(max_gap_s=0.4)
    turn.add(0.00, speed)
    ctl.update(sensors(0.0, screw_turned_rad=turn.total_rad, **held))
    ctl.charge_level = 0.5
    turn.add(0.02, 0.0)  # stopped at the lock
    ctl.update(sensors(0.02, screw_turned_rad=turn.total_rad, **held))
    turn.add(0.04, 0.0)
    # The next tick comes 1.3 s late; the latest reading it heard still says "charging".
    ctl.update(sensors(1.34, screw_velocity_rad_s=speed, screw_turned_rad=turn.total_rad, **held))
    expected = 0.5 + 0.5 * speed * 0.02 / ctl.config.stroke_screw_rad  # the ramp down only
    assert ctl.charge_level == pytest.approx(expected)
    # Readings: repeated, out of order, not finite, or across a silence are not integrated.
    turn = ScrewTurn(max_gap_s=0.4)
    for stamp, v in ((1.0, 2.0), (1.0, 2.0), (0.9, 5.0), (1.1, math.nan), (2.0, 2.0)):
        turn.add(stamp, v)
    assert turn.total_rad == 0.0
    turn.add(2.1, 4.0)
    assert turn.total_rad == pytest.approx(0.3)


def test_a_start_after_a_long_rest_period_integrates_the_screw_from_the_start() -> None:
    """At rest the node ticks at 10 Hz: the first step after a start must count the screw's
    turning since the start, not since the last rest tick."""
    ctl = controller()
    ctl.restore(0.3, 0.0, pawl_engaged=True, nut_retracted=False)
    held = dict(pawl_engaged=True, nut_extended=False)
    ctl.update(sensors(0.0, **held))
    assert ctl.phase is Phase.LOCKED
    ctl.start(Operation.CHARGE, sensors(0.09, **held), charge_level=0.9)  # 90 ms after it
    speed = ctl.config.screw_speed_rad_s
    ctl.update(sensors(0.1, screw_velocity_rad_s=speed, **held))  # 10 ms of turning
    assert ctl.charge_level == pytest.approx(0.3 + speed * 0.01 / ctl.config.stroke_screw_rad)
