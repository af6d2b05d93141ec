"""The packaged servo table, optionally with a faster screw (a short stroke keeps tests quick)
or a weaker righting servo, and the model's hops cached by charge (the closed-loop cycle tests'
takeoff model)."""

from __future__ import annotations

import dataclasses
import math
from functools import cache

from hopper_core.dynamics import HopResult, simulate_hop
from hopper_core.dynamics.landing import simulate_landing
from hopper_core.params import HopperParams, load_params
from hopper_core.robot import (
    NO_LOAD_SPEED_RAD_S,
    STALL_TORQUE_NM,
    ServoRole,
    ServoTable,
    load_servo_table,
)
from hopper_core.world import StandInServos, nut_stroke_m


def table(stroke_s: float | None = None) -> ServoTable:
    """The robot's table; with ``stroke_s``, a screw lead that runs the stroke in that time."""
    t = load_servo_table()
    if stroke_s is None:
        return t
    lead = 2 * math.pi * nut_stroke_m(load_params()) / (NO_LOAD_SPEED_RAD_S * stroke_s)
    servos = tuple(
        dataclasses.replace(c, lead_m=lead) if c.role is ServoRole.SCREW else c for c in t.servos
    )
    return ServoTable(servos, "test")


def with_righting_torque(t: ServoTable, torque_nm: float) -> ServoTable:
    """``t`` with a righting servo whose torque limit is ``torque_nm`` (its table max_torque:
    that share of the CDS5500's stall torque)."""
    servos = tuple(
        dataclasses.replace(c, max_torque=torque_nm / STALL_TORQUE_NM)
        if c.role is ServoRole.RIGHTING
        else c
        for c in t.servos
    )
    return ServoTable(servos, f"righting servo of {torque_nm} N*m")


@cache
def hop_with_righting_torque(charge: float, torque_nm: float) -> HopResult:
    """The shipped model's hop at ``charge`` with its rest's righting for a righting servo of
    ``torque_nm`` (the landing is the same; the mechanics judge against that servo)."""
    p = load_params()
    hop = simulate_hop(p, charge=charge, to_rest=False)
    return dataclasses.replace(hop, rest=simulate_landing(p, hop, torque_limit_nm=torque_nm).rest)


def servos(t: ServoTable) -> StandInServos:
    return StandInServos(t)


@cache
def hop_result(charge: float) -> HopResult:
    """The shipped model's hop at ``charge`` (cached: a test suite computes each once)."""
    return simulate_hop(load_params(), charge=charge)


def predict(_p: HopperParams, charge: float, _g: float, _ms: float, _md: float) -> HopResult:
    """A world's or a predictor's takeoff model: the cached hop at the charge to 0.01."""
    return hop_result(round(charge, 2))
