"""The sim node standing in for the board link's ``board/hibernate`` and leaping on
``power/budget`` (in-process; the waits are bounded guards, every assertion is on sim time)."""

from __future__ import annotations

import itertools
from typing import Any

from _auth import sign, signed
from _ros_helpers import spin_until
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hopper_core import names
from hopper_msgs.msg import BoardState, EnergyBudget, ErrorCode, ServoStates
from hopper_msgs.srv import Hibernate
from hopper_ros import qos
from hopper_ros.convert import time_msg
from hopper_sim.sim_node import SimNode


def make_sim(ctx: Context, **params: Any) -> SimNode:
    return SimNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
    )


def _call(executor: SingleThreadedExecutor, client: Any, request: Any) -> Any:
    assert spin_until(executor, client.service_is_ready, 10.0)
    future = client.call_async(sign(request, client.srv_name))
    assert spin_until(executor, future.done, 10.0)
    return future.result()


def test_hibernate_cuts_the_link_and_the_servos_as_the_board_link_would(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = make_sim(ros_context, time_scale=10.0)
    probe = Node("probe", context=ros_context)
    boards: list[BoardState] = []
    servos: list[ServoStates] = []
    probe.create_subscription(
        BoardState, names.BOARD_STATE, boards.append, qos.of(names.BOARD_STATE)
    )
    probe.create_subscription(
        ServoStates, names.SERVO_STATES, servos.append, qos.of(names.SERVO_STATES)
    )
    client = probe.create_client(Hibernate, names.BOARD_HIBERNATE)
    executor.add_node(sim)
    executor.add_node(probe)
    # The spring held off its stop: refused as the board link refuses it.
    w = sim.world
    w.pawl_engaged, w.crouched, w.nut = True, False, 0.5
    res = _call(executor, client, Hibernate.Request(shutdown_s=1.0))
    assert res.error_code == ErrorCode.WRONG_PHASE and "discharge the spring" in res.error_msg
    w.pawl_engaged = False
    bad = _call(executor, client, Hibernate.Request(dwell_s=0.5))
    assert bad.error_code == ErrorCode.INVALID_ARGUMENT
    res = _call(executor, client, Hibernate.Request(shutdown_s=1.0))
    assert res.error_code == ErrorCode.NONE and res.error_msg == ""
    acked_s = sim.sim_time_s

    def cut() -> bool:
        return any(not b.link_up for b in boards)

    assert spin_until(executor, cut, 20.0)
    down = next(b for b in boards if not b.link_up)
    stamp = down.header.stamp.sec + down.header.stamp.nanosec * 1e-9
    assert down.digital_outputs & BoardState.DO_POWER_CUT
    assert acked_s + 1.0 - 0.5 <= stamp <= acked_s + 1.0 + 0.5  # shutdown_s after the ACK
    assert w.power_cut
    assert spin_until(executor, lambda: not any(s.online for s in servos[-1].servos), 10.0)


def test_a_budget_that_says_wait_makes_the_clock_leap(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = make_sim(ros_context, time_scale=10.0, leap_step_s=600.0, leap_min_s=60.0)
    probe = Node("probe", context=ros_context)
    clocks: list[float] = []
    probe.create_subscription(
        Clock,
        names.CLOCK,
        lambda c: clocks.append(c.clock.sec + c.clock.nanosec * 1e-9),
        qos.of(names.CLOCK),
    )
    budget = signed(
        probe.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET)), names.BUDGET
    )
    executor.add_node(sim)
    executor.add_node(probe)
    assert spin_until(executor, lambda: len(clocks) > 2, 10.0)
    now = sim.sim_time_s
    msg = EnergyBudget(hop_allowed=False, time_to_next_hop=3000.0, reason="WAIT at local 10:00")
    msg.header.stamp = time_msg(now)
    budget.publish(msg)
    assert spin_until(executor, lambda: sim.sim_time_s >= now + 2900.0, 20.0)
    jumps = [b - a for a, b in itertools.pairwise(clocks)]
    assert max(jumps) >= 600.0 - 1e-6  # /clock leapt a whole rest step at once
    assert sim.sim.pacer.leaps >= 4
    # An allowed hop ends the hold: full-rate frames again.
    leaps = sim.sim.pacer.leaps
    msg = EnergyBudget(hop_allowed=True, time_to_next_hop=0.0)
    msg.header.stamp = time_msg(sim.sim_time_s)
    budget.publish(msg)
    spin_until(executor, lambda: False, 0.5)
    assert sim.sim.pacer.leaps <= leaps + 1
