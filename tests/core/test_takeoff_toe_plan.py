"""plan_charge on a range that is not monotone in the charge (with the toe pivot): answers
are checked against the request, and jumps are refused in words."""

from __future__ import annotations

import functools
from types import SimpleNamespace

import numpy as np
import pytest
from _dynamics_helpers import MU_D, MU_S, G, params

from hopper_core.dynamics import hop as hop_mod
from hopper_core.dynamics.hop import plan_charge, simulate_hop
from hopper_core.errors import ConfigError


@functools.cache
def range_at(charge: float) -> float:
    return simulate_hop(params(), charge, G, MU_S, MU_D, flight=False).range_m


def test_the_range_rises_on_two_branches_with_one_jump_between() -> None:
    charges = [0.1, 0.3, 0.5, 0.7, 0.8, 0.8275, 0.83, 0.9, 1.0]
    r = np.array([range_at(c) for c in charges])
    low, high = r[:6], r[6:]
    assert np.all(np.diff(low) > 0.0) and np.all(np.diff(high) > 0.0)
    # The toe branch reaches farther than the flat foot's start: a drop of ~0.22 m at 0.83.
    assert low[-1] - high[0] > 0.15
    assert high[-1] == max(r)  # the full charge is still the farthest hop


@pytest.mark.parametrize("target", [0.3, 0.85, 0.98])
def test_plan_charge_hits_the_request_on_the_packaged_file(target: float) -> None:
    charge, res = plan_charge(params(), target, G, MU_S, MU_D)
    assert abs(res.range_m - target) <= 1e-3
    assert abs(range_at(charge) - target) <= 1e-3


def _fake(monkeypatch: pytest.MonkeyPatch, rng: object) -> None:
    def fake_hop(*args: object, **kwargs: object) -> SimpleNamespace:
        c = float(args[1])  # type: ignore[arg-type]
        return SimpleNamespace(range_m=rng(c), slide_m=0.0)  # type: ignore[operator]

    monkeypatch.setattr(hop_mod, "simulate_hop", fake_hop)


def test_plan_charge_refuses_a_range_inside_an_upward_jump(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake(monkeypatch, lambda c: c if c < 0.6 else c + 0.3)
    with pytest.raises(ConfigError, match=r"jumps from 0\.600 m"):
        plan_charge(params(), 0.7, G, MU_S, MU_D)


def test_plan_charge_refuses_a_charge_next_to_a_jump(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake(monkeypatch, lambda c: c if c < 0.6 else c + 0.3)
    with pytest.raises(ConfigError, match=r"within 0\.0025 of a jump"):
        plan_charge(params(), 0.599, G, MU_S, MU_D)
    # Away from it the same fake plans.
    charge, _ = plan_charge(params(), 0.4, G, MU_S, MU_D)
    assert charge == pytest.approx(0.4, abs=1e-3)
