"""Shared fixtures-by-function for the dynamics tests (no conftest by project rule)."""

from __future__ import annotations

import functools

from hopper_core.dynamics import HopResult, simulate_hop
from hopper_core.params import HopperParams, load_params


@functools.cache
def params() -> HopperParams:
    return load_params()


@functools.cache
def paper_hop() -> HopResult:
    """The paper's case: Earth, μs 1.1, μd 0.7, full charge, packaged parameters."""
    return simulate_hop(params())
