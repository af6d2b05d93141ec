"""The cycle's self-righting against the world's righting mechanics (issue 25), without ROS.

The supervisor predicts the hop (its landing model's rest and righting), the world lands and
rights the robot by the same mechanics, and the cycle's SELF_RIGHTING phase judges by what the
servos (the righting arm's position) and the board (the tilt switch) report. The hop's result
carries the predicted rest beside what the tilt switch saw.
"""

from __future__ import annotations

from concurrent.futures import Future
from typing import Any

import pytest
from _world_helpers import hop_result, predict, table

from hopper_core.cycle import CycleConfig, ErrorCode, FaultCode, Operation, Phase
from hopper_core.cycle.controller import Outcome
from hopper_core.cycle.observe import LandedPose
from hopper_core.cycle.supervisor import Clocks, CycleSupervisor, SupervisorConfig
from hopper_core.dynamics import RestPose
from hopper_core.params import HopperParams, load_params
from hopper_core.power.spring import SpringEnergyCurve
from hopper_core.world import HopperWorld, StandInServos, WorldParams, nut_stroke_m

DT = 0.01


class _Predictor:
    """The model behind the supervisor, answering at once (the shipped model, cached)."""

    alive = False

    def warm(self) -> None:
        self.alive = True

    def submit(self, p: HopperParams, c: float, g: float, ms: float, md: float) -> Future[Any]:
        future: Future[Any] = Future()
        future.set_result(predict(p, c, g, ms, md))
        return future

    def stop(self, kill: bool = False) -> None:
        self.alive = False


class _Rig:
    """World and supervisor on one manual clock, both with the landing model on."""

    def __init__(self, **config: Any) -> None:
        t = table(stroke_s=2.0)
        self.servos = StandInServos(t)
        self.world = HopperWorld(
            t, self.servos, params=WorldParams(tumble_to_rest=True), predict=predict
        )
        hopper = load_params()
        self.sup = CycleSupervisor(
            SupervisorConfig(odometry_from_rest=True, **config),
            CycleConfig.from_table(t, nut_stroke_m(hopper)),
            t,
            hopper,
            _Predictor(),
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
