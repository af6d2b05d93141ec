"""Conversions of the cycle supervisor's views (hopper_core.cycle.supervisor) to hopper_msgs:
hopper/state, the Hop result with its reports, the cycle's diagnostics."""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from hopper_core.cycle.supervisor import HopResultView, MeasuredHop, Prediction, StateView
from hopper_core.teleop.arbiter import TeleopInput
from hopper_msgs.action import Hop
from hopper_msgs.msg import HopperState, TakeoffReport, TeleopCommand
from hopper_ros.convert import stamp_s, takeoff_report, time_msg

DIAGNOSTIC_LEVEL = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
}


def measured_report(m: MeasuredHop, stamp: Any) -> TakeoffReport:
    """The hop as the robot observed it (SOURCE_MEASURED): what it cannot observe is NaN."""
    nan = math.nan
    report = TakeoffReport(
        source=TakeoffReport.SOURCE_MEASURED,
        hop_number=m.hop_number,
        gravity=m.gravity_mps2,
        charge_level=m.charge_level,
        mu_s=nan,
        mu_d=nan,
        spring_energy=m.spring_energy_j,
        takeoff_speed=nan,
        takeoff_angle=nan,
        takeoff_duration=m.takeoff_duration.value,
        kinetic_energy=nan,
        range=nan,
        apex=nan,
        slide=nan,
        s1_initial=nan,
        peak_normal_force=nan,
        peak_tangential_force=nan,
        constraint_residual_max=nan,
        landed_upright=m.landed_upright,
        landing_x=nan,
    )
    report.header.stamp = stamp
    report.header.frame_id = "base_link"
    return report


def hopper_state(s: StateView, stamp: Any) -> HopperState:
    """hopper/state from the supervisor's view."""
    msg = HopperState(
        phase=int(s.phase),
        topology=s.topology,
        topology_name=s.topology_name,
        dof=s.dof,
        charge_level=s.charge_level,
        spring_energy=s.spring_energy_j,
        bar5_length=s.bar5_length_m,
        pawl_engaged=s.pawl_engaged,
        upright=s.upright,
        foot_contact=s.foot_contact,
        heading=s.heading_rad,
        hop_count=s.hop_count,
        heading_reach_min=s.reach[0],
        heading_reach_max=s.reach[1],
        range_reach_min=s.range_reach[0],
        range_reach_max=s.range_reach[1],
        fault_code=s.fault_code,
        fault_text=s.status,  # in UNKNOWN (no fault): what start-up waits for
    )
    msg.header.stamp = stamp
    msg.header.frame_id = "base_link"
    return msg


def hop_result(v: HopResultView) -> Hop.Result:
    """hopper_msgs/action/Hop result from the supervisor's view (both reports beside it)."""
    r = Hop.Result(
        error_code=int(v.error_code),
        error_msg=v.error_msg,
        hop_number=v.hop_number,
        charge_level=v.charge_level,
        com_range=v.com_range_m,
        landing_distance=v.landing_distance_m,
        flight_time=v.flight_time.value,
        flight_time_resolution=v.flight_time.resolution_s,
        observed_note=v.observed_note,
        x=v.x_m,
        y=v.y_m,
        heading_reached=v.heading_rad,
        landed_pose=int(v.landed_pose),
        landed_upright=v.landed_pose.name == "UPRIGHT",
        righted=v.righted,
        spring_held=v.spring_held,
        held_charge_level=v.held_charge_level,
    )
    if v.prediction is not None:
        p = v.prediction
        r.prediction = takeoff_report(
            p.result, TakeoffReport.SOURCE_PREDICTED, p.hop_number, time_msg(p.node_s)
        )
    if v.measured is not None:
        r.report = measured_report(v.measured, time_msg(v.measured.node_s))
    return r


def diagnostics(
    name: str, level: str, message: str, values: list[tuple[str, str]], stamp: Any
) -> DiagnosticArray:
    """One DiagnosticStatus (level ok|warn|error) in an array."""
    status = DiagnosticStatus(
        level=DIAGNOSTIC_LEVEL[level],
        name=name,
        hardware_id=name.rsplit(": ", maxsplit=1)[-1],
        message=message,
        values=[KeyValue(key=k, value=v) for k, v in values],
    )
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array


def teleop_input(msg: TeleopCommand) -> TeleopInput:
    """A teleop/command as the arbiter takes it (its plausibility is the arbiter's to judge)."""
    return TeleopInput(
        sequence=msg.sequence,
        stamp_s=stamp_s(msg.header.stamp),
        action=msg.action,
        heading_rad=msg.heading,
        charge_level=msg.charge_level,
        deadman=msg.deadman,
        source=msg.header.frame_id,
    )


def hop_feedback(phase: int, progress: float, charge_level: float, status: str) -> Hop.Feedback:
    return Hop.Feedback(
        phase=int(phase), progress=progress, charge_level=charge_level, status=status
    )


def prediction_report(p: Prediction, stamp: Any = None) -> TakeoffReport:
    """A takeoff predicted before a release, as published (SOURCE_PREDICTED); stamped when the
    prediction was in unless ``stamp`` is given."""
    when = time_msg(p.node_s) if stamp is None else stamp
    return takeoff_report(p.result, TakeoffReport.SOURCE_PREDICTED, p.hop_number, when)
