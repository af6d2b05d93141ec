"""Battery SOC estimation, solar tracking and the energy budget per hop."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hopper_core.errors import ConfigError
from hopper_core.health import Level
from hopper_core.power import (
    BatteryParams,
    BudgetParams,
    PowerEstimator,
    SocEstimator,
    SolarParams,
    SolarTracker,
    energy_budget,
    open_circuit_voltage,
)
from hopper_core.power import persist as power_persist
from hopper_core.power.battery import soc_from_ocv

#: The budget with a resolved spring energy (the node resolves 0 from the mechanism model).
BUDGET = BudgetParams(spring_energy_full_j=9.0)

# No wall-clock deadline per example: the tests hold on a saturated machine.
NO_DEADLINE = settings(deadline=None)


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
    p = BUDGET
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
        BUDGET,
        charge_level=0.5,
        soc=math.nan,
        battery_energy_full_j=1.0,
        solar_power_w=0.0,
        load_power_w=0.0,
    )
    assert not b.hop_allowed and "unknown" in b.reason


def test_an_unresolved_spring_energy_is_refused_not_taken_as_zero() -> None:
    unresolved = BudgetParams()
    with pytest.raises(ConfigError, match="resolve it first"):
        energy_budget(
            unresolved,
            charge_level=0.5,
            soc=0.8,
            battery_energy_full_j=1e4,
            solar_power_w=0.0,
            load_power_w=0.0,
        )
    assert unresolved.resolved(7.5).spring_energy_full_j == 7.5
    assert BUDGET.resolved(7.5) is BUDGET  # a configured energy wins over the model's


def test_lower_charge_costs_less() -> None:
    p = BUDGET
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
        BudgetParams(spring_energy_full_j=9.0, **kwargs)


# ----- distrust of the boundary: the integrators cannot be poisoned --------------------------


@pytest.mark.parametrize("current", [1e9, -1e9, 1e308, -1e308, math.inf, math.nan, 5.5])
def test_implausible_current_is_refused_and_counted(current: float) -> None:
    est = SocEstimator(BatteryParams())
    est.update(open_circuit_voltage(0.4, 2), 0.0, 0.0)
    r = est.update(open_circuit_voltage(0.4, 2), current, 1.0)
    assert r.fault and r.soc == pytest.approx(0.4, abs=1e-6)
    assert est.rejected == 1
    assert est.update(open_circuit_voltage(0.4, 2), -0.5, 1.0).fault == ""  # and it goes on
    assert math.isfinite(est.soc)


def test_current_limit_comes_from_the_channel_table() -> None:
    from hopper_core.robot import CHANNEL_BY_NAME, channel_range

    lo, hi = channel_range(CHANNEL_BY_NAME["battery_current"])
    assert BatteryParams().max_current_a == max(-lo, hi)


@pytest.mark.parametrize("dt", [-1.0, math.nan, math.inf, 1e9, 5.01])
def test_a_time_step_out_of_range_is_not_integrated(dt: float) -> None:
    params = BatteryParams()
    est = SocEstimator(params)
    est.update(open_circuit_voltage(0.6, 2), 0.0, 0.0)
    # 4 A for the step would take 0.001 Ah a millisecond: none of it is counted; the estimate
    # is the sample's own (its open-circuit voltage, the sag of 4 A through the pack taken out).
    terminal = open_circuit_voltage(0.6, 2) - 4.0 * params.internal_resistance_ohm
    r = est.update(terminal, -4.0, dt)
    assert "not integrated" in r.fault and "open-circuit voltage" in r.fault
    assert r.soc == pytest.approx(0.6, abs=1e-6) and est.skipped == 1


@pytest.mark.parametrize(("dusk", "dawn"), [(0.21, 1.0), (0.9, 0.05)])
def test_after_a_gap_the_charge_is_the_packs_not_the_last_count(dusk: float, dawn: float) -> None:
    """A night asleep (the board reports nothing the estimator can integrate, a leap step of the
    lunar profile or the whole night): the first sample after it is a pack the sun filled or
    the heater emptied, and the estimate is that pack's, not dusk's count."""
    params = BatteryParams(max_dt_s=1800.0)
    est = SocEstimator(params)
    est.update(open_circuit_voltage(dusk, 2), 0.0, 0.0)
    awake_a = -0.46  # the simulated robot's awake draw: never a rest the OCV pull trusts
    terminal = open_circuit_voltage(dawn, 2) + awake_a * params.internal_resistance_ohm
    r = est.update(terminal, awake_a, 13.0 * 86400.0)
    assert r.soc == pytest.approx(dawn, abs=1e-6)
    assert r.energy_j == pytest.approx(dawn * params.energy_j)
    # Counting goes on from there.
    r = est.update(terminal, awake_a, 1800.0)  # 0.46 A for half an hour of a 1 Ah pack
    assert r.fault == "" and r.soc == pytest.approx(max(0.0, dawn + awake_a * 0.5), abs=1e-9)


def test_unknown_charge_is_nan_until_a_plausible_sample() -> None:
    est = SocEstimator(BatteryParams())
    assert math.isnan(est.update(math.nan, 0.0, 0.0).soc)
    assert math.isnan(est.update(7.6, 1e9, 0.0).soc)
    assert math.isfinite(est.update(7.6, 0.1, 0.0).soc)


@pytest.mark.parametrize(
    ("v", "i"),
    [(1e9, 1e9), (8.0, 1e18), (math.nan, 0.1), (8.0, math.inf), (30.0, 0.1), (8.0, -0.5)],
)
def test_solar_garbage_never_reaches_the_harvest(v: float, i: float) -> None:
    tracker = SolarTracker(SolarParams())
    tracker.update(8.0, 0.1, 1.0)
    s = tracker.update(v, i, 1.0)
    assert s.fault and math.isnan(s.power_w)
    assert tracker.harvested_j == pytest.approx(0.8) and tracker.rejected == 1
    assert tracker.update(8.0, 0.1, 1.0).harvested_j == pytest.approx(1.6)


def test_solar_power_beyond_the_panel_is_refused() -> None:
    p = SolarParams(area_m2=0.018, efficiency=0.2)
    assert p.max_power_w == pytest.approx(0.018 * 1361.0 * 0.2 * p.power_margin)
    tracker = SolarTracker(p)
    assert "beyond what the panel" in tracker.update(24.0, 1.9, 1.0).fault  # 45 W from 4.9 W
    assert tracker.harvested_j == 0.0


@pytest.mark.parametrize("dt", [-1.0, math.nan, 1e18])
def test_solar_time_step_out_of_range_is_not_integrated(dt: float) -> None:
    tracker = SolarTracker(SolarParams())
    s = tracker.update(8.0, 0.1, dt)
    assert "not integrated" in s.fault and s.harvested_j == 0.0
    assert s.power_w == pytest.approx(0.8)  # the sample itself was fine


def test_the_solar_gap_bound_is_the_batterys_declaration() -> None:
    """Both estimators take the same board samples: one default, unit, range and text."""
    solar = {f.name: f for f in dataclasses.fields(SolarParams)}["max_dt_s"]
    battery = {f.name: f for f in dataclasses.fields(BatteryParams)}["max_dt_s"]
    assert solar.default == battery.default == SolarParams().max_dt_s
    assert dict(solar.metadata) == dict(battery.metadata)


# ----- the estimator the power monitor runs ---------------------------------------------------


def board(stamp: float, **values: float) -> Any:
    from hopper_core.robot import ADC_CHANNELS, BoardReading, quantise, sample

    v = {
        "solar_voltage": 8.4,
        "solar_current": 0.12,
        "battery_voltage": 7.6,
        "battery_current": 0.1,
        "battery_temperature": 25.0,
        "board_temperature": 25.0,
    }
    v.update(values)
    return BoardReading(adc=sample(ADC_CHANNELS, quantise(v)), link_up=True, stamp=stamp)


def garbage(reading: Any, name: str, value: float) -> Any:
    adc = tuple(dataclasses.replace(s, value=value) if s.name == name else s for s in reading.adc)
    return dataclasses.replace(reading, adc=adc)


def test_estimator_integrates_plausible_samples() -> None:
    est = PowerEstimator(BatteryParams(), SolarParams())
    for k in range(11):
        assert est.update(board(0.05 * k))
    assert est.level is Level.OK and est.message == "ok"
    assert est.solar is not None and est.solar.harvested_j > 0.0
    assert math.isfinite(est.soc) and est.accepted == 11 and est.dropped == 0


def test_a_burst_of_garbage_changes_nothing_but_the_counters() -> None:
    est = PowerEstimator(BatteryParams(), SolarParams(), error_after=10)
    for k in range(5):
        est.update(board(0.05 * k))
    assert est.battery is not None and est.solar is not None
    soc, harvested = est.soc, est.solar.harvested_j
    bursts = [
        garbage(board(1.0), "battery_current", 1e9),
        garbage(board(1.0), "solar_voltage", 1e18),
        garbage(board(1.0), "solar_current", math.nan),
        garbage(board(1.0), "battery_voltage", -1e308),
        board(1.0, battery_voltage=1.0),  # on the channel, but no 2S pack reads 1 V
    ]
    for b in bursts:
        assert not est.update(b)
    assert est.dropped == 5 and est.consecutive_dropped == 5
    assert est.level is Level.WARN and "implausible" in est.message
    assert est.soc == soc and est.solar.harvested_j == harvested
    assert est.last_reason
    assert est.update(board(0.3))
    assert est.consecutive_dropped == 0 and est.level is Level.OK
    assert math.isfinite(est.solar.harvested_j)


def test_persistent_garbage_is_an_error_and_the_charge_unknown() -> None:
    est = PowerEstimator(BatteryParams(), SolarParams(), error_after=3)
    est.update(board(0.0))
    for _ in range(3):
        est.update(garbage(board(0.1), "battery_current", 1e9))
    assert est.level is Level.ERROR and "3 implausible board samples in a row" in est.message
    assert math.isnan(est.soc)
    est.update(board(0.2))
    assert est.level is Level.OK and math.isfinite(est.soc)


def test_a_wild_stamp_costs_one_step_not_the_rest() -> None:
    est = PowerEstimator(BatteryParams(), SolarParams())
    est.update(board(0.0))
    est.update(board(2.1e9))  # 2037
    assert "not integrated" in est.message and est.level is Level.WARN
    est.update(board(0.1))  # back: a negative step, not integrated either
    assert est.solar is not None
    before = est.solar.harvested_j
    est.update(board(0.2))
    assert est.level is Level.OK
    assert est.solar.harvested_j > before


def test_a_board_not_heard_leaves_the_charge_and_temperature_unknown_until_it_is() -> None:
    """The board link's HIBERNATING (the companion cut for the night): the reports say the link
    is down. From the first of them the pack is not measured: its charge and temperature are
    unknown (NaN), not dusk's, and the first report heard again gives both afresh."""
    params = BatteryParams(max_dt_s=1800.0)
    est = PowerEstimator(params, SolarParams(max_dt_s=1800.0), error_after=10)
    dusk = open_circuit_voltage(0.5, 2) - 0.1 * params.internal_resistance_ohm
    est.update(board(0.0, battery_voltage=dusk, battery_current=-0.1, battery_temperature=20.0))
    assert est.soc == pytest.approx(0.5, abs=0.03)
    assert est.temperature_c == pytest.approx(20.0, abs=0.2)
    down = dataclasses.replace(board(1800.0), link_up=False)
    assert not est.update(down)
    assert est.consecutive_dropped == 1 < est.error_after  # not yet persistent trouble
    assert math.isnan(est.soc) and math.isnan(est.temperature_c)
    assert est.level is Level.WARN and "not measured" in est.message
    for k in range(2, 600):  # the night, one report per leap step
        est.update(dataclasses.replace(board(1800.0 * k), link_up=False))
    assert math.isnan(est.soc) and math.isnan(est.temperature_c)
    # The wake: a pack the sun has filled, cold; awake, it draws 0.46 A.
    full = open_circuit_voltage(1.0, 2) - 0.46 * params.internal_resistance_ohm
    assert est.update(
        board(1800.0 * 600 + 30.0, battery_voltage=full, battery_current=-0.46,
              battery_temperature=-40.0)
    )  # fmt: skip
    assert est.soc == pytest.approx(1.0, abs=0.03)
    assert est.temperature_c == pytest.approx(-40.0, abs=0.2)
    assert not est.unheard and "open-circuit voltage" in est.note


def test_rejected_before_conversion_is_counted() -> None:
    est = PowerEstimator(BatteryParams(), SolarParams(), error_after=1)
    assert not est.reject("arrays differ")
    assert est.level is Level.ERROR and est.last_reason == "arrays differ"
    assert "no plausible" not in est.message


@NO_DEADLINE
@given(
    st.lists(
        st.tuples(
            st.sampled_from(
                ["battery_voltage", "battery_current", "solar_voltage", "solar_current"]
            ),
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(allow_nan=True, allow_infinity=True),
        ),
        max_size=30,
    )
)
def test_no_sequence_of_samples_makes_the_estimate_nan_for_good(
    samples: list[tuple[str, float, float]],
) -> None:
    est = PowerEstimator(BatteryParams(), SolarParams(), error_after=1000)
    est.update(board(0.0))
    for name, value, stamp in samples:
        est.update(dataclasses.replace(garbage(board(0.0), name, value), stamp=stamp))
        assert est.solar is not None and math.isfinite(est.solar.harvested_j)
        assert 0.0 <= est.soc <= 1.0
    est.update(board(1e6))
    assert est.update(board(1e6 + 0.05)) and est.level is Level.OK


# ----- the harvest total across a restart ------------------------------------------------------


def test_the_harvest_total_survives_a_restart_and_a_bad_file_says_why(tmp_path: Path) -> None:
    path = tmp_path / "state" / "power_state.json"
    assert power_persist.load(path) is None  # a first start: nothing kept yet
    power_persist.save(path, power_persist.PowerRecord(123.5, 60.0))
    assert power_persist.load(path) == power_persist.PowerRecord(123.5, 60.0)
    assert not list(path.parent.glob(".*tmp*"))  # the temporary file was renamed over it
    for bad, why in (
        ('{"schema": "hopper-power-state/1", "harvested_j": -1.0}', "not a total"),
        ('{"schema": "hopper-power-state/1", "harvested_j": "12"}', "not a number"),
        ('{"schema": "hopper-power-state/1", "harvested_j": true}', "not a number"),
        ('{"schema": "hopper-cycle-state/1", "harvested_j": 1.0}', "not a hopper-power-state/1"),
        ('{"schema": "hopper-power-state/1", "harvested_j": 1e4', "unreadable"),  # torn
    ):
        path.write_text(bad)
        with pytest.raises(ConfigError, match=why):
            power_persist.load(path)
    for total in (math.nan, math.inf, -0.5):
        with pytest.raises(ValueError, match="not a total to keep"):
            power_persist.save(path, power_persist.PowerRecord(total))
