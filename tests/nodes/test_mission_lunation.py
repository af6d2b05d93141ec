"""The mission over a lunation (in-process, on a /clock the test publishes): its wait ends at
the budget's stamp plus its time (a budget read after the clock leapt does not wait the leap
again), the next hop waits for a budget newer than the last result, and ``end_after_s`` ends
the mission as done. The waits are bounded guards; the assertions are on the node clock."""

from __future__ import annotations

import time
from typing import Any

from _ros_helpers import spin_until
from rclpy.action import ActionServer
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hopper_bringup.mission import MissionNode
from hopper_core import names
from hopper_msgs.action import Hop
from hopper_msgs.msg import EnergyBudget, HopperState
from hopper_ros import qos
from hopper_ros.convert import time_msg


class Robot:
    """The clock, the cycle's state, the power monitor's budget and a hop server."""

    def __init__(self, context: Context) -> None:
        self.node = Node("robot", context=context)
        self.goals: list[float] = []
        self.now_s = 0.0
        self.budget_stamp_s = 0.0
        self.budget = EnergyBudget(hop_allowed=True, time_to_next_hop=0.0)
        self._server = ActionServer(self.node, Hop, names.HOP_ACTION, self._execute)
        self._clock = self.node.create_publisher(Clock, names.CLOCK, qos.of(names.CLOCK))
        self._state = self.node.create_publisher(
            HopperState, names.HOPPER_STATE, qos.of(names.HOPPER_STATE)
        )
        self._budget = self.node.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET))
        self.node.create_timer(0.05, self._tick)

    def _tick(self) -> None:
        self._clock.publish(Clock(clock=time_msg(self.now_s)))
        self._state.publish(HopperState(phase=HopperState.PHASE_IDLE))
        self.budget.header.stamp = time_msg(self.budget_stamp_s)
        self._budget.publish(self.budget)

    def _execute(self, goal: Any) -> Hop.Result:
        self.goals.append(self.now_s)
        goal.succeed()
        return Hop.Result(error_code=0, hop_number=len(self.goals), charge_level=1.0)


def _spin_for(executor: SingleThreadedExecutor, wall_s: float) -> None:
    end = time.monotonic() + wall_s
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def _mission(context: Context, **params: Any) -> MissionNode:
    return MissionNode(
        context=context,
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("start_delay_s", value=0.0),
            *(Parameter(k, value=v) for k, v in params.items()),
        ],
    )


def test_a_wait_read_after_a_leap_ends_at_the_budgets_time(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    robot = Robot(ros_context)
    # A budget computed at 1000 s says 3600 s more; the clock has already leapt to 2800 s.
    robot.now_s, robot.budget_stamp_s = 2800.0, 1000.0
    robot.budget = EnergyBudget(hop_allowed=False, time_to_next_hop=3600.0, reason="WAIT")
    mission = _mission(ros_context, headings=[0.0], charge_levels=[1.0])
    for n in (robot.node, mission):
        executor.add_node(n)
    assert spin_until(executor, lambda: mission._sun_until_s is not None, 10.0)
    assert mission._sun_until_s == 4600.0  # not 2800 + 3600
    robot.now_s, robot.budget_stamp_s = 4600.0, 4600.0
    robot.budget = EnergyBudget(hop_allowed=True, time_to_next_hop=0.0)
    assert spin_until(executor, lambda: mission.finished, 10.0)
    assert robot.goals == [4600.0] and mission.completed


def test_the_next_hop_waits_for_a_budget_after_the_result_and_the_end_is_done(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    robot = Robot(ros_context)
    robot.now_s, robot.budget_stamp_s = 100.0, 100.0
    mission = _mission(
        ros_context, headings=[0.0, 0.0, 0.0], charge_levels=[1.0, 1.0, 1.0], end_after_s=5000.0
    )
    for n in (robot.node, mission):
        executor.add_node(n)
    assert spin_until(executor, lambda: len(robot.goals) == 1, 10.0)
    # The budget on hand (stamped 100 s, before the result) says hop: it is not taken.
    _spin_for(executor, 1.5)
    assert len(robot.goals) == 1
    robot.budget_stamp_s = 101.0  # a budget after the hop: the planner's cadence, 1 h
    robot.budget = EnergyBudget(hop_allowed=False, time_to_next_hop=3600.0, reason="WAIT")
    assert spin_until(executor, lambda: mission._sun_until_s == 3701.0, 10.0)
    assert len(robot.goals) == 1
    # The mission's end passes during the wait: over, done, one hop of three flown.
    robot.now_s = 5000.0
    assert spin_until(executor, lambda: mission.finished, 10.0)
    assert mission.completed and not mission.failed and len(robot.goals) == 1
    assert "the mission's end at 5000 s" in mission.summary()


def test_a_hibernating_robot_is_not_asked_until_the_planner_says_hop(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    robot = Robot(ros_context)
    robot.now_s, robot.budget_stamp_s = 100.0, 100.0
    robot.budget = EnergyBudget(
        hop_allowed=False,
        time_to_next_hop=3600.0,
        decision=EnergyBudget.DECISION_HIBERNATE,
        reason="HIBERNATE at local 17:46",
    )
    mission = _mission(ros_context, headings=[0.0], charge_levels=[1.0])
    for n in (robot.node, mission):
        executor.add_node(n)
    assert spin_until(executor, lambda: mission._asleep, 10.0)
    # A WAIT in the grace, then the cut: the power monitor knows no charge (no time); the
    # night passes (the cycle not ready meanwhile, past the server timeout); nothing is asked.
    robot.budget = EnergyBudget(
        hop_allowed=False, time_to_next_hop=60.0, decision=EnergyBudget.DECISION_WAIT
    )
    _spin_for(executor, 1.0)
    robot.budget = EnergyBudget(hop_allowed=False, time_to_next_hop=float("inf"))
    robot.now_s = robot.budget_stamp_s = 1_300_000.0
    _spin_for(executor, 1.5)
    assert robot.goals == [] and not mission.finished
    # Awake again, the planner says hop: the goal goes.
    robot.budget = EnergyBudget(hop_allowed=True, decision=EnergyBudget.DECISION_HOP)
    assert spin_until(executor, lambda: mission.finished, 10.0)
    assert robot.goals == [1_300_000.0] and mission.completed
