"""The simulated hopper: retract, charge under load, release and jump, land, self-right, steer."""

from __future__ import annotations

import math
import random
from dataclasses import replace
from functools import cache

import pytest
from _world_helpers import hop_with_righting_torque, table, with_righting_torque

from hopper_core.devices.loopback import EmulatorTransport
from hopper_core.devices.servo_bus import (
    OVERLOAD_AFTER_S,
    OVERLOAD_TORQUE_FACTOR,
    ServoBusEmulator,
)
from hopper_core.drivers.servo_bus import Command, ServoBusDriver
from hopper_core.drivers.servo_config import BusSettings
from hopper_core.dynamics import HopResult, RestPose, RestState, simulate_hop
from hopper_core.errors import CommandError, ConfigError
from hopper_core.params import HopperParams
from hopper_core.protocol import control_table as ct
from hopper_core.protocol.cds5500 import StatusError
from hopper_core.robot import (
    MODE_JOINT,
    MODE_WHEEL,
    NO_LOAD_SPEED_RAD_S,
    NOMINAL_VOLTAGE_V,
    STALL_TORQUE_NM,
    ServoReading,
    ServoRole,
    ServoSetpoint,
    ServoTable,
)
from hopper_core.robot import DigitalInput as DI  # noqa: N817
from hopper_core.timebase import ManualClock
from hopper_core.world import (
    EmulatedServos,
    HopperWorld,
    JumpPendingError,
    JumpRecord,
    StandInServos,
    WorldParams,
)
from hopper_core.world.hopper import RIGHTING_START_RAD

DT = 0.01


@cache
def _hop(charge: float) -> HopResult:
    from hopper_core.params import load_params

    return simulate_hop(load_params(), charge=charge)


def predict(_p: HopperParams, charge: float, _g: float, _ms: float, _md: float) -> HopResult:
    return _hop(round(charge, 3))


def make_world(**kw: float) -> HopperWorld:
    """The world with the landing model on (tumble_to_rest), unless a test says otherwise."""
    t = table(stroke_s=2.0)
    kw.setdefault("tumble_to_rest", True)
    return HopperWorld(t, StandInServos(t), params=WorldParams(**kw), predict=predict)


def run_until(world: HopperWorld, done: object, limit_s: float) -> float:
    t0 = world.time_s
    while not done():  # type: ignore[operator]
        world.step(DT)
        assert world.time_s - t0 < limit_s, "condition not reached in time"
    return world.time_s - t0


def screw(world: HopperWorld, speed: float) -> None:
    world.servo_bank.command(ServoSetpoint(id=1, mode=MODE_WHEEL, goal=speed))


def test_retract_crouches_and_engages_the_pawl() -> None:
    world = make_world()
    assert world.digital_inputs() & DI.NUT_EXTENDED and not world.pawl_engaged
    screw(world, -NO_LOAD_SPEED_RAD_S)
    took = run_until(world, lambda: world.digital_inputs() & DI.NUT_RETRACTED, 5.0)
    assert took == pytest.approx(2.0, abs=2 * DT)  # a full stroke at no-load speed
    world.step(DT)
    assert world.digital_inputs() & DI.PAWL_ENGAGED
    assert world.charge_level == 0.0


def test_charging_is_slowed_by_the_spring_and_stores_energy() -> None:
    world = make_world()
    screw(world, -NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.pawl_engaged, 5.0)
    e0 = world.spring_energy_j
    screw(world, NO_LOAD_SPEED_RAD_S)
    took = run_until(world, lambda: world.digital_inputs() & DI.NUT_EXTENDED, 10.0)
    assert took > 2.0 * 1.2  # loaded: slower than the unloaded stroke
    assert world.charge_level == pytest.approx(1.0, abs=1e-3)
    assert world.spring_energy_j > e0 > 0.0
    screw_reading = next(r for r in world.servo_bank.readings(world.time_s) if r.id == 1)
    assert screw_reading.load == pytest.approx(1.0, abs=1e-3)


def charged_world(level: float) -> HopperWorld:
    world = make_world()
    screw(world, -NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.pawl_engaged, 5.0)
    screw(world, NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.nut >= level, 10.0)
    screw(world, 0.0)
    return world


def _release_at_heading(world: HopperWorld, heading: float) -> JumpRecord:
    world.servo_bank.command(ServoSetpoint(id=4, mode=MODE_JOINT, goal=heading, speed=0.0))
    run_until(world, lambda: abs(world.heading_rad - heading) < 1e-9, 2.0)
    world.servo_bank.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.8))
    jump = None
    while jump is None:
        jump = world.step(DT)
        assert world.time_s < 60.0
    return jump


def test_release_jumps_as_the_model_predicts_and_lands_where_it_says() -> None:
    world = charged_world(1.0)
    jump = _release_at_heading(world, 0.5)
    result = _hop(1.0)
    rest = result.rest
    assert rest is not None and rest.at_rest
    assert jump.result is result and jump.charge == pytest.approx(1.0, abs=1e-3)
    assert jump.rest is rest
    assert not world.pawl_engaged
    t_release = jump.release_time_s
    run_until(world, lambda: world.airborne, 1.0)
    assert not world.digital_inputs() & DI.FOOT_CONTACT
    run_until(world, lambda: not world.airborne, 2.0)
    # Touchdown when the landing model says (to a step), then the tumble: down, not still.
    assert world.time_s - t_release == pytest.approx(rest.touchdown_time_s, abs=DT + 1e-9)
    if rest.rest_time_s - rest.touchdown_time_s > DT:
        assert world.tumbling and not world.upright
    run_until(world, lambda: not world.tumbling, 20.0)
    assert world.time_s - t_release == pytest.approx(rest.rest_time_s, abs=DT + 1e-9)
    # At rest on the model's rest point along the heading, in its pose.
    assert world.x_m == pytest.approx(rest.rest_x_m * math.cos(0.5))
    assert world.y_m == pytest.approx(rest.rest_x_m * math.sin(0.5))
    assert world.heading_rad == pytest.approx(0.5 + rest.yaw_rad)
    assert bool(world.digital_inputs() & DI.UPRIGHT) == rest.upright


def test_without_the_landing_model_the_world_lands_one_com_range_ahead() -> None:
    world = charged_world(1.0)
    world.params = WorldParams(tumble_to_rest=False)
    _release_at_heading(world, 0.5)
    result = _hop(1.0)
    run_until(world, lambda: world.airborne, 1.0)
    run_until(world, lambda: not world.airborne, 2.0)
    assert world.x_m == pytest.approx(result.range_m * math.cos(0.5))
    assert world.y_m == pytest.approx(result.range_m * math.sin(0.5))
    assert bool(world.digital_inputs() & DI.UPRIGHT) == result.landed_upright


def _landed_down(world: HopperWorld) -> RestState:
    """Release at full charge and wait until the robot lies at rest, not upright."""
    jump = _release_at_heading(world, 0.0)
    rest = jump.rest
    assert rest is not None and not rest.upright, "the full-charge hop lands upright"
    run_until(world, lambda: world.time_s >= jump.release_time_s + rest.rest_time_s + DT, 20.0)
    assert not world.airborne and not world.tumbling
    assert not world.digital_inputs() & DI.UPRIGHT
    return rest


def test_righting_follows_its_mechanics_time_and_moves_the_com() -> None:
    world = charged_world(1.0)
    rest = _landed_down(world)
    plan = rest.righting
    assert plan is not None and plan.success, plan
    x0 = world.x_m
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.3))
    took = run_until(world, lambda: world.upright, 30.0)
    # Not before the model's righting time (and the sweep past the angle).
    assert took >= plan.duration_s - DT
    assert world.digital_inputs() & DI.UPRIGHT
    assert world.x_m == pytest.approx(x0 + plan.com_shift_m)
    # The odometry's step: the rest point after the righting, from the start.
    start = world.jumps[-1].start_xy_m
    assert (world.x_m, world.y_m) == pytest.approx(rest.rest_point(start, 0.0, righted=True))


def _step_current_a(world: HopperWorld) -> float:
    """One step; the current the electronics and the servos drew in it (A, fully served)."""
    volts, before = world.battery_voltage_v, world.load_j
    world.step(DT)
    return (world.load_j - before) / (volts * DT)


def _righting_servo_draw(world: HopperWorld, limit_s: float) -> tuple[list[float], float]:
    """Sweep the righting arm of a robot lying at rest; per step while it is still down with
    the arm out, the righting servo's current (A: the step's draw less the same robot's with
    that servo's torque off). Returns those currents and the time until upright (inf: not)."""
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=0.0, torque_enable=False))
    others = _step_current_a(world)
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.3))
    draws: list[float] = []
    t0 = world.time_s
    while not world.upright and world.time_s - t0 < limit_s:
        current = _step_current_a(world)
        if world.servo_bank.position(3) >= RIGHTING_START_RAD and not world.upright:
            draws.append(current - others)
    return draws, world.time_s - t0 if world.upright else math.inf


def test_a_righting_draws_the_charge_its_mechanics_say() -> None:
    """The righting servo's battery draw over the roll is the mechanics' (charge_as over
    duration_s), not the arm's speed share; after it, the arm holds as any servo does."""
    world = charged_world(1.0)
    rest = _landed_down(world)
    plan = rest.righting
    assert plan is not None and plan.success
    assert plan.charge_as * NOMINAL_VOLTAGE_V == pytest.approx(plan.energy_j, rel=1e-12)
    draws, took = _righting_servo_draw(world, 30.0)
    assert math.isfinite(took)
    # Each step of the roll at the mechanics' mean current; the roll lasts its time (to a step).
    assert draws == pytest.approx([plan.mean_current_a] * len(draws), rel=1e-9)
    drawn = sum(draws) * DT
    assert plan.charge_as - 1e-9 <= drawn <= plan.charge_as + plan.mean_current_a * DT + 1e-9


def test_a_pose_the_model_cannot_right_stays_down_after_its_attempt_s_draw() -> None:
    """Charge 0.3 lands on its back where the arm's range cannot roll it (the model's own
    answer, no stand-in): the world keeps it down; the servo draws the attempt's charge."""
    world = charged_world(0.3)
    jump = _release_at_heading(world, 0.0)
    rest = jump.rest
    assert rest is not None and rest.pose is RestPose.ON_BACK
    plan = rest.righting
    assert plan is not None and not plan.success and "range" in plan.reason
    assert plan.peak_torque_nm <= plan.torque_limit_nm  # within its torque: the range ran out
    run_until(world, lambda: world.time_s >= jump.release_time_s + rest.rest_time_s + DT, 20.0)
    # It rests where the model says (ahead of the release), on its back: the switch off.
    assert (world.x_m, world.y_m) == pytest.approx(rest.rest_point(jump.start_xy_m, 0.0))
    assert world.x_m > 0.0 and not world.upright
    draws, took = _righting_servo_draw(world, plan.duration_s + 5.0)
    assert took == math.inf and not world.digital_inputs() & DI.UPRIGHT
    attempt = draws[: math.ceil(plan.duration_s / DT - 1e-9)]
    assert attempt == pytest.approx([plan.mean_current_a] * len(attempt), rel=1e-9)
    assert max(draws[len(attempt) :]) < 0.5 * plan.mean_current_a  # then it holds


def test_a_righting_the_mechanics_refuse_leaves_the_robot_down() -> None:
    hop = _hop(1.0)
    assert hop.rest is not None and hop.rest.righting is not None
    failed = replace(hop.rest.righting, success=False, reason="test: the servo stalls")
    refused = replace(hop, rest=replace(hop.rest, righting=failed))
    t = table(stroke_s=2.0)
    world = HopperWorld(
        t, StandInServos(t), params=WorldParams(tumble_to_rest=True), predict=lambda *_a: refused
    )
    screw(world, -NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.pawl_engaged, 5.0)
    screw(world, NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.nut >= 1.0, 10.0)
    screw(world, 0.0)
    _landed_down(world)
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.3))
    for _ in range(int(30.0 / DT)):
        world.step(DT)
    assert not world.upright and not world.digital_inputs() & DI.UPRIGHT


def _charged(world: HopperWorld, level: float) -> HopperWorld:
    """Retract, then charge ``world`` to ``level`` and stop the screw."""
    screw(world, -NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.pawl_engaged, 5.0)
    screw(world, NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.nut >= level, 10.0)
    screw(world, 0.0)
    return world


def _righting_reading(world: HopperWorld) -> ServoReading:
    bank = world.servo_bank
    assert isinstance(bank, StandInServos)
    return next(r for r in bank.readings(world.time_s) if r.id == 3)


def _sweep_against_a_stall(world: HopperWorld, seconds: float) -> list[tuple[float, float]]:
    """Sweep the righting arm of a robot lying at rest for ``seconds``; per step: the time
    since the command and the righting servo's current (A, as in _righting_servo_draw)."""
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=0.0, torque_enable=False))
    others = _step_current_a(world)
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.3))
    t0 = world.time_s
    out: list[tuple[float, float]] = []
    while world.time_s - t0 < seconds - 1e-9:
        current = _step_current_a(world)
        out.append((world.time_s - t0, current - others))
        assert not world.upright and not world.digital_inputs() & DI.UPRIGHT
    return out


def test_a_weaker_righting_servo_stalls_where_the_roll_asks_more_than_it_gives() -> None:
    """The full-charge rest rolls over once, asking 1.46 N*m at its start: a righting servo
    of 0.9 of that cannot move the robot at all. The arm stays at its rest pose (the start of
    that roll), the servo drives at its torque limit and draws that drive's current; held so
    for OVERLOAD_AFTER_S it raises OVERLOAD and keeps OVERLOAD_TORQUE_FACTOR of its torque."""
    t = table(stroke_s=2.0)
    plan = _hop(1.0).rest.righting  # type: ignore[union-attr]
    assert plan is not None and plan.success and plan.roll_demand[0][0] == 0.0
    weak_nm = 0.9 * plan.peak_torque_nm
    weak = with_righting_torque(t, weak_nm)
    world = HopperWorld(
        weak, StandInServos(weak), params=WorldParams(tumble_to_rest=True), predict=predict
    )
    _landed_down(_charged(world, 1.0))
    assert plan.stall_sweep_rad(weak_nm) == 0.0
    assert world.righting_stall_rad == t.by_role(ServoRole.RIGHTING).pose("rest") == 0.0
    limit = weak_nm / STALL_TORQUE_NM  # the servo's torque limit, fraction of stall torque
    amps = world.params.servo_current_a
    draws = _sweep_against_a_stall(world, 2.0 * plan.duration_s + 1.0)
    assert world.servo_bank.position(3) == 0.0 and world.servo_bank.velocity(3) == 0.0
    for since, current in draws:
        overloaded = since > OVERLOAD_AFTER_S + 1e-9
        drive = limit * (OVERLOAD_TORQUE_FACTOR if overloaded else 1.0)
        assert current == pytest.approx(amps * min(1.0, 0.1 + drive), rel=1e-9), since
    reading = _righting_reading(world)
    assert reading.error == StatusError.OVERLOAD and reading.torque_enabled
    assert reading.load == pytest.approx(OVERLOAD_TORQUE_FACTOR * limit, rel=1e-12)


@cache
def _torque_failure() -> HopResult:
    """Charge 0.9 with a righting servo of 1.4 N*m: the model's own answer is a torque
    failure in its second roll (the first, 0.51 N*m, it can push)."""
    hop = hop_with_righting_torque(0.9, 1.4)
    assert hop.rest is not None and hop.rest.righting is not None
    return hop


def test_a_righting_that_fails_by_torque_stops_the_arm_where_the_roll_stalls() -> None:
    hop = _torque_failure()
    plan = hop.rest.righting  # type: ignore[union-attr]
    assert plan is not None and not plan.success and plan.failed_by_torque
    assert plan.reason.startswith("roll 2 needs 1.46 N*m at the righting servo, it gives 1.40")
    stall = plan.stall_sweep_rad()
    assert stall == plan.roll_demand[1][0] == pytest.approx(0.444, abs=1e-3)
    weak = with_righting_torque(table(stroke_s=2.0), 1.4)
    bank = StandInServos(weak)
    world = HopperWorld(
        weak, bank, params=WorldParams(tumble_to_rest=True), predict=lambda *_a: hop
    )
    _landed_down(_charged(world, 0.9))
    assert world.righting_stall_rad == pytest.approx(stall, abs=1e-15)
    limit = 1.4 / STALL_TORQUE_NM
    bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.3))
    t0 = world.time_s
    seen: list[tuple[float, float, float, int]] = []  # since, position, load, error
    while world.time_s - t0 < 3.0:
        world.step(DT)
        r = _righting_reading(world)
        seen.append((world.time_s - t0, r.position, r.load, r.error))
        assert not world.upright and not world.digital_inputs() & DI.UPRIGHT
    # Out at its speed limit to the stall angle (a step's rounding), then held there.
    reach = stall / weak.by_role(ServoRole.RIGHTING).max_speed
    stopped = [x for x in seen if x[0] > reach + DT]
    assert all(p == pytest.approx(stall, abs=1e-12) for _, p, _, _ in stopped)
    assert bank.velocity(3) == 0.0
    assert not world.at_rest  # pushing: its drive and its alarm's time run on (no rest)
    # At its torque limit until OVERLOAD_AFTER_S against the robot, then the alarm and the
    # torque it keeps.
    held = [x for x in stopped if x[0] < reach + OVERLOAD_AFTER_S - DT]
    assert held and all(load == limit and error == 0 for _, _, load, error in held)
    alarmed = [x for x in stopped if x[3]]
    assert alarmed[0][0] == pytest.approx(reach + OVERLOAD_AFTER_S, abs=2 * DT)
    assert all(e == StatusError.OVERLOAD for _, _, _, e in alarmed)
    assert alarmed[-1][2] == pytest.approx(OVERLOAD_TORQUE_FACTOR * limit, rel=1e-12)
    # The robot is not in the way back: the arm returns to rest.
    bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=0.0))
    run_until(world, lambda: bank.position(3) == 0.0, 1.0)
    world.step(DT)
    assert not world.upright and world.at_rest


def test_the_wire_face_reports_the_stall_s_load_and_overload_to_the_driver() -> None:
    """The same stall on the sim-wire face: the emulated CDS5500 behind the real driver stops
    at the model's angle, and its present load (register 40) and status error byte say it."""
    hop = _torque_failure()
    stall = hop.rest.righting.stall_sweep_rad()  # type: ignore[union-attr]
    weak = with_righting_torque(table(stroke_s=2.0), 1.4)
    clock = ManualClock(100.0)
    bus = ServoBusEmulator(weak.ids, random.Random(3), start_time=100.0)
    world = HopperWorld(
        weak,
        EmulatedServos(bus, weak, origin=100.0),
        params=WorldParams(tumble_to_rest=True),
        predict=lambda *_a: hop,
    )
    driver = ServoBusDriver(
        lambda: EmulatorTransport(bus, clock),
        clock,
        clock.advance,
        BusSettings(port="emulated"),
        list(weak.servos),
    )
    driver.open()

    def run(seconds: float) -> None:
        end = clock.monotonic() + seconds
        while clock.monotonic() < end:
            driver.step()
            clock.advance(DT)
            while world.time_s < clock.monotonic() - 100.0:
                world.step(DT)

    def righting() -> ServoReading:
        return next(s for s in driver.states if s.id == 3)

    world.pawl_engaged, world.crouched, world.nut = True, False, 0.9
    driver.apply([Command(2, MODE_JOINT, goal=0.8)])
    run(0.5)
    assert world.jump_count == 1
    rest = world.jumps[-1].rest
    assert rest is not None
    run(rest.rest_time_s)
    assert not world.upright and not world.tumbling
    assert world.righting_stall_rad == pytest.approx(stall, abs=1e-15)
    driver.apply([Command(3, MODE_JOINT, goal=2.3)])
    run(0.2 + 0.5)  # out to the stall angle, then half the overload's time against it
    r = righting()
    word = round(1.4 / STALL_TORQUE_NM * 1023)  # the max torque the driver wrote (EEPROM 14)
    assert r.position == pytest.approx(stall, abs=1.0 / ct.TICKS_PER_RAD)
    assert r.load == pytest.approx(word / 1023, abs=1e-12) and r.error == 0
    run(OVERLOAD_AFTER_S)
    r = righting()
    assert r.error & StatusError.OVERLOAD and r.torque_enabled
    assert r.position == pytest.approx(stall, abs=1.0 / ct.TICKS_PER_RAD)
    assert abs(r.load) < 0.5 * word / 1023  # the torque it keeps after the alarm
    assert not world.upright


def test_self_righting_needs_the_full_sweep() -> None:
    world = make_world(righting_angle_rad=2.0)
    world.upright = False  # down without a landing model's rest: the angle alone decides
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=1.9))
    for _ in range(200):
        world.step(DT)
    assert not world.upright
    world.servo_bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.1))
    run_until(world, lambda: world.upright, 2.0)


def test_a_joint_servo_follows_the_motor_law_under_a_load_and_its_torque_limit() -> None:
    """Joint mode as wheel mode: the drive is clipped to the torque limit, a load slows the
    output, one beyond the torque back-drives it (OVERLOAD at once); no torque, no motion."""
    t = table()
    bank = StandInServos(t)
    speed = t.by_role(ServoRole.RIGHTING).max_speed
    bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.0))
    bank.step(DT)
    assert bank.velocity(3) == pytest.approx(speed, rel=1e-12)
    assert bank.load(3) == pytest.approx(speed / NO_LOAD_SPEED_RAD_S, rel=1e-12)
    bank.set_load(3, -0.5 * STALL_TORQUE_NM)  # against the motion, half the stall torque
    bank.step(DT)
    assert bank.velocity(3) == pytest.approx(0.5 * NO_LOAD_SPEED_RAD_S, rel=1e-12)
    assert bank.load(3) == 1.0 and bank.error(3) == 0
    bank.set_load(3, -1.2 * STALL_TORQUE_NM)  # more than it gives: turned back
    x = bank.position(3)
    bank.step(DT)
    assert bank.position(3) < x and bank.error(3) == StatusError.OVERLOAD
    bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.0, torque_enable=False))
    bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=2.0))  # torque on again: cleared
    bank.set_load(3, 0.0)
    assert bank.error(3) == 0
    bank.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=-2.0, torque_limit=0.0))
    x = bank.position(3)
    bank.step(DT)
    assert bank.position(3) == x and bank.velocity(3) == 0.0


def test_screw_refuses_joint_mode_and_unknown_servos_are_refused() -> None:
    world = make_world()
    with pytest.raises(CommandError, match="wheel mode only"):
        world.servo_bank.command(ServoSetpoint(id=1, mode=MODE_JOINT, goal=0.0))
    with pytest.raises(CommandError, match="servo id 9 is not configured"):
        world.servo_bank.command(ServoSetpoint(id=9, mode=MODE_JOINT, goal=0.0))


def test_battery_drains_while_charging_and_the_board_reports_it() -> None:
    world = make_world(solar_power_w=0.0)
    soc0 = world.soc
    screw(world, -NO_LOAD_SPEED_RAD_S)
    run_until(world, lambda: world.pawl_engaged, 5.0)
    assert world.soc < soc0
    adc = {s.name: s for s in world.board().adc}
    assert adc["battery_current"].value < 0.0
    assert adc["battery_voltage"].value == pytest.approx(world.battery_voltage_v, abs=10.0 / 1023)


def test_world_needs_its_four_servos() -> None:
    t = table()
    two = ServoTable(t.servos[:2], "two servos")
    with pytest.raises(ConfigError, match="no servo with role righting"):
        HopperWorld(two, StandInServos(two))


def _state(world: HopperWorld) -> tuple[object, ...]:
    bank = world.servo_bank
    return (
        world.time_s,
        world.nut,
        world.pawl_engaged,
        world.crouched,
        world.airborne,
        world.upright,
        world.x_m,
        world.y_m,
        world.heading_rad,
        world.soc,
        world.jump_count,
        tuple((bank.position(i), bank.velocity(i)) for i in (1, 2, 3, 4)),
    )


def _script(world: HopperWorld, t: float) -> None:
    """Retract, charge to 0.7, steer while tripping the pawl (commands by time)."""
    bank = world.servo_bank
    if t == 0:
        screw(world, -NO_LOAD_SPEED_RAD_S)
    elif world.pawl_engaged and world.nut <= 0.01 and bank.velocity(1) < 0.0:
        screw(world, NO_LOAD_SPEED_RAD_S)
    elif world.pawl_engaged and world.nut >= 0.7 and bank.velocity(1) > 0.0:
        screw(world, 0.0)
        # Steering and the pawl move in the same steps: the landing uses the heading at release.
        bank.command(ServoSetpoint(id=4, mode=MODE_JOINT, goal=0.4, speed=2.0))
        bank.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.8))


def test_a_deferred_jump_waits_then_plays_exactly_as_an_inline_one() -> None:
    t = table(stroke_s=2.0)
    inline = HopperWorld(t, StandInServos(t), predict=predict)
    deferred = HopperWorld(t, StandInServos(t), predict=predict, defer_jumps=True)
    records = {}
    steps = 0
    while steps < 2500:
        for w in (inline, deferred):
            _script(w, steps)
        jump = inline.step(DT)
        if jump is not None:
            records["inline"] = jump
        assert deferred.step(DT) is None
        request = deferred.pending_jump
        if request is not None:
            assert jump is not None  # both released in the same step
            with pytest.raises(JumpPendingError, match="waits for its takeoff"):
                deferred.step(DT)
            held = _state(deferred)
            assert held[0] == request.release_time_s == jump.release_time_s
            records["deferred"] = deferred.resolve_jump(deferred.compute_jump(request))
            assert deferred.pending_jump is None
            now = _state(deferred)  # resolving moves nothing; it counts the jump
            assert now[:10] == held[:10] and now[11] == held[11] and now[10] == held[10] + 1
        assert _state(deferred) == _state(inline), steps
        steps += 1
    a, b = records["inline"], records["deferred"]
    assert a == b and b.result is _hop(round(b.charge, 3))
    assert a.heading_rad != 0.0 and b.landing_xy_m == a.landing_xy_m
    assert deferred.x_m == pytest.approx(a.landing_xy_m[0])


def test_a_deferred_jump_is_the_takeoff_model_s_own_answer() -> None:
    from hopper_core.params import load_params

    t = table(stroke_s=2.0)
    world = HopperWorld(t, StandInServos(t), params=WorldParams(mu_s=1.0), defer_jumps=True)
    world.pawl_engaged, world.crouched, world.nut = True, False, 0.6
    world.servo_bank.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.8))
    run_until(world, lambda: world.pending_jump is not None, 2.0)
    request = world.pending_jump
    assert request is not None and request.charge == 0.6 and request.mu_s == 1.0
    record = world.resolve_jump(world.compute_jump(request))
    direct = simulate_hop(load_params(), charge=0.6, gravity=9.81, mu_s=1.0, mu_d=0.7)
    assert record.result.report() == direct.report()
    assert (record.result.liftoff_q == direct.liftoff_q).all()


def test_an_abandoned_jump_spends_the_spring_and_moves_nobody() -> None:
    t = table(stroke_s=2.0)
    world = HopperWorld(t, StandInServos(t), predict=predict, defer_jumps=True)
    world.pawl_engaged, world.nut = True, 0.5
    world.servo_bank.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.8))
    run_until(world, lambda: world.pending_jump is not None, 2.0)
    world.abandon_jump()
    with pytest.raises(JumpPendingError, match="no jump is pending"):
        world.abandon_jump()
    world.step(DT)
    assert (world.jump_count, world.x_m, world.pawl_engaged, world.airborne) == (
        0,
        0.0,
        False,
        False,
    )


def test_the_pack_voltage_is_the_battery_model_s_curve() -> None:
    from hopper_core.power.battery import open_circuit_voltage

    world = make_world(battery_resistance_ohm=0.1)
    for soc in (0.0, 0.03, 0.1, 0.55, 0.8, 0.999, 1.0):
        world.soc = soc
        expected = open_circuit_voltage(soc, 2) + world.sensor_values()["battery_current"] * 0.1
        assert world.battery_voltage_v == pytest.approx(expected, abs=1e-12)


def test_a_jumps_simulated_report_carries_the_rest_only_where_the_world_played_it() -> None:
    def jump_of(tumble: bool) -> JumpRecord:
        world = make_world(tumble_to_rest=tumble)
        screw(world, -NO_LOAD_SPEED_RAD_S)
        run_until(world, lambda: world.pawl_engaged, 5.0)
        screw(world, NO_LOAD_SPEED_RAD_S)
        run_until(world, lambda: world.nut >= 1.0, 10.0)
        screw(world, 0.0)
        world.servo_bank.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.8))
        run_until(world, lambda: bool(world.jumps), 5.0)
        return world.jumps[-1]

    for tumble in (False, True):
        jump = jump_of(tumble)
        assert jump.result.rest is not None  # the model computed it either way
        assert (jump.played.rest is not None) == tumble
        assert jump.played.range_m == jump.result.range_m
