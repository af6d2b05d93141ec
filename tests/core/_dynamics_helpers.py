"""Shared fixtures-by-function for the dynamics tests (no conftest by project rule)."""

from __future__ import annotations

import functools

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics import HopResult, simulate_hop
from hopper_core.dynamics.model import ContactMode
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.params import HopperParams, load_params

#: The paper's conditions: Earth, the default friction pair.
G, MU_S, MU_D = EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D
#: The flat-foot-only takeoff (no toe pivot), the model before session 11.
FLAT_ONLY = IntegratorOptions(toe_pivot=False)
#: One contact mode of each kind the compiled kernel knows (the kernel and speed-up tests).
MODES = (
    ContactMode(airborne=True),
    ContactMode(airborne=False, flat=True, stick=True, x_stick_m=0.01),
    ContactMode(airborne=False, flat=False, stick=True),
    ContactMode(airborne=False, flat=True, stick=False, sigma=1),
    ContactMode(airborne=False, flat=False, stick=False, sigma=-1),
)


@functools.cache
def params() -> HopperParams:
    return load_params()


@functools.cache
def paper_hop() -> HopResult:
    """The paper's case: Earth, μs 1.1, μd 0.7, full charge, packaged parameters."""
    return simulate_hop(params())
