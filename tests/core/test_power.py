"""Battery SOC estimation, solar tracking and the energy budget per hop."""

from __future__ import annotations

import math

import pytest

from hopper_core.errors import ConfigError
from hopper_core.power import (
    BatteryParams,
    BudgetParams,
    SocEstimator,
    SolarParams,
    SolarTracker,
    energy_budget,
    open_circuit_voltage,
)
from hopper_core.power.battery import soc_from_ocv


@pytest.mark.parametrize("soc", [0.0, 0.15, 0.5, 0.83, 1.0])
def test_ocv_curve_inverts(soc: float) -> None:
    assert soc_from_ocv(open_circuit_voltage(soc, 2), 2) == pytest.approx(soc, abs=1e-9)


def test_first_reading_initialises_from_ocv_compensating_internal_resistance() -> None:
    params = BatteryParams()
    est = SocEstimator(params)
    current = -0.5  # discharging: terminal voltage sags below OCV by I*R
    terminal = open_circuit_voltage(0.6, 2) + current * params.internal_resistance_ohm
    assert est.update(terminal, current, 0.0).soc == pytest.approx(0.6, abs=1e-6)


def test_coulomb_counting_follows_charge_drawn() -> None:
    params = BatteryParams(capacity_ah=1.0)
    est = SocEstimator(params)
    est.update(open_circuit_voltage(0.8, 2), 0.0, 0.0)
    for _ in range(360):  # 0.5 A for 360 s = 0.05 Ah
        r = est.update(open_circuit_voltage(0.8, 2), -0.5, 1.0)
    assert r.soc == pytest.approx(0.75, abs=1e-9)
    assert not r.charging
    assert r.energy_j == pytest.approx(0.75 * params.energy_j)


def test_at_rest_the_estimate_converges_to_ocv() -> None:
    est = SocEstimator(BatteryParams(rest_time_s=10.0, ocv_gain_per_s=0.05))
    est.update(open_circuit_voltage(0.5, 2), 0.0, 0.0)
    est._soc = 0.9  # a drifted coulomb count
    for _ in range(400):
        r = est.update(open_circuit_voltage(0.5, 2), 0.0, 1.0)
    assert r.soc == pytest.approx(0.5, abs=1e-3)


@pytest.mark.parametrize(
    ("v", "i", "message"), [(math.nan, 0.0, "invalid"), (30.0, 0.0, "implausible")]
)
def test_bad_measurements_are_flagged_and_do_not_move_the_estimate(
    v: float, i: float, message: str
) -> None:
    est = SocEstimator(BatteryParams())
    est.update(open_circuit_voltage(0.7, 2), 0.0, 0.0)
    r = est.update(v, i, 1.0)
    assert message in r.fault
    assert r.soc == pytest.approx(0.7, abs=1e-6)


def test_solar_power_energy_and_irradiance() -> None:
    params = SolarParams(area_m2=0.02, efficiency=0.2, tracking_efficiency=1.0)
    tracker = SolarTracker(params)
    for _ in range(10):
        s = tracker.update(8.0, 0.1, 1.0)
    assert s.power_w == pytest.approx(0.8)
    assert s.harvested_j == pytest.approx(8.0)
    assert s.irradiance_w_m2 == pytest.approx(200.0)
    assert math.isnan(tracker.update(0.2, 0.0, 1.0).irradiance_w_m2)  # dark


def test_budget_allows_a_hop_when_energy_is_there() -> None:
    p = BudgetParams(
        spring_energy_full_j=9.0,
        charge_efficiency=0.25,
        charge_time_s=60.0,
        electronics_power_w=0.5,
    )
    b = energy_budget(
        p,
        charge_level=1.0,
        soc=0.9,
        battery_energy_full_j=26640.0,
        solar_power_w=0.5,
        load_power_w=0.5,
    )
    assert b.energy_per_hop_j == pytest.approx(9.0 / 0.25 + 30.0)
    assert b.hop_allowed and b.time_to_next_hop_s == 0.0
    assert b.hops_available == int((0.9 - 0.2) * 26640.0 // b.energy_per_hop_j)


def test_budget_waits_for_the_sun_at_reserve() -> None:
    p = BudgetParams()
    b = energy_budget(
        p,
        charge_level=1.0,
        soc=0.2,
        battery_energy_full_j=26640.0,
        solar_power_w=1.3,
        load_power_w=0.3,
    )
    assert not b.hop_allowed
    assert b.time_to_next_hop_s == pytest.approx(b.energy_per_hop_j / 1.0)
    dark = energy_budget(
        p,
        charge_level=1.0,
        soc=0.2,
        battery_energy_full_j=26640.0,
        solar_power_w=0.0,
        load_power_w=0.3,
    )
    assert math.isinf(dark.time_to_next_hop_s) and "no net solar power" in dark.reason


def test_budget_with_unknown_soc_refuses() -> None:
    b = energy_budget(
        BudgetParams(),
        charge_level=0.5,
        soc=math.nan,
        battery_energy_full_j=1.0,
        solar_power_w=0.0,
        load_power_w=0.0,
    )
    assert not b.hop_allowed and "unknown" in b.reason


def test_lower_charge_costs_less() -> None:
    p = BudgetParams()
    full = energy_budget(
        p, charge_level=1.0, soc=0.8, battery_energy_full_j=1e4, solar_power_w=0.0, load_power_w=0.0
    )
    half = energy_budget(
        p, charge_level=0.5, soc=0.8, battery_energy_full_j=1e4, solar_power_w=0.0, load_power_w=0.0
    )
    assert half.energy_per_hop_j == pytest.approx(full.energy_per_hop_j / 2)


@pytest.mark.parametrize(
    "kwargs", [{"charge_efficiency": 0.0}, {"reserve_fraction": 1.0}, {"charge_time_s": -1.0}]
)
def test_bad_budget_params_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        BudgetParams(**kwargs)
