"""Conversions between hopper_core results and hopper_msgs shared by several nodes."""

from __future__ import annotations

from typing import Any

from hopper_core.dynamics import HopResult
from hopper_msgs.msg import TakeoffReport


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
    report.header.stamp = stamp
    report.header.frame_id = "base_link"
    return report
