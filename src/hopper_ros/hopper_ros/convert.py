"""Every conversion between hopper_core types and hopper_msgs, in one place.

Nodes call these and nothing else to cross the boundary, so a field added to a message or a
core type has one place to be mapped.
"""

from __future__ import annotations

import math
from typing import Any

from builtin_interfaces.msg import Time

from hopper_core.dynamics import HopResult
from hopper_core.errors import CommandError
from hopper_core.lunar.planner import Action, Decision
from hopper_core.robot import AdcSample, BoardReading, ServoReading, ServoSetpoint
from hopper_core.robot.board import WakeSettings
from hopper_msgs.msg import (
    BoardState,
    EnergyBudget,
    ServoCommand,
    ServoCommands,
    ServoState,
    TakeoffReport,
)
from hopper_msgs.srv import Hibernate


def takeoff_report(result: HopResult, source: int, hop_number: int, stamp: Any) -> TakeoffReport:
    """hopper_msgs/TakeoffReport from a model result (field for field, see docs/dynamics.md)."""
    s = result.series
    report = TakeoffReport(
        source=source,
        hop_number=hop_number,
        gravity=result.gravity_mps2,
        charge_level=result.charge,
        mu_s=result.mu_s,
        mu_d=result.mu_d,
        spring_energy=result.spring_energy_j,
        takeoff_speed=result.takeoff_speed_mps,
        takeoff_angle=result.takeoff_angle_rad,
        takeoff_duration=result.takeoff_duration_s,
        kinetic_energy=result.kinetic_energy_j,
        range=result.range_m,
        apex=result.apex_m,
        slide=result.slide_m,
        s1_initial=result.s1_initial_m,
        peak_normal_force=result.peak_fn_n,
        peak_tangential_force=result.peak_ft_n,
        constraint_residual_max=result.constraint_residual_max,
        contact_end=TakeoffReport.CONTACT_END_LIFTOFF,
        landed_upright=result.landed_upright,
        landing_x=result.landing_x_m,
        t=s.t.tolist(),
        normal_force=s.normal_force.tolist(),
        tangential_force=s.tangential_force.tolist(),
        spring_force=s.spring_force.tolist(),
        s1=s.s1.tolist(),
        s0=s.s0.tolist(),
        q1=s.q1.tolist(),
    )
    _rest_fields(report, result)
    report.header.stamp = stamp
    report.header.frame_id = "base_link"
    return report


#: hopper_msgs/TakeoffReport REST_* by the landing model's pose name.
REST_POSE = {
    "UPRIGHT": TakeoffReport.REST_UPRIGHT,
    "ON_SIDE": TakeoffReport.REST_ON_SIDE,
    "ON_BACK": TakeoffReport.REST_ON_BACK,
}


def _rest_fields(report: TakeoffReport, result: HopResult) -> None:
    """The landing model's rest and righting (unknown: REST_UNKNOWN and NaN)."""
    rest = result.rest
    nan = math.nan
    if rest is None or not rest.at_rest:
        report.rest_pose = TakeoffReport.REST_UNKNOWN
        report.rest_x = report.rest_time = report.righting_time = report.righting_energy = nan
        report.righting_possible = False
        return
    report.rest_pose = REST_POSE[rest.pose.name]
    report.rest_x, report.rest_time = rest.rest_x_m, rest.rest_time_s
    r = rest.righting
    report.righting_possible = r is None or r.success
    if r is None:
        report.righting_time = report.righting_energy = 0.0
    else:
        report.righting_time = r.duration_s if r.success else nan
        report.righting_energy = r.energy_j if r.success else nan


# ----- the hardware contract (hopper_core.robot) <-> hopper_msgs -----------------------------


def stamp_s(t: Time) -> float:
    """builtin_interfaces/Time as seconds (float)."""
    return float(t.sec) + float(t.nanosec) * 1e-9


def time_msg(t_s: float) -> Time:
    """builtin_interfaces/Time for ``t_s`` seconds (a sim time, or a clock's reading)."""
    if not math.isfinite(t_s) or t_s < 0.0:
        return Time()
    sec = math.floor(t_s)
    return Time(sec=int(sec), nanosec=min(999_999_999, round((t_s - sec) * 1e9)))


def setpoint(c: ServoCommand) -> ServoSetpoint:
    """A core setpoint from hopper_msgs/ServoCommand (no checks: the servo table checks)."""
    return ServoSetpoint(
        id=int(c.id),
        mode=int(c.mode),
        goal=float(c.goal),
        speed=float(c.speed),
        torque_limit=float(c.torque_limit),
        torque_enable=bool(c.torque_enable),
    )


def servo_commands(setpoints: list[ServoSetpoint], stamp: Any) -> ServoCommands:
    """hopper_msgs/ServoCommands: one command per setpoint, in order."""
    out = ServoCommands()
    out.header.stamp = stamp
    out.commands = [servo_command(sp) for sp in setpoints]
    return out


def servo_command(sp: ServoSetpoint) -> ServoCommand:
    return ServoCommand(
        id=sp.id,
        mode=int(sp.mode),
        goal=float(sp.goal),
        speed=float(sp.speed),
        torque_limit=float(sp.torque_limit),
        torque_enable=sp.torque_enable,
    )


def servo_state(r: ServoReading, stamp: Time, slow_stamp: Time | None = None) -> ServoState:
    """hopper_msgs/ServoState from a reading; an offline servo's values are NaN (unknown)."""
    s = ServoState()
    s.id, s.name, s.mode = r.id, r.name, int(r.mode)
    s.online, s.torque_enabled, s.moving = r.online, r.torque_enabled, r.moving
    if r.online:
        s.position, s.velocity, s.load = r.position, r.velocity, r.load
        s.voltage, s.temperature = r.voltage, r.temperature
    else:
        s.position = s.velocity = s.load = s.voltage = s.temperature = math.nan
    s.raw_position = int(r.raw_position) & 0xFFFF
    s.error = int(r.error) & 0xFF
    s.stamp = stamp
    s.slow_stamp = stamp if slow_stamp is None else slow_stamp
    return s


def servo_reading(s: ServoState) -> ServoReading:
    """The core reading of hopper_msgs/ServoState (stamps as seconds)."""
    return ServoReading(
        id=int(s.id),
        name=str(s.name),
        mode=int(s.mode),
        online=bool(s.online),
        torque_enabled=bool(s.torque_enabled),
        moving=bool(s.moving),
        position=float(s.position),
        velocity=float(s.velocity),
        load=float(s.load),
        voltage=float(s.voltage),
        temperature=float(s.temperature),
        raw_position=int(s.raw_position),
        error=int(s.error),
        stamp=stamp_s(s.stamp),
        slow_stamp=stamp_s(s.slow_stamp),
    )


def board_state(r: BoardReading, stamp: Time, frame_id: str = "board") -> BoardState:
    """hopper_msgs/BoardState from a board reading (values NaN while the link is down)."""
    msg = BoardState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.adc_names = [a.name for a in r.adc]
    msg.adc_raw = [int(a.raw) & 0xFFFF for a in r.adc]
    msg.adc_values = [float(a.value) if r.link_up else math.nan for a in r.adc]
    msg.adc_units = [a.unit for a in r.adc]
    msg.digital_inputs = int(r.digital_inputs)
    msg.digital_outputs = int(r.digital_outputs)
    msg.board_uptime_ms = int(r.uptime_ms) & 0xFFFFFFFF
    msg.link_up = r.link_up
    msg.protocol_version = int(r.protocol_version)
    msg.firmware_version = r.firmware_version
    msg.round_trip_time = float(r.round_trip_time)
    return msg


def board_reading_or_why(msg: BoardState) -> BoardReading | str:
    """The core reading of a board/state, or why there is none (its arrays disagree): the
    receiver drops it and counts the words."""
    try:
        return board_reading(msg)
    except CommandError as e:
        return str(e)


def board_reading(msg: BoardState) -> BoardReading:
    """The core reading of hopper_msgs/BoardState (CommandError if its arrays disagree)."""
    n = len(msg.adc_names)
    if not (len(msg.adc_raw) == len(msg.adc_values) == len(msg.adc_units) == n):
        raise CommandError(
            f"board/state arrays differ in length: names {n}, raw {len(msg.adc_raw)}, "
            f"values {len(msg.adc_values)}, units {len(msg.adc_units)}"
        )
    return BoardReading(
        adc=tuple(
            AdcSample(str(a), int(b), float(c), str(d))
            for a, b, c, d in zip(
                msg.adc_names, msg.adc_raw, msg.adc_values, msg.adc_units, strict=True
            )
        ),
        digital_inputs=int(msg.digital_inputs),
        digital_outputs=int(msg.digital_outputs),
        uptime_ms=int(msg.board_uptime_ms),
        link_up=bool(msg.link_up),
        protocol_version=int(msg.protocol_version),
        firmware_version=str(msg.firmware_version),
        round_trip_time=float(msg.round_trip_time),
        stamp=stamp_s(msg.header.stamp),
    )


def wake_settings(req: Hibernate.Request) -> WakeSettings:
    """The core's wake settings of a board/hibernate request (ConfigError if it cannot wake)."""
    return WakeSettings(
        wake_above_v=float(req.wake_above_v),
        hysteresis_v=float(req.hysteresis_v),
        dwell_s=float(req.dwell_s),
        wake_after_s=float(req.wake_after_s),
        shutdown_s=float(req.shutdown_s),
        by_light=bool(req.by_light),
    )


def hibernate_request_msg(wake: WakeSettings) -> Hibernate.Request:
    """A board/hibernate request for ``wake``."""
    return Hibernate.Request(
        by_light=wake.by_light,
        wake_above_v=wake.wake_above_v,
        hysteresis_v=wake.hysteresis_v,
        dwell_s=wake.dwell_s,
        wake_after_s=wake.wake_after_s,
        shutdown_s=wake.shutdown_s,
    )


#: EnergyBudget.decision of each planner action.
DECISIONS = {
    Action.HOP: EnergyBudget.DECISION_HOP,
    Action.WAIT: EnergyBudget.DECISION_WAIT,
    Action.HIBERNATE: EnergyBudget.DECISION_HIBERNATE,
}


def budget_decision(decision: Decision | None) -> int:
    """EnergyBudget.decision of the planner's decision (UNKNOWN when it was not asked)."""
    return EnergyBudget.DECISION_UNKNOWN if decision is None else DECISIONS[decision.action]


def budget_verdict(m: EnergyBudget) -> dict[str, Any]:
    """The cycle supervisor's ``on_budget`` arguments of a power/budget message."""
    return {
        "hop_allowed": bool(m.hop_allowed),
        "reason": str(m.reason),
        "time_to_next_hop_s": float(m.time_to_next_hop),
        "hibernate": m.decision == EnergyBudget.DECISION_HIBERNATE,
    }
