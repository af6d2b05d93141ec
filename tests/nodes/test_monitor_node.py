"""The monitor node reports live streams as OK and silent ones as STALE."""

from __future__ import annotations

from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_control.monitor import MonitorNode
from hopper_sim.sim_node import SimNode


def levels(array: DiagnosticArray) -> dict[str, int]:
    return {s.hardware_id: s.level[0] for s in array.status}


def test_live_streams_ok_then_stale_when_the_sim_stops(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = SimNode(context=ros_context)
    monitor = MonitorNode(
        context=ros_context, parameter_overrides=[Parameter("diagnostics_period_s", value=0.2)]
    )
    probe = Node("probe", context=ros_context)
    diags: list[DiagnosticArray] = []
    probe.create_subscription(
        DiagnosticArray,
        "diagnostics",
        lambda m: diags.append(m) if m.status and m.status[0].name.startswith("monitor") else None,
        10,
    )
    for n in (sim, monitor, probe):
        executor.add_node(n)
    ok = {"servo/states": DiagnosticStatus.OK[0], "board/state": DiagnosticStatus.OK[0]}
    assert spin_until(executor, lambda: bool(diags) and levels(diags[-1]) == ok, 10.0)
    executor.remove_node(sim)
    sim.destroy_node()
    stale = {"servo/states": DiagnosticStatus.STALE[0], "board/state": DiagnosticStatus.STALE[0]}
    assert spin_until(executor, lambda: levels(diags[-1]) == stale, 5.0), levels(diags[-1])
    assert "STALE" in monitor.summary()
