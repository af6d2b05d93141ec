"""The power monitor's hop gate (hopper_core.lunar.gate): the planner's decision as the budget's
verdict, with the pack's temperature limits and the per-hop budget; times on the caller's clock
plus the site's epoch."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from hopper_core.cycle.machine import Phase
from hopper_core.errors import ConfigError
from hopper_core.lunar import Action, PlannerParams
from hopper_core.lunar.gate import HopGate
from hopper_core.lunar.site import SiteParams
from hopper_core.params import load_params
from hopper_core.power import BatteryParams, BudgetParams, SolarParams
from hopper_core.power.spring import SpringEnergyCurve

NIGHT = SiteParams(epoch_utc="2026-03-20T00:00:00Z")  # Earth, 0 N 0 E: local midnight
DAY = SiteParams()  # the default: 08:53 local, the sun 43 deg up


@cache
def _budget() -> BudgetParams:
    return BudgetParams().resolved(SpringEnergyCurve(load_params()).full_j)


def _gate(site: SiteParams = DAY, budget: BudgetParams | None = None, **planner: float) -> HopGate:
    params = PlannerParams(**{"hop_cost_j": 0.0, "min_hop_interval_s": 0.0, **planner})
    return HopGate(site, params, BatteryParams(), SolarParams(), budget or _budget())


def _decide(gate: HopGate, clock_s: float = 0.0, soc: float = 0.8, temp: float = 20.0):  # type: ignore[no-untyped-def]
    return gate.decide(clock_s, soc=soc, temperature_c=temp, solar_power_w=2.0, load_power_w=0.8)


def test_a_warm_pack_in_the_morning_may_hop_and_the_hop_costs_the_springs_energy() -> None:
    gate = _gate()
    b = _budget()
    assert gate.params.hop_cost_j == pytest.approx(b.spring_energy_full_j / b.charge_efficiency)
    v = _decide(gate)
    assert v.hop_allowed and v.reason == "" and v.time_to_next_hop_s == 0.0
    assert v.decision is not None and v.decision.action is Action.HOP
    assert v.sun_time_s == DAY.epoch_s
    # An explicit cost stays what it was set to.
    assert _gate(hop_cost_j=80.0).params.hop_cost_j == 80.0


def test_at_night_it_hibernates_until_the_forecasts_first_light() -> None:
    gate = _gate(NIGHT)
    v = _decide(gate, clock_s=60.0)
    assert not v.hop_allowed
    assert v.reason.startswith("HIBERNATE at local 23:5") and "dark" in v.reason  # EoT -7.5 min
    times, power = gate.planner.forecast(NIGHT.at(60.0), 86400.0, (0.0, 0.0, 1.0))
    first_light = times[int(np.argmax(power > gate.params.sleep_power_w))]
    assert v.time_to_next_hop_s == pytest.approx(first_light - NIGHT.at(60.0))
    assert 5 * 3600.0 < v.time_to_next_hop_s < 7 * 3600.0  # sunrise about 06:00


def test_a_pack_too_cold_to_give_the_hops_current_is_refused_with_the_limit() -> None:
    gate = _gate()
    v = _decide(gate, temp=-25.0)
    assert not v.hop_allowed and v.decision is None
    assert "cannot give the hop's 1 A" in v.reason and "no discharge at -25.0 degC" in v.reason
    assert v.limits.discharge_a == 0.0
    assert v.time_to_next_hop_s == gate.params.forecast_step_s
    tapered = _decide(gate, temp=-5.0)  # 0.2 C: 0.2 A < 1 A
    assert not tapered.hop_allowed and "tapered" in tapered.reason
    assert _decide(gate, temp=math.nan).reason.endswith("(pack temperature unknown (nan))")


def test_an_unknown_charge_is_refused_for_now() -> None:
    v = _decide(_gate(), soc=math.nan)
    assert not v.hop_allowed and "unknown" in v.reason and math.isinf(v.time_to_next_hop_s)


def test_the_cadence_counts_from_the_last_hop() -> None:
    gate = _gate(min_hop_interval_s=600.0)
    assert _decide(gate, 100.0).hop_allowed
    gate.on_hop(100.0)
    v = _decide(gate, 250.0)
    assert not v.hop_allowed and v.decision is not None and v.decision.cause == "cadence"
    assert v.time_to_next_hop_s == pytest.approx(450.0)
    assert "cadence (10 min)" in v.reason
    assert _decide(gate, 700.0).hop_allowed


def test_a_pack_at_its_floor_waits_for_the_sun_and_says_until_when() -> None:
    gate = _gate()
    v = _decide(gate, soc=0.2)
    assert not v.hop_allowed and v.decision is not None and v.decision.cause == "energy"
    assert "when the pack is back above" in v.reason
    assert 0.0 < v.time_to_next_hop_s < 3 * 3600.0  # the morning sun pays it back in hours


def test_both_the_planner_and_the_per_hop_budget_must_agree() -> None:
    strict = replace(_budget(), reserve_fraction=0.5)  # the budget keeps half the pack
    v = _decide(_gate(budget=strict), soc=0.45)
    assert v.decision is not None and v.decision.action is Action.HOP  # the planner would
    assert not v.hop_allowed and v.reason == v.budget.reason and "more" in v.reason
    assert v.time_to_next_hop_s == v.budget.time_to_next_hop_s > 0.0


def test_the_learned_scale_takes_a_periods_mean_not_each_sample() -> None:
    gate = _gate()
    model = float(gate.planner.forecast(DAY.at(0.0), 0.0, (0.0, 0.0, 1.0))[1][0])
    for t in range(0, 599):  # one sample a second, half what the model expects
        assert gate.observe(float(t), 0.5 * model) == 1.0  # not yet a period
    scale = gate.observe(600.0, 0.5 * model)
    assert scale < 1.0  # one sample of the period's mean: the gain's step toward ~0.5
    assert scale == pytest.approx(1.0 + gate.params.scale_gain * (0.5 * 1.0 - 1.0), abs=0.01)
    assert gate.observe(601.0, math.nan) == scale  # refused, nothing moves


def test_a_fallen_robots_light_is_not_learned() -> None:
    gate = _gate()
    model = float(gate.planner.forecast(DAY.at(0.0), 0.0, (0.0, 0.0, 1.0))[1][0])
    for t in range(0, 300):  # upright, a dusty half of the model's power
        assert gate.observe(float(t), 0.5 * model) == 1.0
    for t in range(300, 400):  # on its side: its panel sees nothing, and that is not learned
        assert gate.observe(float(t), 0.0, upright=False) == 1.0
    for t in range(400, 1000):  # up again: a whole period from its first upright sample
        assert gate.observe(float(t), 0.5 * model) == 1.0  # not at 600: the fall restarted it
    scale = gate.observe(1000.0, 0.5 * model)
    assert scale == pytest.approx(1.0 + gate.params.scale_gain * (0.5 - 1.0), abs=0.01)


# ----- a hop under way -------------------------------------------------------------------------


def _near_the_floor(gate: HopGate) -> tuple[float, float]:
    """A charge just enough for one hop, and what the hop's charge takes of it (fractions)."""
    d = _decide(gate).decision
    assert d is not None and d.action is Action.HOP
    full = gate.battery.energy_j
    return (d.floor_j + d.hop_cost_j) / full + 0.002, d.hop_cost_j / full


def test_a_hop_under_way_is_not_judged_again_as_its_charge_pays_for_it() -> None:
    """Allowed near the floor, the hop's own charge takes the pack under it: judged again, the
    verdict would say wait (the simulator leapt on it with the spring locked, and released a
    week later at -180 degC); under way, the verdict is the one that allowed it."""
    gate = _gate()
    soc, cost = _near_the_floor(gate)
    assert _decide(gate, 0.0, soc=soc).hop_allowed
    gate.on_phase(0.5, Phase.STEERING)
    assert gate.hop_under_way
    for t, phase in ((2.0, Phase.RETRACT), (10.0, Phase.CHARGE), (25.0, Phase.LOCKED)):
        gate.on_phase(t, phase)
        v = _decide(gate, t, soc=soc - cost)  # the charge has paid the hop
        assert v.hop_allowed and v.under_way and v.time_to_next_hop_s == 0.0 and v.reason == ""
        assert v.decision is not None and v.decision.action is Action.HOP
        now = _decide(_gate(), t, soc=soc - cost).budget  # the numbers are now's
        assert v.sun_time_s == DAY.at(t) and v.budget == now
    # The same pack judged afresh (no hop under way) waits: the double count the hold avoids.
    fresh = _decide(_gate(), 25.0, soc=soc - cost)
    assert not fresh.hop_allowed and fresh.time_to_next_hop_s > 0.0


def test_a_hop_allowed_before_the_evenings_sleep_is_not_put_to_sleep_halfway() -> None:
    gate = _gate()
    d = _decide(gate).decision
    assert d is not None and math.isfinite(d.sleep_s)
    before = d.sleep_s - DAY.epoch_s - 30.0  # clock s: half a minute before the sleep time
    assert _decide(gate, before).hop_allowed
    gate.on_phase(before + 1.0, Phase.STEERING)
    gate.on_phase(before + 20.0, Phase.CHARGE)
    v = _decide(gate, before + 60.0)
    assert v.hop_allowed and v.under_way
    asleep = _decide(_gate(), before + 60.0)  # judged afresh: the night's sleep, for hours
    assert asleep.decision is not None and asleep.decision.action is Action.HIBERNATE
    assert asleep.time_to_next_hop_s > 3600.0


def test_a_hop_stops_being_under_way_when_it_flies_ends_or_outlasts_its_bound() -> None:
    gate = _gate(min_hop_interval_s=600.0)
    soc, cost = _near_the_floor(gate)
    # It flies: the cadence counts from it and judges the next one.
    assert _decide(gate, 0.0, soc=soc).hop_allowed
    gate.on_phase(1.0, Phase.STEERING)
    gate.on_hop(40.0)
    assert not gate.hop_under_way
    gate.on_phase(40.5, Phase.FLIGHT)  # the rest of this hop's phases start nothing
    v = _decide(gate, 41.0, soc=soc - cost)
    assert not v.hop_allowed and not v.under_way and not gate.hop_under_way
    # It ends without a flight (IDLE, a fault, a discharge): judged again.
    gate = _gate()
    assert _decide(gate, 0.0, soc=soc).hop_allowed
    gate.on_phase(1.0, Phase.CHARGE)
    gate.on_phase(5.0, Phase.DISCHARGE)
    assert not gate.hop_under_way and not _decide(gate, 6.0, soc=soc - cost).hop_allowed
    # Nor does the verdict of a hop that just ended start another.
    assert _decide(gate, 7.0, soc=soc).hop_allowed
    gate.on_phase(8.0, Phase.STEERING)
    assert _decide(gate, 9.0, soc=soc - cost).under_way
    gate.on_phase(10.0, Phase.IDLE)
    gate.on_phase(10.1, Phase.STEERING)
    assert not gate.hop_under_way
    # It outlasts under_way_max_s: judged again, and said so by the verdict.
    gate = HopGate(DAY, gate.params, BatteryParams(), SolarParams(), _budget(), under_way_max_s=60)
    assert _decide(gate, 0.0, soc=soc).hop_allowed
    gate.on_phase(1.0, Phase.LOCKED)
    assert _decide(gate, 61.0, soc=soc - cost).under_way
    late = _decide(gate, 62.0, soc=soc - cost)
    assert not late.hop_allowed and not late.under_way and not gate.hop_under_way


def test_only_an_allowed_hop_is_held() -> None:
    """A cycle in a hop's phases the gate did not allow (an operator's hop, a refused budget)
    is judged as ever."""
    gate = _gate()
    assert not _decide(gate, 0.0, temp=-25.0).hop_allowed
    gate.on_phase(1.0, Phase.STEERING)
    assert not gate.hop_under_way
    assert not _decide(gate, 2.0, temp=-25.0).hop_allowed
    with pytest.raises(ConfigError, match="under_way_max_s"):
        HopGate(DAY, gate.params, BatteryParams(), SolarParams(), _budget(), under_way_max_s=-1)
