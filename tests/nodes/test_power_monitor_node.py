"""The power monitor against the simulator's board/state: battery, solar and budget published."""

from __future__ import annotations

import math
from typing import Any

import pytest
from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState

from hopper_control.power_monitor import PowerMonitorNode
from hopper_core.power.battery import soc_from_ocv
from hopper_msgs.msg import BoardState, EnergyBudget, SolarState
from hopper_sim.sim_node import SimNode


def test_publishes_power_topics_from_board_state(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=4.0)])
    monitor = PowerMonitorNode(
        context=ros_context, parameter_overrides=[Parameter("publish_rate_hz", value=5.0)]
    )
    probe = Node("probe", context=ros_context)
    got: dict[str, list[Any]] = {"battery": [], "solar": [], "budget": []}
    probe.create_subscription(BatteryState, "power/battery", got["battery"].append, 10)
    probe.create_subscription(SolarState, "power/solar", got["solar"].append, 10)
    probe.create_subscription(EnergyBudget, "power/budget", got["budget"].append, 10)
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
    assert budget.hop_allowed == (budget.battery_energy >= budget.energy_per_hop)


def test_missing_channels_are_reported_not_crashed(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    monitor = PowerMonitorNode(
        context=ros_context, parameter_overrides=[Parameter("publish_rate_hz", value=5.0)]
    )
    probe = Node("probe", context=ros_context)
    diags: list[DiagnosticArray] = []
    probe.create_subscription(
        DiagnosticArray,
        "diagnostics",
        lambda m: (
            diags.append(m) if m.status and m.status[0].name.startswith("power_monitor") else None
        ),
        10,
    )
    pub = probe.create_publisher(BoardState, "board/state", 10)
    for n in (monitor, probe):
        executor.add_node(n)
    bad = BoardState(
        adc_names=["battery_voltage"], adc_raw=[500], adc_values=[math.nan], adc_units=["V"]
    )

    def reported() -> bool:
        pub.publish(bad)
        return any("lacks channel(s)" in d.status[0].message for d in diags)

    assert spin_until(executor, reported, 10.0)
