"""The cycle supervisor without ROS: the simulated world closes the loop on a manual clock.

Every policy the cycle node used to hold is tested here in milliseconds: the hop goal's steps,
refusals with their codes, the start-up wait, stale inputs on the steady clock (the node clock
frozen), the prediction's timeout, the energy budget's staleness, the deadman, the durable
record and its restore, the event log lines, the observed hop, the internal fault.
"""

from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from _world_helpers import hop_result, predict, table

from hopper_core.cycle import CycleConfig, ErrorCode, FaultCode, Operation, Phase, requests
from hopper_core.cycle.observe import LandedPose
from hopper_core.cycle.persist import CycleRecord
from hopper_core.cycle.supervisor import (
    Clocks,
    CycleSupervisor,
    Effects,
    GoalStep,
    HopGoalRun,
    StepKind,
    SupervisorConfig,
)
from hopper_core.dynamics import rest_plan
from hopper_core.params import HopperParams, load_params
from hopper_core.power.spring import SpringEnergyCurve
from hopper_core.robot import STALL_TORQUE_NM, ServoSetpoint, ServoTable
from hopper_core.teleop.arbiter import ACTION_CHARGE, TeleopInput
from hopper_core.world import HopperWorld, StandInServos, WorldParams, nut_stroke_m

DT = 0.01
STROKE_S = 2.0


class FakePredictor:
    """The model behind the supervisor: answers at once, or never (``hung``)."""

    def __init__(self, hung: bool = False) -> None:
        self.hung = hung
        self.alive = False
        self.warmed = self.submitted = 0
        self.stops: list[bool] = []

    def warm(self) -> None:
        self.warmed += 1
        self.alive = True

    def submit(self, p: HopperParams, c: float, g: float, ms: float, md: float) -> Future[Any]:
        self.submitted += 1
        self.alive = True
        future: Future[Any] = Future()
        if not self.hung:
            future.set_result(predict(p, c, g, ms, md))
        return future

    def stop(self, kill: bool = False) -> None:
        self.alive = False
        self.stops.append(kill)


class Rig:
    """World + supervisor on one manual clock (node time = world time; steady = its own)."""

    def __init__(
        self,
        predictor: FakePredictor | None = None,
        record: CycleRecord | None = None,
        durable: bool = False,
        servos: ServoTable | None = None,
        **config: Any,
    ) -> None:
        t = servos or table(stroke_s=STROKE_S)
        # The landing model in both: the world tumbles to rest, the odometry follows it.
        tumble = bool(config.setdefault("odometry_from_rest", True))
        config.setdefault("rest_table_dir", "")  # no table kept in the home folder by a test
        self.world = HopperWorld(
            t, StandInServos(t), params=WorldParams(tumble_to_rest=tumble), predict=predict
        )
        hopper = load_params()
        self.predictor = predictor or FakePredictor()
        self.sup = CycleSupervisor(
            SupervisorConfig(**config),
            CycleConfig.from_table(t, nut_stroke_m(hopper)),
            t,
            hopper,
            self.predictor,
            spring_energy=SpringEnergyCurve(hopper),
            record=record,
            durable=durable,
        )
        self.steady = 100.0  # a steady clock with an origin of its own
        self.effects: list[Effects] = []
        self.phases: list[Phase] = [Phase.UNKNOWN]
        self.inputs_alive = True
        self.node_clock_runs = True

    def t(self) -> Clocks:
        return Clocks(self.world.time_s, self.steady, 1.8e9 + self.steady)

    def apply(self) -> Effects:
        fx = self.sup.take_effects()
        for sp in fx.commands:
            self.world.servo_bank.command(sp)
        self.effects.append(fx)
        return fx

    def tick(self) -> None:
        if self.inputs_alive:
            board = replace(self.world.board(), stamp=self.world.time_s)
            self.sup.on_board(board, self.t())
            self.sup.on_servos(self.world.servo_bank.readings(self.world.time_s), self.t())
        if self.node_clock_runs:
            self.sup.tick(self.t())
        else:
            self.sup.watchdog(self.t())
        self.apply()
        if self.sup.ctl.phase is not self.phases[-1]:
            self.phases.append(self.sup.ctl.phase)
        self.world.step(DT)
        self.steady += DT

    def run_until(self, done: Any, limit_s: float) -> None:
        t0 = self.steady
        while not done():
            self.tick()
            assert self.steady - t0 < limit_s, f"stuck in {self.sup.ctl.phase.name}"

    def ready(self) -> Rig:
        self.run_until(lambda: self.sup.ctl.phase is Phase.IDLE, 5.0)
        return self

    def begin(self, operation: Operation, **kwargs: float) -> int:
        begun = self.sup.begin(operation, self.t(), **kwargs)
        self.apply()
        assert begun.ok, begun
        return begun.run_id

    def outcome(self, run_id: int, limit_s: float = 60.0) -> Any:
        found: list[Any] = []

        def done() -> bool:
            found.extend(o for fx in self.effects for o in fx.outcomes if o.run_id == run_id)
            return bool(found)

        self.run_until(done, limit_s)
        return found[0]

    def goal(self, run: HopGoalRun, cancel_at: Phase | None = None) -> GoalStep:
        """Drive a hop goal's steps as the node does (the planner answers at once)."""
        step = run.first()
        self.apply()
        while step.kind is not StepKind.DONE:
            if step.kind is StepKind.PLAN:  # the node runs the call in a child process
                fn, *args = run.plan_call()
                step = run.planned(fn(*args), self.t())
                continue
            assert step.operation is not None
            run_id = self.begin(step.operation, **step.kwargs)
            cancelled = False
            if cancel_at is not None:
                self.run_until(lambda: self.sup.ctl.phase is cancel_at, 60.0)
                cancelled = self.sup.cancel_goal(self.t())
                self.apply()
            outcome = self.outcome(run_id)
            step = run.operated(int(outcome.code), outcome.message, cancelled, self.t())
        self.apply()
        return step

    def logs(self, level: str | None = None) -> list[str]:
        return [text for fx in self.effects for lv, text in fx.logs if level in (None, lv)]

    def events(self, kind: str) -> list[Any]:
        return [e for fx in self.effects for e in fx.events if e.kind == kind]


def test_a_hop_goal_steers_charges_releases_lands_rights_and_reports_what_was_seen() -> None:
    rig = Rig().ready()
    run = rig.sup.hop_goal(0.3, 0, 1.0, math.nan, rig.t())
    done = rig.goal(run)
    assert done.result is not None
    r = done.result
    assert r.error_code == ErrorCode.NONE, r
    assert r.hop_number == 1 and rig.sup.hop_count == 1
    assert r.charge_level == pytest.approx(1.0, abs=1e-3)
    assert r.com_range_m == pytest.approx(hop_result(1.0).range_m)
    # The takeoff was predicted once, for this hop, and published.
    predicted = [p for fx in rig.effects for p in fx.takeoffs]
    assert [p.hop_number for p in predicted] == [1] and rig.predictor.submitted == 1
    assert rig.predictor.stops and not rig.predictor.alive  # the child is let go
    # The odometry stepped to the predicted rest point along the heading it flew (and by the
    # righting's roll), where the world put the robot.
    assert r.heading_rad == pytest.approx(0.3, abs=0.011)
    rest = hop_result(1.0).rest
    assert rest is not None and rest.at_rest
    x, y = rest.rest_point((0.0, 0.0), r.heading_rad, righted=r.righted)
    assert (r.x_m, r.y_m) == pytest.approx((x, y), abs=1e-9)
    assert (r.x_m, r.y_m) == pytest.approx((rig.world.x_m, rig.world.y_m), abs=0.01)
    assert any(fx.odometry and fx.path for fx in rig.effects)
    # How it landed, and whether it was righted, are two answers from the tilt switch.
    upright = hop_result(1.0).landed_upright
    assert r.landed_pose is (LandedPose.UPRIGHT if upright else LandedPose.FALLEN)
    assert r.righted == (not upright)
    assert (Phase.SELF_RIGHTING in rig.phases) == (not upright)
    # Observed: the release and liftoff edges from the board samples, 10 ms apart here.
    assert r.measured is not None and r.measured.takeoff_duration.seen
    assert r.measured.takeoff_duration.resolution_s == pytest.approx(2 * DT)
    if not upright:
        assert not r.flight_time.seen and "no sample showed its end" in r.observed_note
    # The event log has every phase change and the prediction.
    phases = [e.args[1] for e in rig.events("phase")]
    assert phases[:4] == ["IDLE", "STEERING", "RETRACT", "CHARGE"]
    assert [e.args[0] for e in rig.events("takeoff")] == [1]


def test_refusals_carry_their_code_and_say_what_is_allowed_now() -> None:
    rig = Rig().ready()
    t = rig.t()
    release = rig.sup.begin(Operation.RELEASE, t)
    assert release.code == ErrorCode.WRONG_PHASE and not release.ok
    assert "allowed now: hop, charge, steer, self-right" in release.message
    bad = rig.sup.charge_run(1.5, t).first()
    assert bad.result is not None and bad.result.error_code == ErrorCode.INVALID_ARGUMENT
    assert "charge_level must be in [0, 1]" in bad.result.error_msg
    far = rig.sup.hop_goal(math.pi, 0, 0.5, math.nan, t).first()
    assert far.result is not None and far.result.error_code == ErrorCode.INVALID_ARGUMENT
    assert "reachable now" in far.result.error_msg
    reset = rig.sup.reset(t)
    assert reset.code == ErrorCode.WRONG_PHASE and "there is no fault" in reset.message
    # A second goal while one runs is BUSY, and does not end the first one's hold.
    first = rig.sup.hop_goal(0.0, 0, 0.5, math.nan, t)
    rig.begin(Operation.HOP, charge_level=0.5, heading_rad=0.0)
    second = rig.sup.hop_goal(0.0, 0, 0.5, math.nan, t).first()
    assert second.result is not None and second.result.error_code == ErrorCode.BUSY
    assert rig.sup.goal_active and not first.done
    assert rig.sup.refusals == 5


def test_a_refusal_repeated_is_logged_once_per_phase_and_counted_every_time() -> None:
    rig = Rig().ready()
    for _ in range(5):
        rig.sup.begin(Operation.RELEASE, rig.t())
        rig.apply()
    warned = [text for text in rig.logs("warning") if "release refused in IDLE" in text]
    assert len(warned) == 1 and rig.sup.refusals == 5
    assert len(rig.events("refusal")) == 5  # every one in the event log, with its code
    assert {e.args[0] for e in rig.events("refusal")} == {int(ErrorCode.WRONG_PHASE)}
    # Teleop keys without the deadman: refused, the same once-logged, every-time-counted rule.
    for seq in range(1, 6):
        t = rig.t()
        rig.sup.on_teleop(TeleopInput(seq, t.wall_s, ACTION_CHARGE, 0.0, 1.0, False, "op"), t)
        rig.apply()
        rig.steady += 0.05  # each key newer than the last (an equal stamp is a duplicate)
    deadman = [text for text in rig.logs("warning") if "deadman not held" in text]
    assert len(deadman) == 1 and rig.sup.refusals == 10
    assert dict(rig.sup.diagnostics()[2])["refusals"] == "10"
    assert "teleop charge refused: deadman not held" in rig.sup.last_refusal


def test_a_charge_from_idle_then_another_level_from_locked() -> None:
    rig = Rig().ready()
    charge = rig.sup.charge_run(0.3, rig.t())
    step = charge.first()
    assert step.operation is Operation.CHARGE
    outcome = rig.outcome(rig.begin(Operation.CHARGE, **step.kwargs))
    done = charge.operated(int(outcome.code), outcome.message)
    assert done.kind is StepKind.DONE and done.result is not None
    assert done.result.error_code == ErrorCode.NONE and rig.sup.ctl.phase is Phase.LOCKED
    assert rig.sup.ctl.charge_level == pytest.approx(0.3, abs=0.03)
    # Lower: discharge, then charge again from IDLE; within the tolerance: nothing to do.
    lower = rig.sup.charge_run(0.1, rig.t())
    assert lower.first().operation is Operation.DISCHARGE
    same = rig.sup.charge_run(rig.sup.ctl.charge_level, rig.t()).first()
    assert same.kind is StepKind.DONE and same.result is not None
    assert same.result.error_code == ErrorCode.NONE


def test_a_cancel_in_charge_holds_the_spring_and_says_so() -> None:
    rig = Rig().ready()
    run = rig.sup.hop_goal(0.0, 0, 1.0, math.nan, rig.t())
    done = rig.goal(run, cancel_at=Phase.CHARGE)
    assert done.result is not None
    r = done.result
    assert r.error_code == ErrorCode.ABORTED and r.spring_held, r
    assert 0.0 <= r.held_charge_level < 1.0 and rig.world.jumps == []
    assert not rig.sup.goal_active


def test_a_cancel_during_the_jump_is_refused() -> None:
    rig = Rig().ready()
    rig.sup.hop_goal(0.0, 0, 0.5, math.nan, rig.t())
    rig.begin(Operation.HOP, charge_level=0.5, heading_rad=0.0)
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.FLIGHT, 60.0)
    assert not rig.sup.cancel_goal(rig.t())
    rig.apply()
    assert any("cancel refused" in text for text in rig.logs("warning"))


def test_a_hop_by_range_plans_the_charge_first() -> None:
    """With the landing model (the default) the range is where the robot stands again: the
    odometry and the world both end about 1.10 m ahead. The planner's charge stands it there to
    5 mm; the screw stops within the charge tolerance of it, and there the stand point moves
    some 1.7 m per unit of charge: the model's stand point for the charge flown is exact."""
    rig = Rig().ready()
    run = rig.sup.hop_goal(0.0, 1, math.nan, 1.1, rig.t())
    assert run.first().kind is StepKind.PLAN
    fn, *_args = run.plan_call()
    assert fn is rest_plan.plan_rest
    done = rig.goal(run)
    assert done.result is not None and done.result.error_code == ErrorCode.NONE
    r = done.result
    assert r.prediction is not None
    rest = r.prediction.result.rest
    assert rest is not None and rest.righting is not None and rest.righting.success
    assert r.x_m == pytest.approx(rest.rest_x_m + rest.righting.com_shift_m, abs=1e-9)
    assert rig.world.x_m == pytest.approx(r.x_m, abs=1e-9)
    assert r.x_m == pytest.approx(1.1, abs=1.7 * requests.CHARGE_TOLERANCE + 0.005)
    assert rig.sup.reachable_range == pytest.approx((0.995, 1.359), abs=1e-3)


def test_the_reach_is_learnt_at_start_and_kept_for_the_next_start(tmp_path: Path) -> None:
    """hopper/state's range reach: a supervisor with no kept table asks for it (a child's
    job, :meth:`reach_call`), and one started later with the same folder knows it at once."""
    rig = Rig(rest_table_dir=str(tmp_path))
    assert rig.sup.reachable_range is None
    assert all(math.isnan(x) for x in rig.sup.state(rig.t()).range_reach)
    call = rig.sup.reach_call()
    assert call is not None and call[0] is rest_plan.rest_reach
    fn, *args = call
    rig.sup.reach_known(fn(*args))
    assert rig.sup.reachable_range == pytest.approx((0.995, 1.359), abs=1e-3)
    assert rig.sup.state(rig.t()).range_reach == rig.sup.reachable_range
    assert list(tmp_path.glob("rest-*.json"))
    again = Rig(rest_table_dir=str(tmp_path))
    assert again.sup.reachable_range == rig.sup.reachable_range
    assert again.sup.reach_call() is None
    # Without the landing model the reach is the takeoff's COM ranges; an error is logged.
    com = Rig(odometry_from_rest=False)
    call = com.sup.reach_call()
    assert call is not None and call[0] is requests.com_reach
    com.sup.reach_known(RuntimeError("child died"))
    com.apply()
    assert com.sup.reachable_range is None
    assert any("child died" in text for text in com.logs("warning"))
    fn, *args = call
    com.sup.reach_known(fn(*args))
    lo, hi = com.sup.reachable_range or (math.nan, math.nan)
    assert 0.0 < lo < hi


def test_a_hop_by_com_range_without_the_landing_model() -> None:
    rig = Rig(odometry_from_rest=False).ready()
    run = rig.sup.hop_goal(0.0, 1, math.nan, 0.5, rig.t())
    fn, *_args = run.plan_call()
    assert fn is requests.plan_range
    done = rig.goal(run)
    assert done.result is not None and done.result.error_code == ErrorCode.NONE
    assert done.result.com_range_m == pytest.approx(0.5, abs=0.02)
    assert rig.sup.reachable_range is not None
    # Outside the reachable interval (known now): refused before anything moves.
    far = rig.sup.hop_goal(0.0, 1, math.nan, 50.0, rig.t()).first()
    assert far.result is not None and far.result.error_code == ErrorCode.INVALID_ARGUMENT
    assert "not reachable" in far.result.error_msg


def test_no_inputs_waits_saying_why_then_faults_once_with_the_reason() -> None:
    rig = Rig(startup_grace_s=1.0)
    rig.inputs_alive = False
    for _ in range(50):
        rig.sup.start_up_status(rig.t())
        rig.tick()
    assert rig.sup.ctl.phase is Phase.UNKNOWN
    assert "board/state" in rig.sup.status_text() and "servo/states" in rig.sup.status_text()
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.FAULT, 2.0)
    assert rig.sup.ctl.fault_code is FaultCode.BOARD_LINK
    assert len([t for t in rig.logs("error") if t.startswith("FAULT")]) == 1
    # The safe hold went out although no sensor ever came: the screw stops.
    screw = rig.sup.ctl.config.screw_id
    assert rig.sup.commands_in_force()[0] == ServoSetpoint(id=screw, mode=1, goal=0.0)


def test_inputs_that_go_silent_fault_the_cycle_on_the_steady_clock() -> None:
    """A dead simulator takes its /clock with it: the watchdog runs the tick on the steady
    clock and the stale inputs still fault the cycle (node time frozen)."""
    rig = Rig().ready()
    rig.inputs_alive = False
    rig.node_clock_runs = False
    frozen = rig.world.time_s
    stop = rig.steady + 5.0
    while rig.sup.ctl.phase is not Phase.FAULT:
        rig.sup.watchdog(Clocks(frozen, rig.steady))
        rig.apply()
        rig.steady += DT
        assert rig.steady < stop
    assert rig.sup.ctl.fault_code in (FaultCode.SERVO_OFFLINE, FaultCode.BOARD_LINK)


def test_a_prediction_that_never_comes_ends_the_hop_with_timeout_unreleased() -> None:
    hung = FakePredictor(hung=True)
    rig = Rig(predictor=hung, prediction_timeout_s=1.0).ready()
    run_id = rig.begin(Operation.HOP, charge_level=0.3, heading_rad=0.0)
    outcome = rig.outcome(run_id)
    assert outcome.code is ErrorCode.TIMEOUT, outcome
    assert "no takeoff prediction after" in outcome.message and "not tripped" in outcome.message
    assert hung.stops[-1] is True  # the hung child is killed, not awaited
    assert rig.world.jumps == [] and rig.sup.ctl.phase is Phase.LOCKED


def test_a_silent_power_monitor_makes_the_energy_unknown_and_charges_refused() -> None:
    rig = Rig(budget_timeout_s=1.0).ready()
    rig.sup.on_budget(True, rig.t())
    rig.run_until(lambda: rig.sup.budget_silent_s(rig.t()) is not None, 3.0)
    refused = rig.sup.begin(Operation.CHARGE, rig.t(), charge_level=0.5)
    assert refused.code == ErrorCode.ENERGY_LOW
    assert "the energy is unknown: power/budget silent for" in refused.message
    rig.apply()
    said = [t for t in rig.logs("warning") if "charges are refused until a budget arrives" in t]
    assert len(said) == 1  # said once, not at every tick
    rig.sup.on_budget(True, rig.t())
    assert rig.sup.begin(Operation.CHARGE, rig.t(), charge_level=0.3).ok
    # A budget that says no is obeyed while fresh.
    other = Rig().ready()
    other.sup.on_budget(False, other.t())
    assert (
        other.sup.begin(Operation.CHARGE, other.t(), charge_level=0.3).code == ErrorCode.ENERGY_LOW
    )


def test_an_energy_refusal_says_the_planners_words_and_when_a_hop_becomes_possible() -> None:
    rig = Rig().ready()
    t = rig.t()
    rig.sup.on_budget(False, t, "wait: the pack is below its night floor (41 % < 62 %)", 3600.0)
    refused = rig.sup.begin(Operation.CHARGE, t, charge_level=0.5)
    assert refused.code == ErrorCode.ENERGY_LOW
    assert "below its night floor (41 % < 62 %)" in refused.message
    assert "a hop becomes possible in 3600 s" in refused.message
    assert f"(node time {t.node_s + 3600.0:.0f} s)" in refused.message
    rig.sup.on_budget(False, t, "hibernate: the night is coming", math.inf)
    assert "no hop foreseen" in rig.sup.begin(Operation.CHARGE, t, charge_level=0.5).message
    rig.sup.on_budget(False, t)  # an older power monitor: no words, no time
    plain = rig.sup.begin(Operation.CHARGE, t, charge_level=0.5)
    assert plain.code == ErrorCode.ENERGY_LOW and "battery cannot pay" in plain.message
    rig.sup.on_budget(True, t, "", 0.0)
    assert rig.sup.begin(Operation.CHARGE, t, charge_level=0.3).ok


def test_an_operator_overrides_the_energy_planner_and_the_event_log_says_so() -> None:
    """A hop or a charge the planner refuses goes ahead with ``override_energy``; the event
    log records the override with the planner's words; a yes needs no override and logs none."""
    rig = Rig().ready()
    said = "wait: the pack is below its night floor (41 % < 62 %)"
    rig.sup.on_budget(False, rig.t(), said, 3600.0)
    refused = rig.sup.begin(Operation.HOP, rig.t(), charge_level=0.5, heading_rad=0.0)
    assert refused.code == ErrorCode.ENERGY_LOW and said in refused.message, refused
    assert rig.events("override") == [] and rig.world.jumps == []
    run = rig.sup.hop_goal(0.0, 0, 0.5, math.nan, rig.t(), override_energy=True)
    done = rig.goal(run).result
    assert done is not None and done.error_code == ErrorCode.NONE, done
    assert [j.charge for j in rig.world.jumps] == [pytest.approx(0.5, abs=0.03)]
    (event,) = rig.events("override")
    assert event.args[0] == "hop" and said in event.args[1]
    assert "energy overridden by the operator" in " ".join(rig.logs("warning"))
    # The charge service alike, from IDLE; the budget still says no.
    rig.sup.on_budget(False, rig.t(), said, 3600.0)
    assert rig.sup.begin(Operation.CHARGE, rig.t(), charge_level=0.4).code == ErrorCode.ENERGY_LOW
    charge = rig.sup.charge_run(0.4, rig.t(), override_energy=True)
    charged = rig.goal(charge).result  # (a charge run has a goal's step interface)
    assert charged is not None and charged.error_code == ErrorCode.NONE, charged
    assert rig.sup.ctl.phase is Phase.LOCKED and len(rig.events("override")) == 2
    # A yes: the override changes nothing and logs nothing.
    rig.sup.on_budget(True, rig.t(), "", 0.0)
    assert rig.sup.begin(Operation.DISCHARGE, rig.t()).ok
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.IDLE, 60.0)
    assert rig.sup.begin(Operation.CHARGE, rig.t(), override_energy=True, charge_level=0.3).ok
    assert len(rig.events("override")) == 2


def test_teleop_starts_a_charge_and_letting_go_of_the_deadman_aborts_it() -> None:
    rig = Rig().ready()
    seq = 0

    def key(deadman: bool) -> None:
        nonlocal seq
        seq += 1
        t = rig.t()
        rig.sup.on_teleop(TeleopInput(seq, t.wall_s, ACTION_CHARGE, 0.0, 0.8, deadman, "op"), t)
        rig.apply()

    key(True)
    assert rig.sup.ctl.operation is Operation.CHARGE
    for _ in range(20):
        key(True)
        rig.tick()
    rig.run_until(lambda: not rig.sup.ctl.busy, 2.0)  # no more keys: the deadman times out
    assert rig.sup.ctl.outcome is not None and rig.sup.ctl.outcome.code is ErrorCode.ABORTED
    assert "deadman" in rig.sup.ctl.outcome.message
    # A stamp outside the skew window is refused with its reason.
    t = rig.t()
    rig.sup.on_teleop(TeleopInput(99, t.wall_s + 60.0, ACTION_CHARGE, 0.0, 0.5, True, "op"), t)
    assert "teleop command refused" in rig.sup.last_refusal


def test_garbage_is_dropped_counted_and_reads_as_silence() -> None:
    rig = Rig().ready()
    rig.sup.on_board("board/state arrays differ in length", rig.t())
    board = rig.world.board()
    wild = replace(board.adc[0], value=1e6)  # far outside its channel's range
    bad = replace(board, stamp=rig.world.time_s, adc=(wild, *board.adc[1:]))
    rig.sup.on_board(bad, rig.t())
    assert rig.sup.dropped["board/state"] == 2
    level, _message, values = rig.sup.diagnostics()
    assert dict(values)["dropped_board_state"] == "2" and level == "ok"


def test_an_error_in_the_tick_latches_internal_fault_and_abort_stays_served() -> None:
    rig = Rig().ready()
    original = rig.sup.ctl.update

    def broken(_sensors: Any) -> list[ServoSetpoint]:
        raise ZeroDivisionError("a bug")

    rig.sup.ctl.update = broken  # type: ignore[method-assign]
    rig.tick()
    rig.sup.ctl.update = original  # type: ignore[method-assign]
    assert rig.sup.ctl.phase is Phase.FAULT and rig.sup.ctl.fault_code is FaultCode.INTERNAL
    assert "ZeroDivisionError: a bug" in rig.sup.ctl.fault_text
    assert rig.effects[-1].state  # the fault goes out at once
    assert rig.sup.abort("operator", rig.t()).code == ErrorCode.NONE


def test_the_durable_record_follows_changes_and_a_restart_restores_it() -> None:
    rig = Rig(durable=True).ready()
    records = [fx.record for fx in rig.effects if fx.record is not None]
    assert records and records[-1].phase == "IDLE"
    n = len(records)
    for _ in range(20):
        rig.tick()  # nothing changed: nothing written
    assert len([fx for fx in rig.effects if fx.record is not None]) == n
    rig.outcome(rig.begin(Operation.CHARGE, charge_level=0.4))
    saved = [fx.record for fx in rig.effects if fx.record is not None][-1]
    assert saved.phase == "LOCKED" and saved.charge_level == pytest.approx(0.4, abs=0.03)
    # A new supervisor on the same world (a restart): the held charge is believed, LOCKED.
    again = Rig(record=saved, durable=True)
    again.world = rig.world
    again.run_until(lambda: again.sup.ctl.phase is Phase.LOCKED, 5.0)
    assert again.sup.ctl.charge_level == pytest.approx(saved.charge_level)
    assert any(t.startswith("restored: hop 0") for t in again.logs("info"))
    # A failed write is said at the next tick and written again.
    again.sup.record_not_written("durable state write failed: disk full")
    again.tick()
    assert "disk full" in again.sup.last_refusal and again.effects[-1].record is not None


def test_the_tick_rests_between_operations_and_runs_full_rate_in_one() -> None:
    rig = Rig(control_rate_hz=50.0, rest_rate_hz=10.0).ready()
    rig.tick()
    assert rig.sup.tick_period_s == pytest.approx(0.1)
    rig.begin(Operation.CHARGE, charge_level=0.2)
    assert rig.sup.tick_period_s == pytest.approx(0.02)


def test_state_goes_out_on_a_change_and_at_least_every_period() -> None:
    rig = Rig().ready()
    rig.sup.state_sent(rig.t())
    rig.tick()
    view = rig.sup.state(rig.t())
    assert view.phase is Phase.IDLE and view.hop_count == 0 and view.status == ""
    assert view.reach[0] < 0.0 < view.reach[1]
    rig.begin(Operation.CHARGE, charge_level=0.2)
    rig.tick()
    assert rig.effects[-1].state  # the phase changed


def test_the_cycles_servo_facts_have_one_home_the_servo_table() -> None:
    """No default restates robot/servos.yaml: the servo fields exist only through the table."""
    with pytest.raises(TypeError):
        CycleConfig()  # type: ignore[call-arg]
    t = table()
    c = CycleConfig.from_table(t, nut_stroke_m(load_params()))
    righting = next(s for s in t.servos if s.id == c.righting_id)
    assert (c.righting_rest_rad, c.righting_sweep_rad) == (
        righting.pose("rest"),
        righting.pose("sweep"),
    )
    assert {c.screw_id, c.pawl_id, c.righting_id, c.steering_id} == set(t.ids)


def test_a_righting_servo_too_weak_for_the_roll_is_a_fault_with_what_the_sensors_said() -> None:
    """The model (the shipped servo) predicts a righting; this robot's righting servo gives half
    the torque its roll asks. The robot stops the arm at its rest pose (the roll's start), the
    servo drives at its limit and raises OVERLOAD, the tilt switch stays off: FAULT_SELF_RIGHTING
    with where the arm stopped and what the servo said, once the arm has made no progress for
    righting_settle_s, not when the righting timeout runs out."""
    plan = hop_result(1.0).rest
    assert plan is not None and plan.righting is not None and plan.righting.success
    entries = list(table(stroke_s=STROKE_S).servos)
    i = next(k for k, c in enumerate(entries) if c.id == 3)
    entries[i] = replace(
        entries[i], max_torque=0.5 * plan.righting.peak_torque_nm / STALL_TORQUE_NM
    )
    rig = Rig(servos=ServoTable(tuple(entries), "weak righting servo")).ready()
    run_id = rig.begin(Operation.HOP, charge_level=1.0, heading_rad=0.0)
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.SELF_RIGHTING, 60.0)
    entered = rig.world.time_s
    outcome = rig.outcome(run_id, limit_s=30.0)
    assert outcome.code is ErrorCode.HARDWARE_FAULT, outcome
    assert rig.sup.ctl.fault_code is FaultCode.SELF_RIGHTING
    assert outcome.message.startswith(
        "self-righting failed: the righting arm stopped at 0.00 rad, short of its sweep pose "
        "2.30 rad (no progress for 2.0 s), the righting servo reported its present load 0.10 "
        "of its 0.49 torque limit and the OVERLOAD error bit (it cuts its torque), and the tilt "
        "switch still read not upright"
    ), outcome.message
    assert outcome.message.endswith(f"(the model's roll {plan.righting.duration_s:.1f} s)")
    took = rig.world.time_s - entered
    config = rig.sup.ctl.config
    assert config.righting_settle_s <= took < config.righting_settle_s + 3 * DT
    assert took < plan.righting.duration_s < config.righting_timeout_s
    assert not rig.world.upright


def test_without_the_landing_model_the_odometry_steps_by_the_com_range() -> None:
    """Both switches off (tumble_to_rest in the world, odometry_from_rest here; on by default
    since session 13): the world rests one COM range ahead and the odometry steps by the
    predicted range."""
    rig = Rig(odometry_from_rest=False).ready()
    done = rig.goal(rig.sup.hop_goal(0.0, 0, 1.0, math.nan, rig.t()))
    assert done.result is not None and done.result.error_code == ErrorCode.NONE
    r = done.result
    assert r.x_m == pytest.approx(r.com_range_m, abs=1e-9)
    assert r.x_m == pytest.approx(rig.world.x_m, abs=0.01)


def test_without_the_landing_model_no_hop_is_refused_for_its_righting() -> None:
    """refuse_unrightable judges by the landing model: with odometry_from_rest off (the lunar
    profiles) a charge whose modelled rest the arm could not right (0.3) is released."""
    rig = Rig(odometry_from_rest=False).ready()
    assert rig.sup.config.refuse_unrightable
    rest = hop_result(0.3).rest
    assert rest is not None and rest.righting is not None and not rest.righting.success
    done = rig.goal(rig.sup.hop_goal(0.0, 0, 0.3, math.nan, rig.t()))
    assert done.result is not None and done.result.error_code == ErrorCode.NONE, done.result
    assert rig.sup.hop_count == 1


def test_the_world_and_the_odometry_agree_on_the_landing_model_by_default() -> None:
    """One fact, two declarations (the world's process and the cycle's): their defaults agree,
    and both are on."""
    assert WorldParams().tumble_to_rest == SupervisorConfig().odometry_from_rest is True


def test_a_goal_cancelled_while_its_charge_is_planned_ends_aborted_before_anything_moves() -> None:
    rig = Rig().ready()
    run = rig.sup.hop_goal(0.0, 1, math.nan, 1.1, rig.t())
    assert run.first().kind is StepKind.PLAN
    fn, *args = run.plan_call()
    assert args[1] == 1.1  # the goal's range, planned with the supervisor's world
    assert run.planned(fn(*args), rig.t()).operation is Operation.HOP
    done = run.proceed(True, rig.t())
    assert done.kind is StepKind.DONE and done.result is not None
    assert done.result.error_code == ErrorCode.ABORTED and not rig.sup.goal_active
    assert not rig.sup.ctl.busy and rig.sup.ctl.phase is Phase.IDLE
    assert rig.sup.reachable_range is not None  # the plan's answer is kept for the next goal


def test_how_a_goal_ends_is_the_supervisors_rule() -> None:
    from hopper_core.cycle.supervisor import GoalEnd, HopResultView, goal_end

    ok, aborted = HopResultView(ErrorCode.NONE, ""), HopResultView(ErrorCode.ABORTED, "aborted")
    refused = HopResultView(ErrorCode.WRONG_PHASE, "not now")
    assert goal_end(ok, cancel_requested=True) is GoalEnd.SUCCEEDED  # it landed before the cancel
    assert goal_end(aborted, cancel_requested=True) is GoalEnd.CANCELED
    assert goal_end(aborted, cancel_requested=False) is GoalEnd.ABORTED  # someone else's abort
    assert goal_end(refused, cancel_requested=True) is GoalEnd.ABORTED  # the refusal's code stands


def test_the_supervisors_inputs_and_a_bad_record(tmp_path: Path) -> None:
    from hopper_core.config import param_fields
    from hopper_core.cycle.supervisor import restored_record, supervisor_inputs
    from hopper_core.params import nut_stroke_m

    hopper, table, from_table = supervisor_inputs(SupervisorConfig())
    declared = {f.name for f in param_fields(CycleConfig)}
    assert from_table and not set(from_table) & declared  # the table's, never a parameter's
    assert from_table == {
        k: getattr(CycleConfig.from_table(table, nut_stroke_m(hopper)), k) for k in from_table
    }
    said: list[str] = []
    assert restored_record("", said.append) is None and not said  # no state file kept
    bad = tmp_path / "cycle_state.json"
    bad.write_text("{not json")
    assert restored_record(str(bad), said.append) is None
    assert len(said) == 1 and said[0].startswith("durable state not restored:")
