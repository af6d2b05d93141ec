"""A whole lunar day and night at a coarse step: ledger, speed, survival, pose, learning."""

from __future__ import annotations

from datetime import UTC, datetime

import pytest

from hopper_core.lunar.day import DayRun, fly_day
from hopper_core.lunar.panel import ON_SIDE, panel_normal_enu
from hopper_core.lunar.planner import EnergyPlanner, PlannerParams
from hopper_core.lunar.sun import Body, Site, j2000_seconds, solar_day_s
from hopper_core.lunar.thermal import HeaterThermostat
from hopper_core.power.battery import BatteryParams

START = j2000_seconds(datetime(2026, 1, 1, tzinfo=UTC))
LUNATION = solar_day_s(Body.MOON)


def _fly(
    capacity_ah: float = 1.0,
    site: Site | None = None,
    *,
    heater: bool = True,
    normal_enu: tuple[float, float, float] | None = None,
) -> DayRun:
    battery = BatteryParams(capacity_ah=capacity_ah)
    planner = EnergyPlanner(
        site or Site(), PlannerParams(), battery.energy_j, battery_capacity_ah=capacity_ah
    )
    return fly_day(
        planner,
        start_s=START,
        duration_s=LUNATION,
        battery=battery,
        heater=HeaterThermostat() if heater else None,
        normal_enu=normal_enu or (0.0, 0.0, 1.0),
    )


def test_a_lunation_s_ledger_closes() -> None:
    # (its speed is benchmarks/bench_lunar_day.py's figure: no test times the wall clock)
    run = _fly()
    assert run.t_s.size == 4253  # 29.53 d at 600 s
    assert abs(run.ledger_error_j) < 1e-6 * run.harvest_j
    assert run.harvest_j > 900 * 3600.0  # ~967 Wh reach the charger over the day


def test_the_shipped_pack_does_not_survive_the_night_and_says_why() -> None:
    run = _fly()
    assert not run.survived
    assert len(run.hops_s) > 1000
    sleeps = [d for d in run.decisions if d.cause == "night"]
    assert sleeps
    assert "more than the pack holds" in sleeps[0].reason
    # It went to sleep full, the heater ran the pack down, and the pack ran dry in the night.
    k = int((sleeps[0].t_s - START) // 600.0)
    assert run.soc[k + 1] == pytest.approx(1.0, abs=0.01)
    died = min(run.empty_at_s, run.too_cold_at_s)
    assert sleeps[0].t_s < died < sleeps[0].t_s + 4 * 86400.0
    assert run.soc[int((died - START) // 600.0)] < 0.05  # the heater had spent the pack
    assert run.core_c.min() < -150.0
    # It woke by light the next morning and hopped again.
    assert run.hops_s[-1] > START + 25 * 86400.0


def test_a_big_pack_survives_the_night() -> None:
    run = _fly(capacity_ah=40.0)
    assert run.survived, run.summary()
    assert run.unpaid_j == 0.0
    assert run.core_c.min() > -12.0  # the thermostat held the core
    assert run.heater_j > 100 * 3600.0
    assert run.soc.min() >= 0.2 - 1e-9  # the reserve held through the night


def test_without_a_heater_the_pack_freezes() -> None:
    run = _fly(heater=False)
    assert run.heater_j == 0.0
    assert run.too_cold_at_s < START + LUNATION
    assert run.empty_at_s == float("inf")  # the pack froze with charge in it: too cold, not empty
    assert not run.survived
    assert "too cold" in run.summary()


def test_on_its_side_it_harvests_less() -> None:
    site = Site()
    upright = _fly(site=site)
    north = panel_normal_enu(site, 0.0, ON_SIDE)
    side = _fly(site=site, normal_enu=(float(north[0]), float(north[1]), float(north[2])))
    assert side.harvest_j < 0.05 * upright.harvest_j
    assert len(side.hops_s) < len(upright.hops_s)
    assert abs(side.ledger_error_j) < 1e-6 * max(side.harvest_j, 1.0)


def test_it_learns_a_dusty_panel() -> None:
    battery = BatteryParams()
    planner = EnergyPlanner(Site(), PlannerParams(), battery.energy_j)
    fly_day(planner, start_s=START, duration_s=10 * 86400.0, panel_truth_scale=0.6)
    assert planner.scale == pytest.approx(0.6, abs=0.02)


def test_a_very_dusty_panel_still_hops_from_sleep() -> None:
    """At 15 % the panel never pays the 0.8 W awake load: the robot charges asleep and wakes
    only to hop, and the ledger still closes."""
    battery = BatteryParams()
    planner = EnergyPlanner(Site(), PlannerParams(), battery.energy_j)
    run = fly_day(
        planner, start_s=START, duration_s=LUNATION, panel_truth_scale=0.15,
        heater=HeaterThermostat(),
    )  # fmt: skip
    assert len(run.hops_s) > 50
    # Once the planner has learned the panel (a day), it stays awake only where it pays.
    learned = range(144, len(run.awake))
    assert not any(run.awake[k] for k in learned if run.panel_w[k] < 0.8)
    assert abs(run.ledger_error_j) < 1e-6 * run.harvest_j


def test_high_latitude_harvests_less() -> None:
    equator = _fly()
    north = _fly(site=Site(latitude_deg=60.0))
    assert north.harvest_j < 0.6 * equator.harvest_j
    assert abs(north.ledger_error_j) < 1e-6 * north.harvest_j
