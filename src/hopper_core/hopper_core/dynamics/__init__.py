"""Takeoff, flight and landing dynamics of the hopper (paper §3-4), ROS-free."""

from hopper_core.dynamics.hop import (
    GRAVITY,
    HopResult,
    LandingState,
    TakeoffSeries,
    ballistic,
    plan_charge,
    resolve_gravity,
    simulate_hop,
    simulate_takeoff,
)
from hopper_core.dynamics.model import ContactMode, GroundForces, HopperDynamics, index1_rhs
from hopper_core.dynamics.newmark import IntegratorOptions

__all__ = [
    "GRAVITY",
    "ContactMode",
    "GroundForces",
    "HopResult",
    "HopperDynamics",
    "IntegratorOptions",
    "LandingState",
    "TakeoffSeries",
    "ballistic",
    "index1_rhs",
    "plan_charge",
    "resolve_gravity",
    "simulate_hop",
    "simulate_takeoff",
]
