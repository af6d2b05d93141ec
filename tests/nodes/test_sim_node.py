"""The simulation node in-process: it publishes what the hardware would and obeys commands."""

from __future__ import annotations

import itertools
import math
import threading
from typing import Any

import pytest
from _auth import sign
from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hopper_core import names
from hopper_core.dynamics import HopResult, simulate_hop
from hopper_core.errors import ConfigError
from hopper_core.params import HopperParams
from hopper_msgs.msg import (
    BoardState,
    HopperState,
    ServoCommand,
    ServoCommands,
    ServoStates,
    TakeoffReport,
)
from hopper_ros import qos
from hopper_sim.sim_node import Predict, SimNode


def make_sim(ctx: Context, predict: Predict | None = None, **params: Any) -> SimNode:
    return SimNode(
        context=ctx,
        predict=predict,
        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
    )


def _stamp(c: Clock) -> float:
    return c.clock.sec + c.clock.nanosec * 1e-9


def test_publishes_servo_board_clock_and_diagnostics(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = make_sim(ros_context, time_scale=4.0)
    probe = Node("probe", context=ros_context)
    got: dict[str, list[Any]] = {"servo": [], "board": [], "clock": [], "diag": []}
    probe.create_subscription(
        ServoStates, names.SERVO_STATES, got["servo"].append, qos.of(names.SERVO_STATES)
    )
    probe.create_subscription(
        BoardState, names.BOARD_STATE, got["board"].append, qos.of(names.BOARD_STATE)
    )
    probe.create_subscription(Clock, names.CLOCK, got["clock"].append, qos.of(names.CLOCK))
    probe.create_subscription(
        DiagnosticArray, names.DIAGNOSTICS, got["diag"].append, qos.of(names.DIAGNOSTICS)
    )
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
    probe.create_subscription(
        ServoStates, names.SERVO_STATES, states.append, qos.of(names.SERVO_STATES)
    )
    probe.create_subscription(
        DiagnosticArray, names.DIAGNOSTICS, diags.append, qos.of(names.DIAGNOSTICS)
    )
    pub = probe.create_publisher(ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS))
    executor.add_node(sim)
    executor.add_node(probe)
    assert spin_until(executor, lambda: bool(states), 10.0)
    good = ServoCommand(
        id=4,
        mode=ServoCommand.MODE_JOINT,
        goal=0.8,
        speed=2.0,
        torque_limit=math.nan,
        torque_enable=True,
    )
    bad = ServoCommand(id=4, mode=ServoCommand.MODE_JOINT, goal=math.nan, torque_enable=True)
    unknown = ServoCommand(id=42, mode=ServoCommand.MODE_JOINT, goal=0.0, torque_enable=True)
    pub.publish(sign(ServoCommands(commands=[good]), names.SERVO_COMMANDS, key="node"))

    def steering_at_goal() -> bool:
        pos = states[-1].servos[3].position if states else 0.0
        return abs(pos - 0.8) < 1e-6

    assert spin_until(executor, steering_at_goal, 10.0), states[-1].servos[3].position
    pub.publish(sign(ServoCommands(commands=[bad, unknown]), names.SERVO_COMMANDS, key="node"))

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


def test_sim_time_waits_for_the_takeoff_and_the_executor_does_not(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    gate = threading.Event()
    asked: list[tuple[float, float, float, float]] = []

    def held_predict(h: HopperParams, c: float, g: float, ms: float, md: float) -> HopResult:
        asked.append((c, g, ms, md))
        assert gate.wait(30.0), "the test never let the takeoff finish"
        return simulate_hop(h, charge=c, gravity=g, mu_s=ms, mu_d=md)

    sim = make_sim(ros_context, held_predict, time_scale=10.0)
    probe = Node("probe", context=ros_context)
    clocks: list[Clock] = []
    takeoffs: list[TakeoffReport] = []
    ticks: list[int] = []
    boards: list[BoardState] = []
    probe.create_subscription(Clock, names.CLOCK, clocks.append, 100)
    probe.create_subscription(TakeoffReport, names.TAKEOFF, takeoffs.append, qos.of(names.TAKEOFF))
    probe.create_subscription(BoardState, names.BOARD_STATE, boards.append, 100)
    probe.create_timer(0.01, lambda: ticks.append(1))  # wall time: the executor's heartbeat
    pub = probe.create_publisher(ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS))
    executor.add_node(sim)
    executor.add_node(probe)
    assert spin_until(executor, lambda: len(clocks) >= 3, 10.0)
    # Armed at 0.7, then the pawl tripped over the topic, as the cycle would.
    world = sim.world
    world.pawl_engaged, world.crouched, world.nut = True, False, 0.7
    trip = ServoCommand(
        id=2, mode=ServoCommand.MODE_JOINT, goal=0.8, torque_limit=math.nan, torque_enable=True
    )
    pub.publish(sign(ServoCommands(commands=[trip]), names.SERVO_COMMANDS, key="node"))
    assert spin_until(executor, lambda: sim.sim.jump_pending, 10.0)
    request = world.pending_jump
    assert request is not None
    # While the takeoff is computed: wall-time callbacks keep running, sim time stands still.
    n = len(ticks)
    assert spin_until(executor, lambda: len(ticks) >= n + 5, 10.0)
    seen = len(clocks)  # /clock already on its way when the world stopped is let in
    n = len(ticks)
    assert spin_until(executor, lambda: len(ticks) >= n + 10, 10.0)
    assert sim.sim.jump_pending and sim.sim_time_s == request.release_time_s
    # /clock only repeats the held instant (a node restarted now learns the time; none fires).
    held_clock = {_stamp(c) for c in clocks[seen:]}
    assert held_clock <= {_stamp(clocks[seen - 1])}, held_clock
    assert max(_stamp(c) for c in clocks) <= request.release_time_s + 1e-9
    assert not takeoffs
    # The world is paused, its sensors still answer: the last frame's board/state again, at the
    # held instant, so a supervisor on a steady clock sees a live robot (a dead sim sends none).
    n, beats = len(boards), sim.sim.pacer.heartbeats
    assert spin_until(
        executor, lambda: sim.sim.pacer.heartbeats >= beats + 2 and len(boards) >= n + 2, 10.0
    )
    held = boards[n:]
    assert {(b.header.stamp.sec, b.header.stamp.nanosec) for b in held} == {
        (boards[n - 1].header.stamp.sec, boards[n - 1].header.stamp.nanosec)
    }
    assert sim.sim.jump_pending
    assert {_stamp(c) for c in clocks[seen:]} <= {_stamp(clocks[seen - 1])}
    # The takeoff is in: time goes on from the release, in frames, without a jump.
    gate.set()
    assert spin_until(
        executor, lambda: bool(takeoffs) and _stamp(clocks[-1]) > request.release_time_s + 0.5, 10.0
    )
    assert not sim.sim.jump_pending and world.jump_count == 1
    stamps = [_stamp(c) for c in clocks]
    frame_s = sim.sim.pacer.frame_s
    # Never back, never more than a frame at once (a repeat is a held instant sent again).
    assert all(0.0 <= b - a <= frame_s + 1e-9 for a, b in itertools.pairwise(stamps))
    assert asked == [(0.7, 9.81, 1.1, 0.7)]
    direct = simulate_hop(world.hopper, charge=0.7)
    record = world.jumps[-1]
    assert record.release_time_s == request.release_time_s
    assert record.result.report() == direct.report()
    (report,) = takeoffs
    assert report.source == TakeoffReport.SOURCE_SIMULATED
    assert report.takeoff_speed == direct.takeoff_speed_mps


def make_paced_sim(ctx: Context) -> SimNode:
    """20x, frames of 0.2 s, paced by hopper/state with a lead of one frame."""
    return make_sim(
        ctx, time_scale=20.0, pace_topic=names.HOPPER_STATE, pace_lead_s=0.2, pace_timeout_s=600.0
    )


def test_the_paced_stamp_itself_lets_the_held_frame_go(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """Once the clock stands waiting for the paced node, the stamp it waits for releases the
    next frame at once, not the sim's next timer tick (at 50x a tick is half a second of robot
    time). With the timer stopped, only the stamps can move the clock here."""
    sim = make_paced_sim(ros_context)
    probe = Node("probe", context=ros_context)
    pub = probe.create_publisher(HopperState, names.HOPPER_STATE, qos.of(names.HOPPER_STATE))
    executor.add_node(sim)
    executor.add_node(probe)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 10.0)

    def stamp(t: float) -> None:
        state = HopperState()
        state.header.stamp.sec = int(t)
        state.header.stamp.nanosec = round((t - int(t)) * 1e9)
        pub.publish(state)

    lead = 0.2
    assert sim.sim.pacer.frame_s == pytest.approx(lead)
    stamp(0.0)
    # The clock runs one lead past the stamp, then stands waiting for the paced node.
    assert spin_until(executor, lambda: sim.sim_time_s > lead + 1e-9, 10.0)
    sim.frame_timer.cancel()
    held = sim.sim_time_s
    assert held == pytest.approx(2 * lead)
    for _ in range(5):
        # A stamp that leaves the clock exactly one lead ahead: one frame, then it waits again.
        stamp(held - lead + 1e-6)
        assert spin_until(executor, lambda h=held: sim.sim_time_s > h + 1e-9, 10.0)
        assert sim.sim_time_s == pytest.approx(held + sim.sim.pacer.frame_s)
        held = sim.sim_time_s
    assert spin_until(executor, lambda: False, 0.3) is False  # nothing else moves it
    assert sim.sim_time_s == held


def test_the_takeoff_is_computed_ahead_while_armed_and_used_at_the_release(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    asked: list[float] = []

    def counting_predict(h: HopperParams, c: float, g: float, ms: float, md: float) -> HopResult:
        asked.append(c)
        return simulate_hop(h, charge=c, gravity=g, mu_s=ms, mu_d=md)

    sim = make_sim(ros_context, counting_predict, time_scale=10.0)
    probe = Node("probe", context=ros_context)
    pub = probe.create_publisher(ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS))
    executor.add_node(sim)
    executor.add_node(probe)
    world = sim.world
    world.pawl_engaged, world.crouched, world.nut = True, False, 0.5
    assert spin_until(executor, lambda: asked == [0.5], 10.0)
    world.nut = 0.7  # charged further: the takeoff ahead follows the charge
    assert spin_until(executor, lambda: asked == [0.5, 0.7], 10.0)
    trip = ServoCommand(
        id=2, mode=ServoCommand.MODE_JOINT, goal=0.8, torque_limit=math.nan, torque_enable=True
    )
    pub.publish(sign(ServoCommands(commands=[trip]), names.SERVO_COMMANDS, key="node"))
    assert spin_until(executor, lambda: world.jump_count == 1, 20.0)
    assert asked == [0.5, 0.7]  # the release took the result computed ahead
    assert sim.sim.ahead.hits == 1
    assert world.jumps[-1].result.report() == simulate_hop(world.hopper, charge=0.7).report()
