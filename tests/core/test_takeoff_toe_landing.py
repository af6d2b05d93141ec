"""The landing starts from the takeoff's toe-off: no takeoff is run again, and the result is the
landing model's own takeover of the flat-foot takeoff (two independent paths to one stance)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from _dynamics_helpers import MU_D, MU_S, G, params

from hopper_core.dynamics import landing as landing_mod
from hopper_core.dynamics.hop import simulate_hop
from hopper_core.dynamics.landing import LandingOptions, LandingRun, simulate_landing
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.dynamics.result import HopResult


@functools.cache
def hop(charge: float, toe_pivot: bool = True) -> HopResult:
    opts = IntegratorOptions(toe_pivot=toe_pivot)
    return simulate_hop(params(), charge, G, MU_S, MU_D, opts, to_rest=False)


@functools.cache
def landing(charge: float, toe_pivot: bool = True) -> LandingRun:
    return simulate_landing(params(), hop(charge, toe_pivot), LandingOptions(righting=False))


def test_the_landing_takes_the_toe_off_state_and_runs_no_takeoff(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    res = hop(0.3)

    def no_rerun(*args: object, **kwargs: object) -> None:
        raise AssertionError("the landing ran the takeoff again")

    monkeypatch.setattr(landing_mod, "simulate_takeoff", no_rerun)
    run = simulate_landing(params(), res, LandingOptions(righting=False))
    assert run.flex_t[0] == pytest.approx(res.takeoff_duration_s)
    assert run.rest.at_rest


@pytest.mark.parametrize("charge", [0.3, 0.6])
def test_the_takeoffs_toe_off_is_the_landing_models_takeover_stance(charge: float) -> None:
    # Old path: flat-foot takeoff, interpolated takeover, the landing's toe stance (RK4, 0.2 ms).
    # New path: the takeoff's located toe event and toe pivot (RK4, 0.25 ms).
    old = landing(charge, toe_pivot=False)
    assert old.stances and old.stances[0].reason == "toe_off"
    lead = old.stances[0]
    new_hop = hop(charge)
    assert new_hop.takeoff_duration_s == pytest.approx(lead.t, abs=2e-6)
    assert np.max(np.abs(new_hop.liftoff_q - lead.q)) < 3e-6
    assert np.max(np.abs(new_hop.liftoff_v - lead.v)) < 3e-5 * np.max(np.abs(lead.v))
    new = landing(charge)
    assert new.rest.pose == old.rest.pose
    assert new.rest.rest_x_m == pytest.approx(old.rest.rest_x_m, abs=1e-5)
    assert new.lock_state[5] == pytest.approx(old.lock_state[5], abs=1e-4)


def test_the_backward_spin_at_low_charge_remains_with_the_toe_pivot() -> None:
    # It was not the flat foot held past its toe: the pivoting toe lifts off spinning backward.
    for c in (0.1, 0.3):
        assert landing(c).lock_state[5] > 10.0  # rad/s, counter-clockwise (pitching backward)
    assert landing(1.0).lock_state[5] < 0.0
    assert landing(1.0).rest == landing(1.0, toe_pivot=False).rest
