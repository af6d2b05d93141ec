"""The cycle node survives its world: an error in its own tick, a simulator that dies."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from _auth import sign
from _ros_helpers import fast_servo_table, spin_until
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_control.cycle import CycleNode
from hopper_core import names
from hopper_core.eventlog import read_events
from hopper_msgs.action import Hop
from hopper_msgs.msg import ErrorCode, HopperState
from hopper_msgs.srv import Charge, Discharge
from hopper_sim.sim_node import SimNode


def stack(
    ctx: Context, executor: SingleThreadedExecutor, events: str = ""
) -> tuple[SimNode, CycleNode, Node, list[Any]]:
    table = fast_servo_table(6.0)
    sim = SimNode(
        context=ctx,
        parameter_overrides=[
            Parameter("time_scale", value=2.0),
            Parameter("servo_table", value=table),
        ],
    )
    cycle = CycleNode(
        context=ctx,
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("servo_table", value=table),
            Parameter("event_log", value=events),
        ],
    )
    probe = Node("probe", context=ctx)
    states: list[HopperState] = []
    probe.create_subscription(HopperState, "hopper/state", states.append, 50)
    for n in (sim, cycle, probe):
        executor.add_node(n)
    assert spin_until(
        executor, lambda: bool(states) and states[-1].phase == HopperState.PHASE_IDLE, 30.0
    )
    return sim, cycle, probe, states


def test_an_error_in_the_control_tick_latches_internal_fault_and_keeps_serving(
    ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> None:
    log = tmp_path / "events.jsonl"
    _sim, cycle, probe, states = stack(ros_context, executor, str(log))
    charge = probe.create_client(Charge, "hopper/charge")
    assert spin_until(executor, charge.service_is_ready, 10.0)
    pending = charge.call_async(sign(Charge.Request(charge_level=0.5), charge.srv_name))
    assert spin_until(executor, lambda: states[-1].phase == HopperState.PHASE_CHARGE, 30.0)
    original = cycle.supervisor.ctl.update

    def broken(_sensors: Any) -> Any:
        raise ValueError("math domain error")  # what a poisoned sample once did

    cycle.supervisor.ctl.update = broken  # type: ignore[method-assign]
    assert spin_until(executor, lambda: states[-1].fault_code == HopperState.FAULT_INTERNAL, 10.0)
    cycle.supervisor.ctl.update = original  # type: ignore[method-assign]
    assert "math domain error" in states[-1].fault_text
    assert states[-1].phase == HopperState.PHASE_FAULT
    # The running request ends with a code instead of hanging.
    assert spin_until(executor, pending.done, 10.0)
    assert pending.result().error_code == ErrorCode.HARDWARE_FAULT
    # The spring the pawl holds can still be unloaded: discharge is served from FAULT.
    discharge = probe.create_client(Discharge, "hopper/discharge")
    assert spin_until(executor, discharge.service_is_ready, 10.0)
    done = discharge.call_async(sign(Discharge.Request(), discharge.srv_name))
    assert spin_until(executor, done.done, 60.0)
    assert done.result().error_code == ErrorCode.NONE, done.result().error_msg
    assert spin_until(executor, lambda: states[-1].phase == HopperState.PHASE_IDLE, 10.0)
    # The durable record of it: the phases, the fault with its code and text (written on the
    # cycle's writer thread: read once it has nothing queued).
    assert spin_until(executor, lambda: cycle._events.queued == 0, 10.0)
    events = read_events(log)
    assert any(e["kind"] == "fault" and e["code"] == 99 for e in events)
    phases = [e["new"] for e in events if e["kind"] == "phase"]
    assert phases[:3] == ["IDLE", "RETRACT", "CHARGE"] and "FAULT" in phases
    assert phases[-2:] == ["DISCHARGE", "IDLE"]


def test_a_dead_simulator_faults_the_cycle_and_ends_the_hop(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim, _cycle, probe, states = stack(ros_context, executor)
    client = ActionClient(probe, Hop, "hopper/hop")
    assert spin_until(executor, client.server_is_ready, 10.0)
    goal = client.send_goal_async(sign(Hop.Goal(heading=0.0, charge_level=0.8), names.HOP_ACTION))
    assert spin_until(executor, goal.done, 10.0)
    handle = goal.result()
    assert handle is not None and handle.accepted
    assert spin_until(executor, lambda: states[-1].phase == HopperState.PHASE_RETRACT, 30.0)
    # The simulator dies: no more servo/states, board/state, nor /clock.
    executor.remove_node(sim)
    sim.destroy_node()
    assert spin_until(
        executor,
        lambda: (
            states[-1].fault_code in (HopperState.FAULT_SERVO_OFFLINE, HopperState.FAULT_BOARD_LINK)
        ),
        10.0,
    )
    result = handle.get_result_async()
    assert spin_until(executor, result.done, 10.0)
    assert result.result().result.error_code != ErrorCode.NONE
