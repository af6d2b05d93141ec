"""Each receiver refuses an unsigned and a wrongly signed message with UNAUTHORIZED and says which
check failed; nothing it asks is done (docs/authorisation.md, "Wiring plan" 3 and 5). The
parameter gate refuses an rclpy set and passes a signed ~/set_live_parameters."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from _auth import sign
from _ros_helpers import fast_servo_table, spin_until
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_control.board_link import BoardLinkNode
from hopper_control.cycle import CycleNode
from hopper_control.monitor import MonitorNode
from hopper_control.servo_driver import ServoDriverNode
from hopper_core import names
from hopper_core.auth.gate import UNSIGNED_SET
from hopper_core.eventlog import read_events
from hopper_msgs.action import Hop
from hopper_msgs.msg import (
    BoardState,
    EnergyBudget,
    ErrorCode,
    HopperState,
    ServoCommand,
    ServoCommands,
    ServoStates,
    TeleopCommand,
)
from hopper_msgs.srv import (
    Charge,
    ClearServoErrors,
    Hibernate,
    Release,
    SetBoardOutputs,
    SetLiveParameters,
    SetServoTorque,
)
from hopper_ros import qos
from hopper_ros.auth import live_parameters_interface
from hopper_ros.convert import time_msg
from hopper_sim.sim_node import SimNode

pytestmark = pytest.mark.ros


def call(executor: SingleThreadedExecutor, client: Any, request: Any, timeout: float = 10.0) -> Any:
    assert spin_until(executor, client.service_is_ready, 10.0)
    future = client.call_async(request)
    assert spin_until(executor, future.done, timeout)
    return future.result()


def tampered(msg: Any, interface: str, field: str, value: Any, key: str = "operator") -> Any:
    """Signed, then one field changed: the mac no longer matches."""
    sign(msg, interface, key=key)
    setattr(msg, field, value)
    return msg


def refused(response: Any, check: str) -> None:
    assert response.error_code == ErrorCode.UNAUTHORIZED, response.error_msg
    assert f"unauthorised ({check})" in response.error_msg, response.error_msg


# ----- the cycle ------------------------------------------------------------------------------
@pytest.fixture
def cycle_rig(ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path) -> Any:
    table = fast_servo_table(4.0)
    sim = SimNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("time_scale", value=5.0),
            Parameter("servo_table", value=table),
        ],
    )
    cycle = CycleNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("servo_table", value=table),
            Parameter("event_log", value=str(tmp_path / "events.jsonl")),
        ],
    )
    probe = Node("auth_probe", context=ros_context)
    states: list[HopperState] = []
    probe.create_subscription(HopperState, names.HOPPER_STATE, states.append, 50)
    for n in (sim, cycle, probe):
        executor.add_node(n)
    assert spin_until(
        executor, lambda: bool(states) and states[-1].phase == HopperState.PHASE_IDLE, 20.0
    ), "the cycle never reached IDLE on the simulator's signed streams"
    try:
        yield sim, cycle, probe, states
    finally:
        for n in (probe, cycle, sim):
            n.destroy_node()


def test_cycle_services_refuse_unsigned_and_wrongly_signed_requests(
    cycle_rig: Any, executor: SingleThreadedExecutor
) -> None:
    _sim, cycle, probe, _states = cycle_rig
    charge = probe.create_client(Charge, names.CYCLE_SERVICES["charge"])
    release = probe.create_client(Release, names.CYCLE_SERVICES["release"])
    interface = names.CYCLE_SERVICES["charge"]

    refused(call(executor, charge, Charge.Request(charge_level=0.5)), "malformed")
    bad = tampered(Charge.Request(charge_level=0.1), interface, "charge_level", 1.0)
    refused(call(executor, charge, bad), "bad mac")
    other_robot = sign(Charge.Request(charge_level=0.5), interface, namespace="/hopper9")
    refused(call(executor, charge, other_robot), "bad mac")
    watcher = sign(Charge.Request(charge_level=0.5), interface, key="observer")
    refused(call(executor, charge, watcher), "role")
    stream_key = sign(Charge.Request(charge_level=0.5), interface, key="node")
    refused(call(executor, charge, stream_key), "role")
    refused(call(executor, release, Release.Request()), "malformed")
    # a signed request replayed: the counter is not above the last accepted
    good = sign(Charge.Request(charge_level=0.5), interface)
    spin_until(executor, lambda: False, 0.1)
    assert call(executor, charge, good, 60.0).error_code != ErrorCode.UNAUTHORIZED
    refused(call(executor, charge, good), "replay")

    counts = cycle._auth.guard.refused
    assert counts[f"{interface}: malformed"] == 1 and counts[f"{interface}: bad mac"] == 2
    assert counts[f"{interface}: role"] == 2 and counts[f"{interface}: replay"] == 1
    # each refusal in the event log, with its code, its words, the interface and the check
    assert spin_until(executor, lambda: cycle._events.queued == 0, 10.0)
    refusals = [
        e for e in read_events(cycle_rig_log(cycle)) if e["kind"] == "refusal" and "check" in e
    ]
    assert [(e["interface"], e["check"]) for e in refusals][:2] == [
        (interface, "malformed"),
        (interface, "bad mac"),
    ]
    assert all(e["code"] == ErrorCode.UNAUTHORIZED for e in refusals)
    assert len(refusals) == 7


def test_cycle_refuses_an_unsigned_hop_goal_before_the_supervisor(
    cycle_rig: Any, executor: SingleThreadedExecutor
) -> None:
    _sim, cycle, probe, states = cycle_rig
    client = ActionClient(probe, Hop, names.HOP_ACTION)
    assert spin_until(executor, client.server_is_ready, 10.0)
    for goal in (
        Hop.Goal(heading=0.0, charge_level=1.0),
        tampered(Hop.Goal(heading=0.0, charge_level=0.2), names.HOP_ACTION, "charge_level", 1.0),
    ):
        sent = client.send_goal_async(goal)
        assert spin_until(executor, sent.done, 10.0)
        result = sent.result().get_result_async()
        assert spin_until(executor, result.done, 10.0)
        r = result.result().result
        assert r.error_code == ErrorCode.UNAUTHORIZED, r.error_msg
        assert r.hop_number == 0 and not r.spring_held
    assert "bad mac" in r.error_msg
    n = len(states)
    assert spin_until(executor, lambda: len(states) > n + 5, 10.0)
    assert states[-1].phase == HopperState.PHASE_IDLE and states[-1].hop_count == 0
    assert cycle.supervisor.ctl.charge_level == 0.0


def test_cycle_drops_unsigned_teleop_and_a_strangers_streams(
    cycle_rig: Any, executor: SingleThreadedExecutor
) -> None:
    _sim, cycle, probe, states = cycle_rig
    teleop = probe.create_publisher(TeleopCommand, names.TELEOP, qos.of(names.TELEOP))
    board = probe.create_publisher(BoardState, names.BOARD_STATE, qos.of(names.BOARD_STATE))
    servos = probe.create_publisher(ServoStates, names.SERVO_STATES, qos.of(names.SERVO_STATES))
    guard = cycle._auth.guard
    sent = [0]

    def flood() -> bool:
        """One of each (best effort streams drop some on a busy machine): True once the cycle
        has refused ten of each."""
        sent[0] += 1
        cmd = TeleopCommand(
            sequence=sent[0], action=TeleopCommand.ACTION_CHARGE, charge_level=1.0, deadman=True
        )
        cmd.header.stamp = probe.get_clock().now().to_msg()
        teleop.publish(cmd)
        board.publish(BoardState(link_up=False))  # would latch FAULT "board link down"
        servos.publish(ServoStates())
        spin_until(executor, lambda: False, 0.02)
        return all(
            guard.refused[f"{topic}: malformed"] >= 10
            for topic in (names.TELEOP, names.BOARD_STATE, names.SERVO_STATES)
        )

    assert spin_until(executor, flood, 30.0), dict(guard.refused)
    n = len(states)
    assert spin_until(executor, lambda: len(states) > n + 5, 10.0)
    last = states[-1]
    assert last.phase == HopperState.PHASE_IDLE, (last.phase, last.fault_text)
    assert last.fault_code == 0 and cycle.supervisor.ctl.charge_level == 0.0


# ----- the hardware nodes and the simulator -----------------------------------------------------
def cycle_rig_log(cycle: CycleNode) -> Path:
    return Path(str(cycle.get_parameter("event_log").value))


def _no_device_params() -> list[Parameter]:
    # no port: the node never connects; the refusal comes before anything reaches the worker
    return [Parameter("autostart", value=False)]


def test_servo_driver_refuses_unsigned_services_and_commands(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    node = ServoDriverNode(context=ros_context, parameter_overrides=_no_device_params())
    probe = Node("auth_probe", context=ros_context)
    for n in (node, probe):
        executor.add_node(n)
    try:
        node.trigger_configure()
        torque = probe.create_client(SetServoTorque, names.SERVO_SET_TORQUE)
        clear = probe.create_client(ClearServoErrors, names.SERVO_CLEAR_ERRORS)
        refused(call(executor, torque, SetServoTorque.Request(enable=True)), "malformed")
        bad = tampered(SetServoTorque.Request(enable=False), names.SERVO_SET_TORQUE, "enable", True)
        refused(call(executor, torque, bad), "bad mac")
        refused(call(executor, clear, ClearServoErrors.Request()), "malformed")
        watcher = sign(ClearServoErrors.Request(), names.SERVO_CLEAR_ERRORS, key="observer")
        refused(call(executor, clear, watcher), "role")
        # signed by an operator: past the check (the node is not active: HARDWARE_FAULT)
        ok = call(executor, torque, sign(SetServoTorque.Request(), names.SERVO_SET_TORQUE))
        assert ok.error_code == ErrorCode.HARDWARE_FAULT, ok.error_msg

        commands = probe.create_publisher(
            ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS)
        )
        assert spin_until(executor, lambda: commands.get_subscription_count() > 0, 10.0)
        screw = ServoCommand(id=1, mode=ServoCommand.MODE_WHEEL, goal=3.0, torque_enable=True)
        commands.publish(ServoCommands(commands=[screw]))
        operator = sign(ServoCommands(commands=[screw]), names.SERVO_COMMANDS)  # not a node key
        commands.publish(operator)
        assert spin_until(executor, lambda: "role" in node.last_refusal, 10.0), node.last_refusal
        assert node.auth.guard.refused[f"{names.SERVO_COMMANDS}: malformed"] == 1
    finally:
        node.release()
        for n in (probe, node):
            n.destroy_node()


def test_board_link_refuses_unsigned_outputs_and_hibernate(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    node = BoardLinkNode(context=ros_context, parameter_overrides=_no_device_params())
    probe = Node("auth_probe", context=ros_context)
    for n in (node, probe):
        executor.add_node(n)
    try:
        node.trigger_configure()
        outputs = probe.create_client(SetBoardOutputs, names.BOARD_SET_OUTPUTS)
        hibernate = probe.create_client(Hibernate, names.BOARD_HIBERNATE)
        refused(call(executor, outputs, SetBoardOutputs.Request(mask=1, values=1)), "malformed")
        bad = tampered(SetBoardOutputs.Request(mask=1), names.BOARD_SET_OUTPUTS, "values", 1)
        refused(call(executor, outputs, bad), "bad mac")
        refused(call(executor, hibernate, Hibernate.Request()), "malformed")
        ok = call(executor, outputs, sign(SetBoardOutputs.Request(), names.BOARD_SET_OUTPUTS))
        assert ok.error_code == ErrorCode.HARDWARE_FAULT, ok.error_msg  # past the check
    finally:
        node.release()
        for n in (probe, node):
            n.destroy_node()


def test_sim_drops_unsigned_servo_commands(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=5.0)])
    probe = Node("auth_probe", context=ros_context)
    for n in (sim, probe):
        executor.add_node(n)
    try:
        commands = probe.create_publisher(
            ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS)
        )
        assert spin_until(executor, lambda: commands.get_subscription_count() > 0, 10.0)
        screw = ServoCommand(id=1, mode=ServoCommand.MODE_WHEEL, goal=3.0, torque_enable=True)
        commands.publish(ServoCommands(commands=[screw]))
        commands.publish(
            tampered(ServoCommands(commands=[]), names.SERVO_COMMANDS, "commands", [screw], "node")
        )
        guard = sim._auth.guard
        assert spin_until(
            executor,
            lambda: (
                guard.refused[f"{names.SERVO_COMMANDS}: malformed"] == 1
                and guard.refused[f"{names.SERVO_COMMANDS}: bad mac"] == 1
            ),
            10.0,
        ), dict(guard.refused)
        seen: list[ServoStates] = []
        probe.create_subscription(ServoStates, names.SERVO_STATES, seen.append, 10)
        assert spin_until(executor, lambda: len(seen) > 10, 10.0)
        screw_speed = [s.velocity for s in seen[-1].servos if s.id == 1]
        assert screw_speed and abs(screw_speed[0]) < 1e-6, screw_speed  # the screw never ran
    finally:
        for n in (probe, sim):
            n.destroy_node()


def test_sim_refuses_an_unsigned_hibernate_and_a_strangers_budget(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """The sim stands in for the board link's board/hibernate (operator or node) and leaps on
    the power monitor's budget (node): unsigned, neither cuts the power nor moves the clock."""
    sim = SimNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("time_scale", value=10.0),
            Parameter("leap_step_s", value=600.0),
            Parameter("leap_min_s", value=60.0),
        ],
    )
    probe = Node("auth_probe", context=ros_context)
    for n in (sim, probe):
        executor.add_node(n)
    try:
        hibernate = probe.create_client(Hibernate, names.BOARD_HIBERNATE)
        refused(call(executor, hibernate, Hibernate.Request(shutdown_s=1.0)), "malformed")
        bad = tampered(Hibernate.Request(), names.BOARD_HIBERNATE, "shutdown_s", 1.0)
        refused(call(executor, hibernate, bad), "bad mac")
        budget = probe.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET))
        assert spin_until(executor, lambda: budget.get_subscription_count() > 0, 10.0)
        now = sim.sim_time_s
        wait = EnergyBudget(hop_allowed=False, time_to_next_hop=3000.0, reason="stranger")
        wait.header.stamp = time_msg(now)
        budget.publish(wait)
        guard = sim._auth.guard
        assert spin_until(
            executor, lambda: guard.refused[f"{names.BUDGET}: malformed"] >= 1, 10.0
        ), dict(guard.refused)
        spin_until(executor, lambda: False, 0.5)
        assert sim.sim.pacer.leaps == 0 and not sim.sim.sleep.cut
        # Signed by a node, the same budget leaps: the check, not the wiring, held it.
        budget.publish(sign(wait, names.BUDGET, key="node"))
        assert spin_until(executor, lambda: sim.sim.pacer.leaps >= 1, 20.0)
    finally:
        for n in (probe, sim):
            n.destroy_node()


# ----- the parameter gate -----------------------------------------------------------------------
def test_parameter_sets_need_the_signed_service(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    node = MonitorNode(context=ros_context)
    probe = Node("auth_probe", context=ros_context)
    for n in (node, probe):
        executor.add_node(n)
    try:
        (result,) = node.set_parameters([Parameter("use_sim_time", value=True)])
        assert not result.successful and result.reason == UNSIGNED_SET
        assert node.get_parameter("use_sim_time").value is False
        live = probe.create_client(SetLiveParameters, f"monitor/{names.SET_LIVE_PARAMETERS}")
        value = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
        request = SetLiveParameters.Request(
            parameters=[ParameterMsg(name="use_sim_time", value=value)]
        )
        refused(call(executor, live, request), "malformed")
        assert node.get_parameter("use_sim_time").value is False
        other_node = sign(
            SetLiveParameters.Request(parameters=[ParameterMsg(name="use_sim_time", value=value)]),
            live_parameters_interface("cycle"),
        )
        refused(call(executor, live, other_node), "bad mac")
        signed = sign(
            SetLiveParameters.Request(parameters=[ParameterMsg(name="use_sim_time", value=value)]),
            live_parameters_interface("monitor"),
        )
        answer = call(executor, live, signed)
        assert answer.error_code == ErrorCode.NONE and answer.result.successful, answer.error_msg
        assert node.get_parameter("use_sim_time").value is True
        # a read-only parameter: past the gate, refused by the node itself
        rate = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=3.0)
        read_only = sign(
            SetLiveParameters.Request(parameters=[ParameterMsg(name="servo_rate_hz", value=rate)]),
            live_parameters_interface("monitor"),
        )
        answer = call(executor, live, read_only)
        assert answer.error_code == ErrorCode.INVALID_ARGUMENT and not answer.result.successful
        # and the approval was spent: an rclpy set of the same value is refused again
        (again,) = node.set_parameters([Parameter("use_sim_time", value=False)])
        assert not again.successful and again.reason == UNSIGNED_SET
    finally:
        for n in (probe, node):
            n.destroy_node()
