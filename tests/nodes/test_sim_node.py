"""The simulation node in-process: it publishes what the hardware would and obeys commands."""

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
from rosgraph_msgs.msg import Clock

from hopper_core.errors import ConfigError
from hopper_msgs.msg import BoardState, ServoCommand, ServoCommands, ServoStates
from hopper_sim.sim_node import SimNode


def make_sim(ctx: Context, **params: Any) -> SimNode:
    return SimNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
    )


def test_publishes_servo_board_clock_and_diagnostics(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = make_sim(ros_context, time_scale=4.0)
    probe = Node("probe", context=ros_context)
    got: dict[str, list[Any]] = {"servo": [], "board": [], "clock": [], "diag": []}
    probe.create_subscription(ServoStates, "servo/states", got["servo"].append, 10)
    probe.create_subscription(BoardState, "board/state", got["board"].append, 10)
    probe.create_subscription(Clock, "/clock", got["clock"].append, 10)
    probe.create_subscription(DiagnosticArray, "diagnostics", got["diag"].append, 10)
    executor.add_node(sim)
    executor.add_node(probe)
    assert spin_until(executor, lambda: all(got.values()), 10.0), {
        k: len(v) for k, v in got.items()
    }
    states = got["servo"][-1]
    assert [s.id for s in states.servos] == [1, 2, 3, 4]
    assert [s.name for s in states.servos] == ["screw", "pawl", "righting", "steering"]
    assert states.servos[0].mode == 1 and math.isnan(states.servos[0].position)
    board = got["board"][-1]
    assert (
        len(board.adc_names) == len(board.adc_raw) == len(board.adc_values) == len(board.adc_units)
    )
    assert BoardState.ADC_BATTERY_VOLTAGE in board.adc_names
    assert board.digital_inputs & BoardState.DI_UPRIGHT
    stamps = [c.clock.sec + c.clock.nanosec * 1e-9 for c in got["clock"]]
    assert stamps == sorted(stamps) and stamps[-1] > 0.0


def test_obeys_servo_commands_and_refuses_bad_ones(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = make_sim(ros_context, time_scale=4.0)
    probe = Node("probe", context=ros_context)
    states: list[ServoStates] = []
    diags: list[DiagnosticArray] = []
    probe.create_subscription(ServoStates, "servo/states", states.append, 10)
    probe.create_subscription(DiagnosticArray, "diagnostics", diags.append, 10)
    pub = probe.create_publisher(ServoCommands, "servo/commands", 10)
    executor.add_node(sim)
    executor.add_node(probe)
    assert spin_until(executor, lambda: bool(states), 10.0)
    good = ServoCommand(id=4, mode=ServoCommand.MODE_JOINT, goal=0.8, speed=2.0, torque_enable=True)
    bad = ServoCommand(id=4, mode=ServoCommand.MODE_JOINT, goal=math.nan, torque_enable=True)
    unknown = ServoCommand(id=42, mode=ServoCommand.MODE_JOINT, goal=0.0, torque_enable=True)
    pub.publish(ServoCommands(commands=[good]))

    def steering_at_goal() -> bool:
        pos = states[-1].servos[3].position if states else 0.0
        return abs(pos - 0.8) < 1e-6

    assert spin_until(executor, steering_at_goal, 10.0), states[-1].servos[3].position
    pub.publish(ServoCommands(commands=[bad, unknown]))

    def refusals_reported() -> bool:
        for array in diags:
            values = {kv.key: kv.value for kv in array.status[0].values}
            if values.get("refused_commands") == "2":
                return True
        return False

    assert spin_until(executor, refusals_reported, 10.0)
    assert abs(states[-1].servos[3].position - 0.8) < 1e-6  # the NaN goal changed nothing


def test_physics_rate_must_be_whole_multiple_of_control_rate(ros_context: Context) -> None:
    with pytest.raises(ConfigError, match="whole multiple"):
        make_sim(ros_context, physics_rate_hz=1000.0, servo_rate_hz=30.0)


def test_stops_after_duration(ros_context: Context, executor: SingleThreadedExecutor) -> None:
    sim = make_sim(ros_context, time_scale=10.0, duration_s=0.5)
    executor.add_node(sim)
    assert spin_until(executor, lambda: sim.finished, 10.0)
    assert sim.sim_time_s == pytest.approx(0.5, abs=1e-9)
