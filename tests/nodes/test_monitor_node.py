"""The monitor node reports live streams as OK, silent ones as STALE on a steady clock (so a
dead simulator's /clock cannot hide it), and implausible ones as such."""

from __future__ import annotations

import math

from _auth import signed
from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

from hopper_control.monitor import MonitorNode
from hopper_core import names
from hopper_core.robot import (
    ADC_CHANNELS,
    MODE_WHEEL,
    BoardReading,
    ServoReading,
    load_servo_table,
    quantise,
    sample,
)
from hopper_msgs.msg import BoardState, ServoStates
from hopper_ros import qos
from hopper_ros.convert import board_state, servo_state, time_msg
from hopper_sim.sim_node import SimNode

OK = DiagnosticStatus.OK[0]
STALE = DiagnosticStatus.STALE[0]
ERROR = DiagnosticStatus.ERROR[0]
TOPICS = (names.SERVO_STATES, names.BOARD_STATE)


def levels(array: DiagnosticArray) -> dict[str, int]:
    return {s.hardware_id: s.level[0] for s in array.status}


def watch(probe: Node) -> list[DiagnosticArray]:
    diags: list[DiagnosticArray] = []
    probe.create_subscription(
        DiagnosticArray,
        names.DIAGNOSTICS,
        lambda m: diags.append(m) if m.status and m.status[0].name.startswith("monitor") else None,
        10,
    )
    return diags


def servo_states(t_s: float, position: float | None = None) -> ServoStates:
    msg = ServoStates()
    msg.header.stamp = time_msg(t_s)
    for c in load_servo_table().servos:
        wheel = c.mode == MODE_WHEEL
        r = ServoReading(
            id=c.id,
            name=c.name,
            mode=c.mode,
            online=True,
            position=math.nan if wheel else 0.0,
            velocity=0.0,
            load=0.0,
            voltage=7.4,
            temperature=30.0,
        )
        if position is not None and not wheel:
            r.position = position
        msg.servos.append(servo_state(r, time_msg(t_s)))
    return msg


def board(t_s: float) -> BoardState:
    values = {c.name: 0.0 for c in ADC_CHANNELS} | {"battery_voltage": 7.6, "solar_voltage": 8.0}
    reading = BoardReading(adc=sample(ADC_CHANNELS, quantise(values)), link_up=True)
    return board_state(reading, time_msg(t_s))


def test_live_streams_ok_then_stale_when_the_sim_stops(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = SimNode(context=ros_context)
    monitor = MonitorNode(
        context=ros_context, parameter_overrides=[Parameter("diagnostics_period_s", value=0.2)]
    )
    probe = Node("probe", context=ros_context)
    diags = watch(probe)
    for n in (sim, monitor, probe):
        executor.add_node(n)
    ok = dict.fromkeys(TOPICS, OK)
    assert spin_until(executor, lambda: bool(diags) and levels(diags[-1]) == ok, 10.0)
    executor.remove_node(sim)
    sim.destroy_node()
    stale = dict.fromkeys(TOPICS, STALE)
    assert spin_until(executor, lambda: levels(diags[-1]) == stale, 30.0), levels(diags[-1])
    assert "STALE" in monitor.summary()


def test_stale_on_the_steady_clock_when_sim_time_dies(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """On use_sim_time, a simulator that dies takes /clock with it: the node clock stands still,
    and a monitor judging on it would report the dead streams OK for ever."""
    monitor = MonitorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("diagnostics_period_s", value=0.1),
            Parameter("stale_after_s", value=0.3),
            # A busy machine must not make the fake simulator look slow: rate is not on test.
            Parameter("servo_rate_hz", value=0.1),
            Parameter("board_rate_hz", value=0.1),
        ],
    )
    fake_sim = Node("fake_sim", context=ros_context)
    clock_pub = fake_sim.create_publisher(ClockMsg, names.CLOCK, qos.of(names.CLOCK))
    servo_pub = fake_sim.create_publisher(
        ServoStates, names.SERVO_STATES, qos.of(names.SERVO_STATES)
    )
    servo_pub = signed(servo_pub, names.SERVO_STATES)
    board_pub = fake_sim.create_publisher(BoardState, names.BOARD_STATE, qos.of(names.BOARD_STATE))
    board_pub = signed(board_pub, names.BOARD_STATE)
    probe = Node("probe", context=ros_context)
    diags = watch(probe)
    for n in (monitor, fake_sim, probe):
        executor.add_node(n)
    t = [100.0]

    def alive() -> bool:
        t[0] += 0.02
        clock_pub.publish(ClockMsg(clock=time_msg(t[0])))
        servo_pub.publish(servo_states(t[0]))
        board_pub.publish(board(t[0]))
        return bool(diags) and levels(diags[-1]) == dict.fromkeys(TOPICS, OK)

    assert spin_until(executor, alive, 20.0)
    last_clock_ns = round(t[0] * 1e9)
    # The simulator dies: no more /clock, no more samples. Nothing is published from here on.
    diags.clear()
    stale = dict.fromkeys(TOPICS, STALE)
    assert spin_until(executor, lambda: bool(diags) and levels(diags[-1]) == stale, 30.0), (
        levels(diags[-1]) if diags else "no diagnostics after /clock stopped"
    )
    # Sim time stood still meanwhile: the monitor's own clock never passed the last /clock.
    assert monitor.get_clock().now().nanoseconds <= last_clock_ns


def test_implausible_messages_are_counted_and_do_not_keep_a_stream_alive(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    monitor = MonitorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("diagnostics_period_s", value=0.1),
            Parameter("error_after_samples", value=3),
            Parameter("stale_after_s", value=60.0),
            Parameter("servo_rate_hz", value=0.1),
            Parameter("board_rate_hz", value=0.1),
        ],
    )
    hostile = Node("hostile", context=ros_context)
    servo_pub = hostile.create_publisher(
        ServoStates, names.SERVO_STATES, qos.of(names.SERVO_STATES)
    )
    servo_pub = signed(servo_pub, names.SERVO_STATES)
    board_pub = hostile.create_publisher(BoardState, names.BOARD_STATE, qos.of(names.BOARD_STATE))
    board_pub = signed(board_pub, names.BOARD_STATE)
    probe = Node("probe", context=ros_context)
    diags = watch(probe)
    for n in (monitor, hostile, probe):
        executor.add_node(n)
    streams = monitor._streams
    servo_pub.publish(servo_states(1.0))
    assert spin_until(executor, lambda: streams[names.SERVO_STATES].count == 1, 10.0)

    def flood() -> bool:
        servo_pub.publish(servo_states(1.0, position=1e308))
        empty = ServoStates()
        servo_pub.publish(empty)
        bad_board = board(1.0)
        bad_board.adc_values = bad_board.adc_values[:1]  # arrays of different lengths
        board_pub.publish(bad_board)
        if not diags:
            return False
        got = {s.hardware_id: s for s in diags[-1].status}
        return all(got[t].level[0] == ERROR for t in TOPICS)

    assert spin_until(executor, flood, 20.0)
    got = {s.hardware_id: s for s in diags[-1].status}
    assert "implausible messages in a row" in got[names.SERVO_STATES].message
    values = {kv.key: kv.value for kv in got[names.BOARD_STATE].values}
    assert int(values["dropped"]) >= 3 and "differ in length" in values["last_drop_reason"]
    assert streams[names.SERVO_STATES].count == 1  # garbage never counted as an arrival
    servo_pub.publish(servo_states(2.0))
    assert spin_until(executor, lambda: levels(diags[-1])[names.SERVO_STATES] == OK, 10.0), (
        diags[-1].status[0].message
    )
