"""servo_driver lifecycle node against the emulated bus on a real pseudo-terminal."""

from __future__ import annotations

import math
import random
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from _auth import sign
from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_control.servo_driver import ServoDriverNode, ServoDriverNodeConfig
from hopper_core import names
from hopper_core.cli.realtime import SystemClock
from hopper_core.config import param_fields
from hopper_core.devices.pty_server import PtyServer
from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.drivers.servo_config import BusSettings
from hopper_msgs.msg import ErrorCode, ServoCommand, ServoCommands, ServoStates
from hopper_msgs.srv import ClearServoErrors, SetServoTorque
from hopper_ros import qos

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "hopper_bringup" / "config"


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[PtyServer]:
    clock = SystemClock()
    bus = ServoBusEmulator([1, 2, 3, 4], random.Random(3), start_time=clock.monotonic())
    server = PtyServer(bus, clock, link=str(tmp_path / "servo-bus"))
    server.start()
    try:
        yield server
    finally:
        server.close()


class Probe:
    def __init__(self, node: Node) -> None:
        self.states: list[tuple[float, ServoStates]] = []
        self.diags: list[tuple[float, DiagnosticArray]] = []
        node.create_subscription(
            ServoStates, names.SERVO_STATES, lambda m: self.states.append((time.monotonic(), m)), 10
        )
        node.create_subscription(
            DiagnosticArray,
            names.DIAGNOSTICS,
            lambda m: self.diags.append((time.monotonic(), m)),
            10,
        )
        self.commands = node.create_publisher(
            ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS)
        )

    def latest(self) -> ServoStates | None:
        return self.states[-1][1] if self.states else None

    def all_online(self) -> bool:
        m = self.latest()
        return m is not None and len(m.servos) == 4 and all(s.online for s in m.servos)

    def bus_level(self) -> int | None:
        for _, arr in reversed(self.diags):
            for st in arr.status:
                if st.name.endswith(": bus"):
                    return st.level[0] if isinstance(st.level, bytes) else int(st.level)
        return None


@pytest.fixture
def rig(
    ros_context: Any, executor: Any, emulator: PtyServer
) -> Iterator[tuple[ServoDriverNode, Probe, Any]]:
    node = ServoDriverNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("port", value=emulator.path),
            Parameter("servo_table", value=""),
        ],
    )
    probe_node = Node("servo_probe", context=ros_context)
    probe = Probe(probe_node)
    executor.add_node(node)
    executor.add_node(probe_node)
    try:
        assert spin_until(executor, probe.all_online, 5.0), (
            "servo/states never showed 4 online servos"
        )
        yield node, probe, executor
    finally:
        node.release()
        node.destroy_node()
        probe_node.destroy_node()


def test_states_published_sorted_and_calibrated(rig: Any) -> None:
    _node, probe, executor = rig
    n0 = len(probe.states)
    assert spin_until(executor, lambda: len(probe.states) >= n0 + 5, 30.0)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in probe.states[n0:]]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)  # one message per poll
    m = probe.latest()
    assert [s.id for s in m.servos] == [1, 2, 3, 4]
    assert [s.name for s in m.servos] == ["screw", "pawl", "righting", "steering"]
    assert math.isnan(m.servos[0].position)  # screw: wheel mode
    assert m.servos[1].position == pytest.approx(0.0, abs=0.01)
    assert spin_until(
        executor, lambda: all(math.isfinite(s.voltage) for s in probe.latest().servos), 3.0
    )
    assert m.header.frame_id == "servo_bus"


def steering_goal(goal_rad: float) -> ServoCommands:
    """One joint-mode command to the steering servo (id 4)."""
    msg = ServoCommands()
    msg.commands = [
        ServoCommand(
            id=4,
            mode=ServoCommand.MODE_JOINT,
            goal=goal_rad,
            speed=0.0,
            torque_limit=math.nan,
            torque_enable=True,
        )
    ]
    return sign(msg, names.SERVO_COMMANDS, key="node")


def poll_rate(probe: Probe) -> str | None:
    """The bus diagnostics' poll_rate ("full" or "rest") of the latest report."""
    for _, arr in reversed(probe.diags):
        for st in arr.status:
            if st.name.endswith(": bus"):
                return next((kv.value for kv in st.values if kv.key == "poll_rate"), None)
    return None


def test_polls_slowly_at_rest_and_at_full_rate_after_a_command(rig: Any) -> None:
    """Every servo still and no command for rest_after_s: the rest rate (the polls and
    servo/states of the resting robot); a command brings the full rate back at once."""
    node, probe, executor = rig
    assert spin_until(executor, lambda: poll_rate(probe) == "rest", 30.0), poll_rate(probe)
    assert node._pacer.resting
    probe.commands.publish(steering_goal(0.3))
    assert spin_until(executor, lambda: not node._pacer.resting, 10.0)
    assert spin_until(executor, lambda: poll_rate(probe) == "full", 10.0)
    assert spin_until(executor, lambda: poll_rate(probe) == "rest", 30.0)  # still again


def test_command_moves_the_servo_and_bad_commands_are_refused(rig: Any) -> None:
    node, probe, executor = rig
    probe.commands.publish(steering_goal(0.5))
    assert spin_until(executor, lambda: abs(probe.latest().servos[3].position - 0.5) < 0.02, 3.0)
    for bad, reason in [
        (ServoCommand(id=9, goal=0.0, torque_limit=math.nan, torque_enable=True), "not configured"),
        (ServoCommand(id=4, goal=3.0, torque_limit=math.nan, torque_enable=True), "outside"),
        (ServoCommand(id=4, goal=math.nan, torque_limit=math.nan, torque_enable=True), "finite"),
    ]:
        probe.commands.publish(
            sign(ServoCommands(commands=[bad]), names.SERVO_COMMANDS, key="node")
        )
        assert spin_until(executor, lambda r=reason: r in node.last_refusal, 2.0), node.last_refusal
    assert node.driver is not None and node.driver.counters.commands_refused == 3
    spin_until(executor, lambda: False, 0.3)
    assert abs(probe.latest().servos[3].position - 0.5) < 0.02


def test_unplug_goes_error_and_stale_within_half_a_second_replug_resumes_within_2s(
    rig: Any, emulator: PtyServer
) -> None:
    node, probe, executor = rig
    spin_until(executor, lambda: probe.bus_level() is not None, 2.0)
    emulator.disconnect()
    t0 = time.monotonic()
    ok = spin_until(
        executor,
        lambda: probe.bus_level() == 2 and not any(s.online for s in probe.latest().servos),
        0.5,
    )
    assert ok, f"after {time.monotonic() - t0:.2f} s: level {probe.bus_level()}"
    assert all(math.isnan(s.position) for s in probe.latest().servos)
    spin_until(executor, lambda: False, 0.7)  # stay unplugged a while (backoff grows)
    emulator.reconnect()
    t1 = time.monotonic()
    assert spin_until(executor, probe.all_online, 2.0), "not back within 2 s of the replug"
    assert spin_until(executor, lambda: probe.bus_level() == 0, 2.0 - (time.monotonic() - t1) + 1.0)
    assert node.driver is not None and node.driver.counters.reconnects >= 1


def test_services(rig: Any, ros_context: Any) -> None:
    _node, probe, executor = rig
    client_node = Node("servo_client", context=ros_context)
    executor.add_node(client_node)
    try:
        torque = client_node.create_client(SetServoTorque, names.SERVO_SET_TORQUE)
        clear = client_node.create_client(ClearServoErrors, names.SERVO_CLEAR_ERRORS)
        assert spin_until(
            executor, lambda: torque.service_is_ready() and clear.service_is_ready(), 3.0
        )
        fut = torque.call_async(
            sign(SetServoTorque.Request(ids=[2, 3], enable=True), torque.srv_name)
        )
        assert spin_until(executor, fut.done, 3.0)
        assert fut.result().error_code == ErrorCode.NONE
        assert spin_until(executor, lambda: probe.latest().servos[1].torque_enabled, 1.0)
        fut = torque.call_async(
            sign(SetServoTorque.Request(ids=[42], enable=True), torque.srv_name)
        )
        assert spin_until(executor, fut.done, 3.0)
        assert (
            fut.result().error_code == ErrorCode.INVALID_ARGUMENT and "42" in fut.result().error_msg
        )
        fut = clear.call_async(sign(ClearServoErrors.Request(ids=[]), clear.srv_name))
        assert spin_until(executor, fut.done, 3.0)
        assert fut.result().error_code == ErrorCode.NONE
    finally:
        client_node.destroy_node()


def test_lifecycle_cycle_releases_and_reopens_the_port(rig: Any) -> None:
    node, probe, executor = rig
    node.trigger_deactivate()
    node.trigger_cleanup()
    assert node.driver is None
    node.trigger_configure()
    node.trigger_activate()
    n = len(probe.states)
    assert spin_until(executor, lambda: len(probe.states) > n + 5 and probe.all_online(), 3.0)


def test_yaml_keys_are_declared_parameters() -> None:
    doc = yaml.safe_load((CONFIG / "servo_driver.yaml").read_text())
    assert list(doc) == ["/**/servo_driver"]
    params = doc["/**/servo_driver"]["ros__parameters"]
    # Every parameter once: the node's own config and the bus settings' fields, no overlap.
    declared = {pf.name: pf.default for pf in param_fields(ServoDriverNodeConfig)}
    bus = {pf.name: pf.default for pf in param_fields(BusSettings)}
    assert not set(declared) & set(bus)
    declared.update(bus)
    assert set(params) == set(declared)
    for key, value in params.items():
        assert type(value) is type(declared[key]), key


# ----- hardware worker thread (STYLE 11) ------------------------------------------------------
def _command(goal: float) -> ServoCommands:
    msg = ServoCommands(
        commands=[
            ServoCommand(
                id=4,
                mode=ServoCommand.MODE_JOINT,
                goal=goal,
                torque_limit=math.nan,
                torque_enable=True,
            )
        ]
    )
    return sign(msg, names.SERVO_COMMANDS, key="node")


def test_callbacks_return_promptly_while_the_bus_is_slow(
    emulator: PtyServer, ros_context: Any, executor: Any
) -> None:
    """No callback waits for the bus: with the bus thread stuck, a command callback returns, the
    node's other services answer, and a service on the bus ends with TIMEOUT after its
    service_timeout_s (read-only while running: this test's node is built with a short one)."""
    from rcl_interfaces.srv import ListParameters

    node = ServoDriverNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("port", value=emulator.path),
            Parameter("servo_table", value=""),
            Parameter("service_timeout_s", value=0.3),
        ],
    )
    client_node = Node("servo_slow_client", context=ros_context)
    executor.add_node(node)
    executor.add_node(client_node)
    stuck = threading.Event()
    try:
        refused = node.set_parameters([Parameter("service_timeout_s", value=5.0)])
        assert not refused[0].successful and refused[0].reason  # never silently accepted
        torque = client_node.create_client(SetServoTorque, names.SERVO_SET_TORQUE)
        get_state = client_node.create_client(ListParameters, "servo_driver/list_parameters")
        assert spin_until(
            executor, lambda: torque.service_is_ready() and get_state.service_is_ready(), 10.0
        )
        assert spin_until(executor, lambda: node.worker is not None, 10.0)
        assert node.worker is not None
        node.worker.submit(lambda: stuck.wait(30.0))  # the bus thread is stuck until we say
        caller = threading.Thread(target=node._on_commands, args=(_command(0.3),))
        caller.start()
        caller.join(timeout=10.0)  # a bound, not a timing: it returns at once or never
        assert not caller.is_alive(), "servo/commands callback waited for the bus"
        slow = torque.call_async(
            sign(SetServoTorque.Request(ids=[2], enable=True), torque.srv_name)
        )
        spin_until(executor, lambda: False, 0.05)
        quick = get_state.call_async(ListParameters.Request())
        # one executor thread: the pending service must not hold up the node's other callbacks
        assert spin_until(executor, quick.done, 10.0), "list_parameters waited for the bus"
        assert spin_until(executor, slow.done, 20.0)
        assert not stuck.is_set()  # the bus never answered: the service gave up by itself
        assert slow.result().error_code == ErrorCode.TIMEOUT, slow.result().error_msg
    finally:
        stuck.set()
        node.release()
        node.destroy_node()
        client_node.destroy_node()


def test_lifecycle_cycle_joins_the_thread_and_reconnects(rig: Any, emulator: PtyServer) -> None:
    import threading

    node, probe, executor = rig
    first = node.worker
    assert first is not None and first.alive
    node.trigger_deactivate()
    node.trigger_cleanup()
    assert node.worker is None and not first.alive
    assert not [t for t in threading.enumerate() if t.name == "servo_driver-bus"]
    with emulator.locked() as bus:
        bus.brownout()  # a power cycle while released: the next configure must set it up again
    node.trigger_configure()
    node.trigger_activate()
    assert node.worker is not None and node.worker is not first and node.worker.alive
    n = len(probe.states)
    assert spin_until(executor, lambda: len(probe.states) > n + 5 and probe.all_online(), 3.0)
    probe.commands.publish(_command(-0.4))
    assert spin_until(executor, lambda: abs(probe.latest().servos[3].position + 0.4) < 0.02, 3.0)


def test_shutdown_turns_torque_off(rig: Any, emulator: PtyServer) -> None:
    node, probe, executor = rig
    probe.commands.publish(_command(0.2))
    assert spin_until(executor, lambda: probe.latest().servos[3].torque_enabled, 3.0)
    with emulator.locked() as bus:
        assert bus.servo(4).table[24] == 1
    node.trigger_shutdown()
    assert node.worker is None

    def all_free() -> bool:
        with emulator.locked() as bus:
            return all(s.table[24] == 0 for s in bus.servos.values())

    deadline = time.monotonic() + 0.5  # the emulator thread reads the broadcast on its own time
    while not all_free() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert all_free()
