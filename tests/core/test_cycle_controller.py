"""The cycle controller closes the loop with the simulated hopper: charge, hop, land, self-right."""

from __future__ import annotations

import math
from functools import cache

import pytest

from hopper_core.cycle import (
    CycleConfig,
    CycleController,
    ErrorCode,
    FaultCode,
    Operation,
    Phase,
    Sensors,
    TransitionRefusedError,
)
from hopper_core.dynamics import HopResult, simulate_hop
from hopper_core.errors import CommandError
from hopper_core.params import HopperParams, load_params
from hopper_core.world import ServoSpec
from hopper_core.world.hopper import DI_NUT_EXTENDED, DI_NUT_RETRACTED, HopperWorld, WorldParams
from hopper_core.world.standin import (
    DI_FOOT_CONTACT,
    DI_PAWL_ENGAGED,
    DI_UPRIGHT,
    MODE_WHEEL,
    NO_LOAD_SPEED_RAD_S,
)

SERVOS = [
    ServoSpec(1, "screw", MODE_WHEEL),
    ServoSpec(2, "pawl"),
    ServoSpec(3, "righting"),
    ServoSpec(4, "steering"),
]
STROKE_S = 2.0
DT = 0.01


@cache
def hop_result(charge: float) -> HopResult:
    return simulate_hop(load_params(), charge=charge)


def predict(_p: HopperParams, charge: float, _g: float, _ms: float, _md: float) -> HopResult:
    return hop_result(round(charge, 2))


class Rig:
    def __init__(self) -> None:
        self.world = HopperWorld(
            SERVOS, params=WorldParams(stroke_time_s=STROKE_S), predict=predict
        )
        config = CycleConfig(
            stroke_screw_rad=NO_LOAD_SPEED_RAD_S * STROKE_S, righting_sweep_rad=2.3
        )
        self.ctl = CycleController(config)
        self.phases: list[Phase] = []

    def sensors(self, **overrides: bool) -> Sensors:
        di = self.world.digital_inputs()
        servos = {r.id: r for r in self.world.servos()}
        values = dict(
            time_s=self.world.time_s,
            pawl_engaged=bool(di & DI_PAWL_ENGAGED),
            nut_retracted=bool(di & DI_NUT_RETRACTED),
            nut_extended=bool(di & DI_NUT_EXTENDED),
            foot_contact=bool(di & DI_FOOT_CONTACT),
            upright=bool(di & DI_UPRIGHT),
            screw_velocity_rad_s=servos[1].velocity,
            steering_rad=servos[4].position,
        )
        values.update(overrides)
        return Sensors(**values)  # type: ignore[arg-type]

    def tick(self) -> None:
        for setpoint in self.ctl.update(self.sensors()):
            self.world.command(setpoint)
        if self.ctl.awaiting_prediction:
            result = predict(self.world.hopper, self.ctl.charge_level, 9.81, 1.1, 0.7)
            vz = result.takeoff_speed_mps * math.sin(result.takeoff_angle_rad)
            self.ctl.set_prediction(2.0 * vz / 9.81)
        self.world.step(DT)
        if not self.phases or self.phases[-1] is not self.ctl.phase:
            self.phases.append(self.ctl.phase)

    def run(self, limit_s: float) -> None:
        t0 = self.world.time_s
        while self.ctl.busy:
            self.tick()
            assert self.world.time_s - t0 < limit_s, f"stuck in {self.ctl.phase.name}"


def ready_rig() -> Rig:
    rig = Rig()
    rig.tick()
    assert rig.ctl.phase is Phase.IDLE
    return rig


def test_a_whole_hop_charges_releases_lands_and_rights_itself() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.HOP, rig.sensors(), charge_level=1.0, heading_rad=0.4)
    rig.run(60.0)
    assert rig.ctl.outcome is not None and rig.ctl.outcome.code is ErrorCode.NONE, rig.ctl.outcome
    expected = [
        Phase.STEERING,
        Phase.RETRACT,
        Phase.CHARGE,
        Phase.LOCKED,
        Phase.RELEASE,
        Phase.TAKEOFF,
        Phase.FLIGHT,
        Phase.LANDING,
    ]
    assert rig.phases[1 : 1 + len(expected)] == expected
    jump = rig.world.jumps[-1]
    assert jump.charge == pytest.approx(1.0, abs=1e-3)
    assert jump.heading_rad == pytest.approx(0.4, abs=0.011)
    assert rig.world.x_m == pytest.approx(hop_result(1.0).landing_x_m * math.cos(jump.heading_rad))
    if not hop_result(1.0).landed_upright:
        assert Phase.SELF_RIGHTING in rig.phases
    assert rig.world.upright and rig.ctl.phase is Phase.IDLE


def test_charge_to_a_level_by_integrating_the_screw_speed() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.CHARGE, rig.sensors(), charge_level=0.6)
    rig.run(30.0)
    assert rig.ctl.phase is Phase.LOCKED
    # The estimate integrates the loaded screw speed the servo reports: it tracks the true nut.
    assert rig.ctl.charge_level == pytest.approx(0.6, abs=0.01)
    assert rig.world.charge_level == pytest.approx(0.6, abs=0.01)


def test_release_when_not_armed_is_refused() -> None:
    rig = ready_rig()
    with pytest.raises(TransitionRefusedError, match="release refused in IDLE") as info:
        rig.ctl.start(Operation.RELEASE, rig.sensors())
    assert info.value.code is ErrorCode.WRONG_PHASE and not rig.ctl.busy


def test_release_after_charge_waits_for_the_prediction() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.CHARGE, rig.sensors(), charge_level=0.5)
    rig.run(30.0)
    rig.ctl.start(Operation.RELEASE, rig.sensors())
    assert rig.ctl.awaiting_prediction
    rig.run(10.0)
    assert (
        rig.world.jumps and rig.ctl.outcome is not None and rig.ctl.outcome.code is ErrorCode.NONE
    )


def test_discharge_unloads_without_jumping() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.CHARGE, rig.sensors(), charge_level=0.7)
    rig.run(30.0)
    rig.ctl.start(Operation.DISCHARGE, rig.sensors())
    rig.run(30.0)
    assert rig.ctl.phase is Phase.IDLE and not rig.world.jumps
    assert rig.world.charge_level == 0.0 and rig.ctl.charge_level == 0.0


def test_abort_during_charge_holds_the_partial_charge() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.CHARGE, rig.sensors(), charge_level=1.0)
    while rig.ctl.phase is not Phase.CHARGE or rig.ctl.charge_level < 0.3:
        rig.tick()
    assert rig.ctl.abort(rig.sensors(), "operator") is Phase.LOCKED
    assert rig.ctl.outcome is not None and rig.ctl.outcome.code is ErrorCode.ABORTED
    level = rig.world.charge_level
    for _ in range(50):
        rig.tick()
    assert rig.world.charge_level == pytest.approx(level, abs=1e-9)  # the screw stopped


def test_guards_and_bad_requests() -> None:
    rig = ready_rig()
    with pytest.raises(TransitionRefusedError) as info:
        rig.ctl.start(Operation.CHARGE, rig.sensors(upright=False))
    assert info.value.code is ErrorCode.NOT_UPRIGHT
    with pytest.raises(CommandError, match="charge_level"):
        rig.ctl.start(Operation.CHARGE, rig.sensors(), charge_level=math.nan)
    with pytest.raises(CommandError, match="heading"):
        rig.ctl.start(Operation.STEER, rig.sensors(), heading_rad=math.inf)
    rig.ctl.start(Operation.STEER, rig.sensors(), heading_rad=0.3)
    with pytest.raises(CommandError, match="busy with steer"):
        rig.ctl.start(Operation.CHARGE, rig.sensors())


def test_a_servo_going_offline_faults_and_stops_the_screw() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.CHARGE, rig.sensors())
    rig.tick()
    commands = rig.ctl.update(rig.sensors(servos_online=False))
    assert rig.ctl.phase is Phase.FAULT and "offline" in rig.ctl.fault_text
    assert rig.ctl.fault_code is FaultCode.SERVO_OFFLINE
    # Safe hold: screw stopped, pawl and righting arm at rest, steering held where it is.
    steering_now = next(r.position for r in rig.world.servos() if r.id == 4)
    assert [(c.id, c.goal) for c in commands] == [(1, 0.0), (2, 0.0), (3, 0.0), (4, steering_now)]
    assert rig.ctl.outcome is not None and rig.ctl.outcome.code is ErrorCode.HARDWARE_FAULT
    assert rig.ctl.reset(rig.sensors()) in (Phase.IDLE, Phase.LOCKED)


def test_unreachable_heading_is_refused_and_the_long_way_round_is_taken() -> None:
    rig = ready_rig()
    with pytest.raises(CommandError, match="out of the steering servo's reach"):
        rig.ctl.start(Operation.STEER, rig.sensors(), heading_rad=3.0)
    rig.ctl.start(Operation.STEER, rig.sensors(), heading_rad=2.4)
    rig.run(10.0)
    # -2.4 rad is 1.48 rad away the short way (servo 2.4 -> 3.88: beyond its 2.5 rad limit),
    # so the robot turns the long way (servo to -2.4) and gets there.
    rig.ctl.start(Operation.STEER, rig.sensors(), heading_rad=-2.4)
    rig.run(10.0)
    assert rig.ctl.outcome is not None and rig.ctl.outcome.code is ErrorCode.NONE
    assert math.remainder(rig.world.heading_rad + 2.4, 2 * math.pi) == pytest.approx(0.0, abs=0.011)


def test_a_hop_the_battery_cannot_pay_for_is_refused_before_it_steers() -> None:
    rig = ready_rig()
    with pytest.raises(TransitionRefusedError) as info:
        rig.ctl.start(Operation.HOP, rig.sensors(energy_ok=False), heading_rad=0.5)
    assert info.value.code is ErrorCode.ENERGY_LOW
    assert rig.ctl.phase is Phase.IDLE and not rig.ctl.busy


def test_deadman_dropping_before_the_release_holds_the_charge_locked() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.CHARGE, rig.sensors(), charge_level=0.5)
    rig.run(30.0)
    rig.ctl.start(Operation.RELEASE, rig.sensors())
    rig.ctl.set_prediction(0.5)
    rig.ctl.update(rig.sensors(deadman=False))
    assert rig.ctl.phase is Phase.LOCKED and not rig.ctl.busy  # not a FAULT
    assert rig.ctl.outcome is not None and rig.ctl.outcome.code is ErrorCode.DEADMAN_RELEASED
    assert not rig.world.jumps


def test_abort_holds_the_steering_where_it_is() -> None:
    rig = ready_rig()
    rig.ctl.start(Operation.STEER, rig.sensors(), heading_rad=2.0)
    for _ in range(20):
        rig.tick()
    rig.ctl.abort(rig.sensors(), "operator")
    for _ in range(3):
        rig.tick()
    heading = rig.world.heading_rad
    for _ in range(50):
        rig.tick()
    assert rig.world.heading_rad == pytest.approx(heading, abs=1e-9)
    assert 0.0 < heading < 2.0


def test_restart_with_the_spring_armed_does_not_guess_the_charge() -> None:
    rig = Rig()
    rig.world.crouched = rig.world.pawl_engaged = True
    rig.world.nut = 0.7
    rig.tick()
    assert rig.ctl.phase is Phase.LOCKED and math.isnan(rig.ctl.charge_level)
    with pytest.raises(CommandError, match="charge unknown"):
        rig.ctl.start(Operation.RELEASE, rig.sensors())
    rig.ctl.start(Operation.DISCHARGE, rig.sensors())
    rig.run(30.0)
    assert rig.ctl.phase is Phase.IDLE and rig.ctl.charge_level == 0.0
