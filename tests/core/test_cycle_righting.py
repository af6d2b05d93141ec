"""The cycle's self-righting against the world's righting mechanics (issue 25), without ROS.

The supervisor predicts the hop (its landing model's rest and righting), the world lands and
rights the robot by the same mechanics, and the cycle's SELF_RIGHTING phase judges by what the
servos (the righting arm's position, its present load and error bits) and the board (the tilt
switch) report. The hop's result carries the predicted rest beside what the tilt switch saw.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import pytest
from _world_helpers import (
    hop_result,
    hop_with_righting_torque,
    predict,
    table,
    with_righting_torque,
)

from hopper_core.cycle import CycleConfig, CycleController, ErrorCode, FaultCode, Operation, Phase
from hopper_core.cycle.controller import Outcome, Sensors
from hopper_core.cycle.observe import LandedPose
from hopper_core.cycle.supervisor import Clocks, CycleSupervisor, SupervisorConfig
from hopper_core.dynamics import HopResult, RestPose
from hopper_core.params import HopperParams, load_params
from hopper_core.power.spring import SpringEnergyCurve
from hopper_core.protocol.cds5500 import StatusError
from hopper_core.robot import ServoRole
from hopper_core.world import HopperWorld, StandInServos, WorldParams, nut_stroke_m

DT = 0.01


Model = Callable[[HopperParams, float, float, float, float], HopResult]


class _Predictor:
    """The model behind the supervisor, answering at once (the shipped model, cached)."""

    alive = False

    def __init__(self, model: Model = predict) -> None:
        self.model = model

    def warm(self) -> None:
        self.alive = True

    def submit(self, p: HopperParams, c: float, g: float, ms: float, md: float) -> Future[Any]:
        future: Future[Any] = Future()
        future.set_result(self.model(p, c, g, ms, md))
        return future

    def stop(self, kill: bool = False) -> None:
        self.alive = False


class _Rig:
    """World and supervisor on one manual clock, both with the landing model on (and with
    ``righting_nm``, a righting servo of that torque, in the world and in the model)."""

    def __init__(self, righting_nm: float | None = None, **config: Any) -> None:
        t = table(stroke_s=2.0)
        model: Model = predict
        if righting_nm is not None:
            t = with_righting_torque(t, righting_nm)

            def model(_p: HopperParams, c: float, _g: float, _ms: float, _md: float) -> HopResult:
                return hop_with_righting_torque(round(c, 2), righting_nm)

        self.servos = StandInServos(t)
        self.world = HopperWorld(
            t, self.servos, params=WorldParams(tumble_to_rest=True), predict=model
        )
        hopper = load_params()
        self.sup = CycleSupervisor(
            SupervisorConfig(odometry_from_rest=True, **config),
            CycleConfig.from_table(t, nut_stroke_m(hopper)),
            t,
            hopper,
            _Predictor(model),
            spring_energy=SpringEnergyCurve(hopper),
        )
        self.steady = 100.0
        self.outcomes: list[Outcome] = []
        self.entered_righting_s: float | None = None

    def t(self) -> Clocks:
        return Clocks(self.world.time_s, self.steady, 1.8e9 + self.steady)

    def tick(self) -> None:
        self.sup.on_board(self.world.board(), self.t())
        self.sup.on_servos(self.servos.readings(self.world.time_s), self.t())
        self.sup.tick(self.t())
        fx = self.sup.take_effects()
        for sp in fx.commands:
            self.servos.command(sp)
        self.outcomes.extend(fx.outcomes)
        if self.sup.ctl.phase is Phase.SELF_RIGHTING and self.entered_righting_s is None:
            self.entered_righting_s = self.world.time_s
        self.world.step(DT)
        self.steady += DT

    def hop(self, charge: float, limit_s: float = 120.0) -> Outcome:
        ready_by = self.world.time_s + 30.0
        while self.sup.ctl.phase is not Phase.IDLE:
            self.tick()
            assert self.world.time_s < ready_by, "never ready"
        begun = self.sup.begin(Operation.HOP, self.t(), charge_level=charge, heading_rad=0.0)
        assert begun.ok, begun
        while not any(o.run_id == begun.run_id for o in self.outcomes):
            self.tick()
            assert self.world.time_s < limit_s, f"stuck in {self.sup.ctl.phase.name}"
        return next(o for o in self.outcomes if o.run_id == begun.run_id)


def test_the_cycle_rights_the_robot_when_the_mechanics_have_rolled_it() -> None:
    """Full charge lands on its front; the world stands it up after the mechanics' righting
    time, and the cycle ends the hop when the tilt switch says upright (not on a timer)."""
    plan = hop_result(1.0).rest
    assert plan is not None and plan.righting is not None and plan.righting.success
    rig = _Rig()
    outcome = rig.hop(1.0)
    assert outcome.code is ErrorCode.NONE, outcome
    assert outcome.message == "hopped, landed and righted"
    assert rig.world.upright and rig.entered_righting_s is not None
    took = rig.world.time_s - rig.entered_righting_s
    # Not before the roll's time; after it, the arm's first 0.1 rad and a few ticks.
    assert plan.righting.duration_s <= took < plan.righting.duration_s + 0.2
    # The hop's result: the predicted rest and righting beside what the tilt switch saw, and
    # the odometry at the rest point moved by the righting's roll, where the world is.
    r = rig.sup.result(int(outcome.code), outcome.message, rig.t())
    assert r.prediction is not None and r.prediction.result.rest == plan
    assert plan.pose is RestPose.ON_SIDE and r.landed_pose is LandedPose.FALLEN and r.righted
    assert (r.x_m, r.y_m) == pytest.approx(plan.rest_point((0.0, 0.0), 0.0, righted=True))
    assert (r.x_m, r.y_m) == pytest.approx((rig.world.x_m, rig.world.y_m), abs=1e-9)


def test_a_pose_the_model_cannot_right_is_a_fault_with_what_the_sensors_said() -> None:
    """Charge 0.3 rests on its back where the arm's range cannot roll it (the model's own
    answer): the arm reaches the end of its sweep, the tilt switch stays off, and the cycle
    faults FAULT_SELF_RIGHTING with that text at once, not at the righting timeout (with
    refuse_unrightable off: on, the release is refused, the next test)."""
    plan = hop_result(0.3).rest
    assert plan is not None and plan.righting is not None and not plan.righting.success
    rig = _Rig(refuse_unrightable=False)
    outcome = rig.hop(0.3)
    assert outcome.code is ErrorCode.HARDWARE_FAULT, outcome
    assert rig.sup.ctl.fault_code is FaultCode.SELF_RIGHTING
    assert "self-righting failed: the righting arm reached the end of its sweep" in outcome.message
    assert "(the model's roll 0.0 s)" in outcome.message
    assert not rig.world.upright and rig.entered_righting_s is not None
    took = rig.world.time_s - rig.entered_righting_s
    config = rig.sup.ctl.config
    assert took < config.righting_settle_s + 2.0 < config.righting_timeout_s
    r = rig.sup.result(int(outcome.code), outcome.message, rig.t())
    assert r.prediction is not None and r.prediction.result.rest == plan
    assert plan.pose is RestPose.ON_BACK and r.landed_pose is LandedPose.FALLEN
    assert not r.righted
    assert (r.x_m, r.y_m) == pytest.approx((rig.world.x_m, rig.world.y_m), abs=1e-9)


def test_a_hop_the_model_says_cannot_be_righted_is_not_released_and_the_spring_stays_held() -> None:
    """The same charge 0.3 with refuse_unrightable (the default): the prediction comes in
    before the pawl trips, says the arm could not right the rest, and the hop ends
    INVALID_ARGUMENT with the model's reason; the robot never left the ground, the spring is
    held and a hop the arm can right goes on from there."""
    assert SupervisorConfig().refuse_unrightable
    plan = hop_result(0.3).rest
    assert plan is not None and plan.righting is not None and not plan.righting.success
    rig = _Rig()
    outcome = rig.hop(0.3)
    assert outcome.code is ErrorCode.INVALID_ARGUMENT, outcome
    assert "hop at charge 0.300 not released" in outcome.message
    assert f"would rest on back {plan.rest_x_m:.2f} m ahead" in outcome.message
    assert plan.righting.reason in outcome.message
    assert rig.sup.ctl.phase is Phase.LOCKED and rig.world.upright
    assert rig.sup.hop_count == 0 and rig.world.x_m == pytest.approx(0.0, abs=1e-9)
    assert rig.entered_righting_s is None
    begun = rig.sup.begin(Operation.DISCHARGE, rig.t())
    assert begun.ok, begun
    outcome = rig.hop(1.0)  # discharged, then charged again to a level the arm can right
    assert outcome.code is ErrorCode.NONE, outcome
    assert rig.sup.hop_count == 1 and rig.world.upright


def test_a_righting_that_fails_by_torque_is_a_fault_where_the_arm_stalled_at_once() -> None:
    """Charge 0.9 with a righting servo of 1.4 N*m (world and model alike): the model says its
    second roll needs 1.46 N*m. The arm gets through the first roll's sweep and stops where the
    second begins; the servo pushes at its limit, then raises OVERLOAD; the tilt switch stays
    off. FAULT_SELF_RIGHTING says where the arm stopped, what the servo said and the model's
    reason, righting_settle_s after the arm's last progress: seconds, not the timeout. (With
    refuse_unrightable off: on, this prediction would keep the hop from being released.)"""
    plan = hop_with_righting_torque(0.9, 1.4).rest
    assert plan is not None and plan.righting is not None and plan.righting.failed_by_torque
    stall = plan.righting.stall_sweep_rad()
    rig = _Rig(righting_nm=1.4, refuse_unrightable=False)
    outcome = rig.hop(0.9)
    assert outcome.code is ErrorCode.HARDWARE_FAULT, outcome
    assert rig.sup.ctl.fault_code is FaultCode.SELF_RIGHTING
    assert outcome.message.startswith(
        f"self-righting failed: the righting arm stopped at {stall:.2f} rad, short of its "
        "sweep pose 2.30 rad (no progress for 2.0 s), the righting servo reported its present "
        "load 0.19 of its 0.93 torque limit and the OVERLOAD error bit (it cuts its torque), "
        "and the tilt switch still read not upright: the robot is too heavy for the arm to roll"
    ), outcome.message
    assert outcome.message.endswith(f": the model said {plan.righting.reason}")
    assert "roll 2 needs 1.46 N*m at the righting servo, it gives 1.40 N*m" in outcome.message
    assert not rig.world.upright and rig.entered_righting_s is not None
    took = rig.world.time_s - rig.entered_righting_s
    config = rig.sup.ctl.config
    reach = stall / rig.world.table.by_role(ServoRole.RIGHTING).max_speed
    assert config.righting_settle_s <= took < reach + config.righting_settle_s + 0.1
    assert took < config.righting_timeout_s / 5
    # The safe hold sends the arm home: the robot is not in its way back.
    rig.tick()
    for _ in range(100):
        rig.tick()
    assert rig.servos.position(rig.world.table.by_role(ServoRole.RIGHTING).id) == 0.0


# ----- the rule alone: the controller on a fabricated servo report ---------------------------


class _Arm:
    """A controller in SELF_RIGHTING (a self-right asked for on its own) and the righting
    servo's report, advanced by hand."""

    def __init__(self) -> None:
        t = table()
        self.config = CycleConfig.from_table(t, nut_stroke_m(load_params()))
        self.ctl = CycleController(self.config)
        self.time_s = 0.0
        self.ctl.update(self.sensors(0.0))
        self.ctl.start(Operation.SELF_RIGHT, self.sensors(0.0))
        assert self.ctl.phase is Phase.SELF_RIGHTING

    def sensors(self, arm_rad: float, load: float = 0.0, error: int = 0) -> Sensors:
        return Sensors(
            time_s=self.time_s,
            pawl_engaged=False,
            nut_retracted=False,
            nut_extended=True,
            foot_contact=False,
            upright=False,
            screw_velocity_rad_s=0.0,
            steering_rad=0.0,
            righting_rad=arm_rad,
            righting_load=load,
            righting_error=error,
        )

    def hold(self, seconds: float, arm_rad: float, load: float = 0.0, error: int = 0) -> None:
        """Report the arm at ``arm_rad`` every 10 ms for ``seconds`` (or until the run ends)."""
        end = self.time_s + seconds
        while self.ctl.busy and self.time_s < end - 1e-9:
            self.time_s += 0.01
            self.ctl.update(self.sensors(arm_rad, load, error))


def test_the_rule_faults_an_arm_stopped_at_its_torque_limit_after_the_settle_time() -> None:
    arm = _Arm()
    settle = arm.config.righting_settle_s
    arm.hold(settle - 0.05, 0.2, load=1.0)  # out to 0.2 rad at once, then no further
    assert arm.ctl.busy  # not yet: no progress for less than the settle time
    arm.hold(0.1, 0.2, load=1.0)
    outcome = arm.ctl.outcome
    assert outcome is not None and outcome.code is ErrorCode.HARDWARE_FAULT
    assert arm.ctl.fault_code is FaultCode.SELF_RIGHTING and arm.ctl.phase is Phase.FAULT
    assert outcome.message == (
        "self-righting failed: the righting arm stopped at 0.20 rad, short of its sweep pose "
        f"{arm.config.righting_sweep_rad:.2f} rad (no progress for {settle:.1f} s), the righting "
        "servo reported its present load at 1.00 of its 1.00 torque limit, and the tilt switch "
        "still read not upright: the robot is too heavy for the arm to roll"
    )
    assert arm.time_s == pytest.approx(0.01 + settle, abs=0.011)  # from its last progress


def test_the_overload_bit_alone_is_a_stall_and_its_words_say_so() -> None:
    arm = _Arm()
    arm.hold(0.3, 0.0, load=0.2, error=int(StatusError.OVERLOAD))
    arm.hold(arm.config.righting_settle_s, 0.0, load=0.2, error=int(StatusError.OVERLOAD))
    outcome = arm.ctl.outcome
    assert outcome is not None and arm.ctl.fault_code is FaultCode.SELF_RIGHTING
    assert "its present load 0.20 of its 1.00 torque limit and the OVERLOAD error bit" in (
        outcome.message
    )


def test_a_slow_arm_an_idle_servo_or_an_unknown_one_is_no_stall() -> None:
    """Progress by more than the tolerance restarts the wait; an arm that stopped without
    pushing (load low, no alarm) or is not heard is left to the timeout."""
    slow = _Arm()
    tol = slow.config.righting_tolerance_rad
    for k in range(1, 12):  # a step beyond the tolerance every 1.5 s, at the torque limit
        slow.hold(1.5, k * 1.2 * tol, load=1.0)
    assert slow.ctl.busy
    idle = _Arm()
    idle.hold(5.0, 0.3, load=0.5)
    assert idle.ctl.busy
    deaf = _Arm()
    deaf.hold(5.0, math.nan, load=math.nan)
    assert deaf.ctl.busy
    timed_out = idle.ctl
    idle.hold(idle.config.righting_timeout_s, 0.3, load=0.5)
    assert timed_out.outcome is not None and timed_out.outcome.code is ErrorCode.TIMEOUT
    assert timed_out.fault_code is FaultCode.SELF_RIGHTING
