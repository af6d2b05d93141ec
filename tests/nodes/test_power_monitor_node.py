"""The power monitor against the simulator's board/state: battery, solar and budget published;
implausible reports dropped and counted, never integrated."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from _auth import signed
from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState

from hopper_control.power_monitor import PowerMonitorNode
from hopper_core import names
from hopper_core.power.battery import soc_from_ocv
from hopper_core.power.persist import load as power_load
from hopper_core.robot import ADC_CHANNELS, BoardReading, quantise, sample
from hopper_msgs.msg import BoardState, EnergyBudget, SolarState
from hopper_ros import qos
from hopper_ros.convert import board_state, time_msg
from hopper_sim.sim_node import SimNode


def test_publishes_power_topics_from_board_state(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=4.0)])
    # On the sim's clock, as in the sim profile: the site's time is the world's.
    monitor = PowerMonitorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("publish_rate_hz", value=5.0),
            Parameter("use_sim_time", value=True),
        ],
    )
    probe = Node("probe", context=ros_context)
    got: dict[str, list[Any]] = {"battery": [], "solar": [], "budget": []}
    probe.create_subscription(
        BatteryState, names.BATTERY, got["battery"].append, qos.of(names.BATTERY)
    )
    probe.create_subscription(SolarState, names.SOLAR, got["solar"].append, qos.of(names.SOLAR))
    probe.create_subscription(
        EnergyBudget, names.BUDGET, got["budget"].append, qos.of(names.BUDGET)
    )
    for n in (sim, monitor, probe):
        executor.add_node(n)
    assert spin_until(executor, lambda: all(len(v) >= 2 for v in got.values()), 15.0)
    battery = got["battery"][-1]
    # The sim's pack sits at 7.6 V charging at 0.12 A: SOC from OCV, compensated by I*R.
    expected = soc_from_ocv(battery.voltage - battery.current * 0.06, 2)
    assert battery.percentage == pytest.approx(expected, abs=0.01)
    assert battery.power_supply_technology == BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
    solar = got["solar"][-1]
    assert solar.power == pytest.approx(solar.voltage * solar.current)
    assert solar.harvested_energy > 0.0
    budget = got["budget"][-1]
    assert budget.energy_per_hop > budget.spring_energy > 0.0
    # The default site's morning sun, a pack at 80 % and 20 degC: the planner says hop.
    verdict = monitor.verdict
    assert verdict is not None and verdict.decision is not None
    assert budget.hop_allowed and budget.reason == "" and budget.time_to_next_hop == 0.0
    assert str(verdict.decision).startswith("HOP at local 08:5")
    assert verdict.sun_time_s - monitor.gate.site.epoch_s == pytest.approx(sim.sim_time_s, abs=2.0)
    assert battery.temperature == pytest.approx(20.0, abs=1.0)  # the world's core
    assert monitor.estimator.dropped == 0  # the simulator's reports are all plausible


# ----- hostile board/state --------------------------------------------------------------------

GOOD = {
    "solar_voltage": 8.4,
    "solar_current": 0.12,
    "battery_voltage": 7.6,
    "battery_current": 0.1,
    "battery_temperature": 25.0,
    "board_temperature": 25.0,
}


def report(t_s: float, **override: float) -> BoardState:
    """A board/state as the board link publishes it; ``override`` replaces values only (so the
    value no longer matches its raw count, as a corrupted or forged message would)."""
    reading = BoardReading(adc=sample(ADC_CHANNELS, quantise(GOOD)), link_up=True)
    msg = board_state(reading, time_msg(t_s))
    for name, value in override.items():
        msg.adc_values[msg.adc_names.index(name)] = value
    return msg


class Rig:
    def __init__(
        self,
        context: Context,
        executor: SingleThreadedExecutor,
        error_after: int = 5,
        extra: list[Parameter] | None = None,
    ) -> None:
        self.executor = executor
        self.monitor = PowerMonitorNode(
            context=context,
            parameter_overrides=[
                Parameter("publish_rate_hz", value=20.0),
                Parameter("error_after_samples", value=error_after),
                *(extra or []),
            ],
        )
        self.probe = Node("probe", context=context)
        self.diags: list[DiagnosticStatus] = []
        self.energy: list[DiagnosticStatus] = []
        self.probe.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.of(names.DIAGNOSTICS)
        )
        self.pub = signed(
            self.probe.create_publisher(BoardState, names.BOARD_STATE, qos.of(names.BOARD_STATE)),
            names.BOARD_STATE,
        )
        for n in (self.monitor, self.probe):
            executor.add_node(n)

    def _on_diag(self, m: DiagnosticArray) -> None:
        self.diags.extend(s for s in m.status if s.name == "power_monitor: battery")
        self.energy.extend(s for s in m.status if s.name == "power_monitor: energy")

    def send(self, msg: BoardState) -> None:
        """Publish one report and spin until the monitor has taken it (accepted or dropped)."""
        est = self.monitor.estimator
        seen = est.accepted + est.dropped
        self.pub.publish(msg)
        assert spin_until(self.executor, lambda: est.accepted + est.dropped > seen, 10.0)

    def diagnostic(self, predicate: Any) -> DiagnosticStatus:
        self.diags.clear()
        assert spin_until(self.executor, lambda: any(predicate(d) for d in self.diags), 10.0)
        return next(d for d in self.diags if predicate(d))


def test_a_burst_of_garbage_does_not_move_the_estimate(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    rig = Rig(ros_context, executor, error_after=10)
    for k in range(5):
        rig.send(report(100.0 + 0.05 * k))
    est = rig.monitor.estimator
    assert est.solar is not None
    soc, harvested = est.soc, est.solar.harvested_j
    for bad in (
        report(100.3, battery_current=1e9),  # the measured failure: SOC pinned at 100 %
        report(100.35, solar_voltage=1e9, solar_current=1e9),  # 1e18 W, harvest NaN for good
        report(100.4, battery_voltage=math.nan),
        report(100.45, solar_current=-1e308),
    ):
        rig.send(bad)
    assert est.dropped == 4 and est.soc == soc and est.solar.harvested_j == harvested
    # The first WARN after the burst can be one published before its last drop (in flight on
    # a loaded machine): the one that counts all four must come, naming the last reason.
    status = rig.diagnostic(
        lambda d: (
            d.level == DiagnosticStatus.WARN
            and {kv.key: kv.value for kv in d.values}.get("dropped") == "4"
        )
    )
    values = {kv.key: kv.value for kv in status.values}
    assert "solar_current" in values["last_drop_reason"]
    rig.send(report(100.5))
    status = rig.diagnostic(lambda d: d.level == DiagnosticStatus.OK)
    assert math.isfinite(est.solar.harvested_j) and est.solar.harvested_j > harvested


def test_persistent_garbage_is_an_error_not_a_crash(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    rig = Rig(ros_context, executor, error_after=3)
    budgets: list[EnergyBudget] = []
    rig.probe.create_subscription(EnergyBudget, names.BUDGET, budgets.append, qos.of(names.BUDGET))
    rig.send(report(5.0))
    mismatched = report(5.1)
    mismatched.adc_raw = mismatched.adc_raw[:2]  # arrays of different lengths
    rig.send(mismatched)
    rig.send(report(5.2, battery_current=1e308))
    rig.send(report(5.3, battery_current=-math.inf))
    status = rig.diagnostic(lambda d: d.level == DiagnosticStatus.ERROR)
    assert "3 implausible board samples in a row" in status.message
    assert math.isnan(rig.monitor.estimator.soc)
    budgets.clear()
    assert spin_until(executor, lambda: bool(budgets), 10.0)
    assert not budgets[-1].hop_allowed and "unknown" in budgets[-1].reason
    rig.send(report(5.35))
    rig.diagnostic(lambda d: d.level == DiagnosticStatus.OK)
    assert math.isfinite(rig.monitor.estimator.soc)


def test_missing_channels_and_link_down_are_reported_not_crashed(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    rig = Rig(ros_context, executor, error_after=100)
    bad = BoardState(
        adc_names=["battery_voltage"],
        adc_raw=[500],
        adc_values=[500 * 10.0 / 1023],
        adc_units=["V"],
        link_up=True,
    )
    rig.send(bad)
    status = rig.diagnostic(lambda d: "missing ADC channel(s)" in d.message)
    assert status.level == DiagnosticStatus.WARN
    rig.send(BoardState())  # link down: no values
    rig.diagnostic(lambda d: "link down" in d.message)


def test_the_harvest_total_survives_a_restart(
    ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> None:
    state = tmp_path / "power_state.json"
    kept = [Parameter("state_file", value=str(state))]
    rig = Rig(ros_context, executor, extra=kept)
    for k in range(20):
        rig.send(report(100.0 + 0.05 * k))
    est = rig.monitor.estimator
    assert est.solar is not None and est.solar.harvested_j > 0.0
    harvested = est.solar.harvested_j
    executor.remove_node(rig.monitor)
    rig.monitor.destroy_node()  # a clean stop writes the total (a kill loses one period of it)
    assert power_load(state) is not None and power_load(state).harvested_j == harvested

    again = PowerMonitorNode(
        context=ros_context,
        parameter_overrides=[Parameter("publish_rate_hz", value=20.0), *kept],
    )
    executor.add_node(again)
    assert again.estimator.solar_tracker.harvested_j == harvested
    rig.monitor = again
    rig.send(report(200.0))
    rig.send(report(200.05))
    assert again.estimator.solar is not None
    assert again.estimator.solar.harvested_j > harvested  # counting on from the kept total
    status = rig.diagnostic(lambda d: d.level == DiagnosticStatus.OK)
    values = {kv.key: kv.value for kv in status.values}
    assert values["harvest_total"] == f"restored {harvested:.1f} J"


def test_an_unreadable_state_file_is_said_and_the_total_counts_from_zero(
    ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> None:
    state = tmp_path / "power_state.json"
    state.write_text('{"schema": "hopper-power-state/1", "harvested_j": NaN}')
    rig = Rig(ros_context, executor, extra=[Parameter("state_file", value=str(state))])
    assert rig.monitor.estimator.solar_tracker.harvested_j == 0.0
    rig.send(report(100.0))
    status = rig.diagnostic(lambda d: "harvest_total" in {kv.key for kv in d.values})
    values = {kv.key: kv.value for kv in status.values}
    assert (
        values["harvest_total"].startswith("not restored")
        and "counting from 0" in (values["harvest_total"])
    )
    # The unreadable file is kept aside for whoever wants to read it, not overwritten.
    assert (tmp_path / "power_state.json.unreadable").read_text().endswith("NaN}")


def test_the_planners_refusal_reaches_the_budget_and_the_diagnostics(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """A pack too cold to give the hop's current: refused with the limit and when to ask again;
    a hop on hopper/state starts the cadence."""
    from hopper_msgs.msg import HopperState

    rig = Rig(ros_context, executor, extra=[Parameter("clock_zero", value="start")])
    budgets: list[EnergyBudget] = []
    rig.probe.create_subscription(EnergyBudget, names.BUDGET, budgets.append, qos.of(names.BUDGET))
    cold = BoardReading(
        adc=sample(ADC_CHANNELS, quantise({**GOOD, "battery_temperature": -25.0})), link_up=True
    )
    rig.send(board_state(cold, time_msg(10.0)))
    assert spin_until(executor, lambda: bool(budgets) and bool(rig.energy), 10.0)
    refused = budgets[-1]
    assert not refused.hop_allowed
    temp = cold.value("battery_temperature")  # -25 degC through the ADC's count
    assert "cannot give the hop's 1 A" in refused.reason
    assert f"no discharge at {temp:.1f} degC" in refused.reason
    assert refused.time_to_next_hop == rig.monitor.gate.params.forecast_step_s
    energy = {kv.key: kv.value for kv in rig.energy[-1].values}
    assert rig.energy[-1].level == DiagnosticStatus.WARN
    assert energy["pack_temperature_c"] == f"{temp:.1f}" and energy["discharge_limit_a"] == "0.00"
    # Warm again: the planner's HOP (the default site's morning at the node's start).
    rig.send(report(10.1))
    budgets.clear()
    assert spin_until(executor, lambda: bool(budgets), 10.0)
    assert budgets[-1].hop_allowed
    state_pub = rig.probe.create_publisher(
        HopperState, names.HOPPER_STATE, qos.of(names.HOPPER_STATE)
    )
    gate = rig.monitor.gate
    for count in (3, 4):  # the first count is where it stands; the next is a hop
        state_pub.publish(HopperState(hop_count=count))
        assert spin_until(executor, lambda c=count: rig.monitor._hop_count == c, 10.0)
    assert math.isfinite(gate.last_hop_s)
