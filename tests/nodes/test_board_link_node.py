"""board_link lifecycle node against the board emulator on a real pseudo-terminal."""

from __future__ import annotations

import dataclasses
import random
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

from hopper_control.board_link import BoardLinkNode, BoardLinkNodeConfig
from hopper_core import names
from hopper_core.cli.realtime import SystemClock
from hopper_core.config import param_fields
from hopper_core.devices import board as bd
from hopper_core.devices.pty_server import PtyServer
from hopper_core.drivers.board_link import LinkSettings
from hopper_core.robot import DigitalInput, DigitalOutput, WakeSettings
from hopper_msgs.msg import BoardState, ErrorCode
from hopper_msgs.srv import Hibernate, SetBoardOutputs
from hopper_ros import qos

pytestmark = pytest.mark.ros
CONFIG = Path(__file__).resolve().parents[2] / "hopper_bringup" / "config"


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[PtyServer]:
    clock = SystemClock()
    board = bd.BoardEmulator(random.Random(5), start_time=clock.monotonic())
    server = PtyServer(board, clock, link=str(tmp_path / "board"))
    server.start()
    try:
        yield server
    finally:
        server.close()


def _rig(
    ros_context: Any, executor: Any, emulator: PtyServer, *extra: Parameter
) -> Iterator[tuple[BoardLinkNode, Any, Node]]:
    node = BoardLinkNode(
        context=ros_context,
        parameter_overrides=[Parameter("port", value=emulator.path), *extra],
    )
    probe = Node("board_probe", context=ros_context)
    probe.states = []  # type: ignore[attr-defined]
    probe.diags = []  # type: ignore[attr-defined]
    probe.create_subscription(
        BoardState, names.BOARD_STATE, probe.states.append, qos.of(names.BOARD_STATE)
    )  # type: ignore[attr-defined]
    probe.create_subscription(
        DiagnosticArray, names.DIAGNOSTICS, probe.diags.append, qos.of(names.DIAGNOSTICS)
    )  # type: ignore[attr-defined]
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: bool(probe.states) and probe.states[-1].link_up, 5.0)  # type: ignore[attr-defined]
        yield node, executor, probe
    finally:
        node.release()
        node.destroy_node()
        probe.destroy_node()


@pytest.fixture
def rig(
    ros_context: Any, executor: Any, emulator: PtyServer
) -> Iterator[tuple[BoardLinkNode, Any, Node]]:
    yield from _rig(ros_context, executor, emulator)


@pytest.fixture
def patient_rig(
    ros_context: Any, executor: Any, emulator: PtyServer
) -> Iterator[tuple[BoardLinkNode, Any, Node]]:
    """A link that waits 2 s for a frame before it calls the board silent: a loaded machine
    that starves the pty for longer than the default 0.3 s makes no timeout of its own, so a
    test can tell the cut's silence from it."""
    yield from _rig(ros_context, executor, emulator, Parameter("link_timeout_s", value=2.0))


def _level(probe: Any) -> int | None:
    for arr in reversed(probe.diags):
        for st in arr.status:
            if st.name.endswith(": link"):
                return st.level[0] if isinstance(st.level, bytes) else int(st.level)
    return None


def test_board_state_reports_named_channels(rig: Any, emulator: PtyServer) -> None:
    _node, executor, probe = rig
    with emulator.locked() as board:
        board.set_sensor("solar_voltage", 12.5)
        board.digital_inputs = DigitalInput.FOOT_CONTACT | DigitalInput.UPRIGHT
    assert spin_until(
        executor,
        lambda: (
            abs(
                dict(zip(probe.states[-1].adc_names, probe.states[-1].adc_values, strict=True)).get(
                    "solar_voltage", 0.0
                )
                - 12.5
            )
            < 0.05
        ),
        2.0,
    )
    m = probe.states[-1]
    assert m.digital_inputs == BoardState.DI_FOOT_CONTACT | BoardState.DI_UPRIGHT
    assert BoardState.ADC_BATTERY_VOLTAGE in m.adc_names
    assert len(m.adc_names) == len(m.adc_raw) == len(m.adc_values) == len(m.adc_units)
    assert m.protocol_version == 1 and m.firmware_version
    assert m.round_trip_time < 0.05
    assert m.header.frame_id == "board"


def test_set_outputs_service(rig: Any, ros_context: Any, emulator: PtyServer) -> None:
    _node, executor, _probe = rig
    client_node = Node("board_client", context=ros_context)
    executor.add_node(client_node)
    try:
        cli = client_node.create_client(SetBoardOutputs, names.BOARD_SET_OUTPUTS)
        assert spin_until(executor, cli.service_is_ready, 3.0)
        request = SetBoardOutputs.Request(
            mask=BoardState.DO_CAMERA_POWER, values=BoardState.DO_CAMERA_POWER
        )
        for _ in range(5):
            # A loaded machine can starve the pty for longer than link_timeout_s: the link then
            # handshakes again and the call is refused with a code (right, and tested apart);
            # this test is about the call on a link that is up, so it waits for one.
            assert spin_until(
                executor, lambda: bool(_probe.states) and _probe.states[-1].link_up, 10.0
            )
            fut = cli.call_async(sign(request, cli.srv_name))
            assert spin_until(executor, fut.done, 3.0)
            if "handshake" not in fut.result().error_msg:
                break
        assert fut.result().error_code == ErrorCode.NONE
        assert fut.result().digital_outputs & BoardState.DO_CAMERA_POWER
        with emulator.locked() as board:
            assert board.outputs & DigitalOutput.CAMERA_POWER
        fut = cli.call_async(
            sign(SetBoardOutputs.Request(mask=1 << 30, values=1 << 30), cli.srv_name)
        )
        assert spin_until(executor, fut.done, 3.0)
        assert (
            fut.result().error_code == ErrorCode.HARDWARE_FAULT
            and "BAD_VALUE" in fut.result().error_msg
        )
    finally:
        client_node.destroy_node()


def test_unplug_and_replug(rig: Any, emulator: PtyServer) -> None:
    _node, executor, probe = rig
    emulator.disconnect()
    # Bounds, not timings: each wait ends as soon as its condition holds; they are wide enough
    # for a machine whose cores are busy elsewhere (the backoff is at most reconnect_max_s).
    assert spin_until(executor, lambda: not probe.states[-1].link_up and _level(probe) == 2, 5.0)
    spin_until(executor, lambda: False, 0.5)
    emulator.reconnect()
    assert spin_until(executor, lambda: probe.states[-1].link_up, 10.0)
    assert spin_until(executor, lambda: probe.states[-1].reconnects >= 1, 5.0)


def test_yaml_keys_are_declared_parameters() -> None:
    doc = yaml.safe_load((CONFIG / "board_link.yaml").read_text())
    assert list(doc) == ["/**/board_link"]
    params = doc["/**/board_link"]["ros__parameters"]
    # Every parameter once: the node's own config and the link settings' fields, no overlap.
    declared = {pf.name: pf.default for pf in param_fields(BoardLinkNodeConfig)}
    link = {pf.name: pf.default for pf in param_fields(LinkSettings)}
    assert not set(declared) & set(link)
    declared.update(link)
    assert set(params) == set(declared)
    for key, value in params.items():
        assert type(value) is type(declared[key]), key


# ----- hardware worker thread (STYLE 11) ------------------------------------------------------
@pytest.fixture
def slow_ack_rig(
    ros_context: Any, executor: Any, emulator: PtyServer
) -> Iterator[tuple[BoardLinkNode, Any, Node]]:
    """ACKs awaited 0.5 s each (the wait for a hung firmware's is (3 + 1.5) x 0.5 s) on a link
    that calls the board silent only after 10 s: a starved test process can neither see the
    wait end before it looks nor have the silence's handshake cut it short (a CI run did)."""
    yield from _rig(
        ros_context,
        executor,
        emulator,
        Parameter("ack_timeout_s", value=0.5),
        Parameter("link_timeout_s", value=10.0),
    )


def test_set_outputs_waits_bounded_and_other_callbacks_run(
    slow_ack_rig: Any, ros_context: Any, emulator: PtyServer
) -> None:
    from rcl_interfaces.srv import ListParameters

    node, executor, probe = slow_ack_rig
    client_node = Node("board_slow_client", context=ros_context)
    executor.add_node(client_node)
    try:
        cli = client_node.create_client(SetBoardOutputs, names.BOARD_SET_OUTPUTS)
        get_state = client_node.create_client(ListParameters, "board_link/list_parameters")
        assert spin_until(
            executor, lambda: cli.service_is_ready() and get_state.service_is_ready(), 3.0
        )
        with emulator.locked() as board:
            board.faults.mute = True  # firmware hung: no ACK will ever come
        n0 = len(probe.states)
        fut = cli.call_async(sign(SetBoardOutputs.Request(mask=1, values=1), cli.srv_name))
        spin_until(executor, lambda: False, 0.03)
        quick = get_state.call_async(ListParameters.Request())
        # Another service answers while the ACK is awaited (the wait is on the worker thread).
        assert spin_until(executor, quick.done, 2.0) and not fut.done()
        assert spin_until(executor, fut.done, 10.0)
        # Bounded by the retry budget, not by the caller: every try made, then TIMEOUT.
        assert fut.result().error_code == ErrorCode.TIMEOUT, fut.result().error_msg
        tries = int(node.get_parameter("retries").value) + 1
        assert "no ACK for command" in fut.result().error_msg
        assert f"after {tries} tries" in fut.result().error_msg
        assert len(probe.states) - n0 >= 2, "board/state stopped while the service waited"
    finally:
        client_node.destroy_node()


def test_lifecycle_cycle_reconnects(rig: Any) -> None:
    import threading

    node, executor, probe = rig
    first = node.worker
    assert first is not None
    node.trigger_deactivate()
    node.trigger_cleanup()
    assert node.worker is None and not first.alive
    assert not [t for t in threading.enumerate() if t.name == "board_link-link"]
    node.trigger_configure()
    node.trigger_activate()
    n = len(probe.states)
    assert spin_until(executor, lambda: len(probe.states) > n + 3 and probe.states[-1].link_up, 3.0)


def test_a_switch_change_is_published_at_once_not_at_the_next_period(
    ros_context: Any, executor: Any, emulator: PtyServer
) -> None:
    """With board/state's period at 10 s, the link coming up and each change of the inputs
    still reach a subscriber within a wait shorter than the period, one after the other: the
    link step publishes them (a pawl switch or an end stop must not wait for the period)."""
    node = BoardLinkNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("port", value=emulator.path),
            Parameter("publish_rate_hz", value=0.1),
        ],
    )
    states: list[BoardState] = []
    probe = Node("board_probe", context=ros_context)
    probe.create_subscription(BoardState, names.BOARD_STATE, states.append, 50)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: any(m.link_up for m in states), 8.0)
        for bits in (DigitalInput.PAWL_ENGAGED, DigitalInput.NUT_RETRACTED, DigitalInput(0)):
            with emulator.locked() as board:
                board.digital_inputs = bits
            assert spin_until(
                executor, lambda bits=bits: states[-1].digital_inputs == int(bits), 8.0
            ), f"inputs {int(bits):#x} not published; last {states[-1].digital_inputs:#x}"
    finally:
        node.release()
        node.destroy_node()
        probe.destroy_node()


# ----- board/hibernate (issue #26 item 4) ---------------------------------------------------
def test_the_hibernate_request_defaults_are_the_cores() -> None:
    """Hibernate.srv writes WakeSettings' defaults again (a caller sets only what differs):
    kept equal here."""
    request = Hibernate.Request()
    for f in dataclasses.fields(WakeSettings):
        assert getattr(request, f.name) == f.default, f.name


def _call_hibernate(executor: Any, cli: Any, request: Any, probe: Any) -> Any:
    """Call board/hibernate on a link that is up (a loaded machine can starve the pty past
    link_timeout_s: the call is then refused in words, as set_outputs' test says)."""
    for _ in range(5):
        assert spin_until(executor, lambda: bool(probe.states) and probe.states[-1].link_up, 10.0)
        fut = cli.call_async(sign(request, cli.srv_name))
        assert spin_until(executor, fut.done, 3.0)
        if "handshake" not in fut.result().error_msg:
            break
    return fut.result()


def test_hibernate_service_refusals(rig: Any, ros_context: Any, emulator: PtyServer) -> None:
    """The spring held charged: WRONG_PHASE, saying to discharge first; settings the board
    cannot wake by: INVALID_ARGUMENT with the board's BAD_VALUE; settings the core refuses:
    INVALID_ARGUMENT before anything is sent. The board stays awake through all three."""
    _node, executor, probe = rig
    client_node = Node("board_hibernate_client", context=ros_context)
    executor.add_node(client_node)
    try:
        cli = client_node.create_client(Hibernate, names.BOARD_HIBERNATE)
        assert spin_until(executor, cli.service_is_ready, 3.0)
        with emulator.locked() as board:
            board.digital_inputs = DigitalInput.PAWL_ENGAGED | DigitalInput.UPRIGHT
        res = _call_hibernate(executor, cli, Hibernate.Request(), probe)
        assert res.error_code == ErrorCode.WRONG_PHASE, res.error_msg
        assert "UNSAFE" in res.error_msg and "discharge" in res.error_msg
        with emulator.locked() as board:
            board.digital_inputs = DigitalInput.PAWL_ENGAGED | DigitalInput.NUT_RETRACTED
        res = _call_hibernate(
            executor, cli, Hibernate.Request(by_light=False, wake_after_s=0.0004), probe
        )
        assert res.error_code == ErrorCode.INVALID_ARGUMENT and "BAD_VALUE" in res.error_msg
        res = _call_hibernate(executor, cli, Hibernate.Request(by_light=False), probe)
        assert res.error_code == ErrorCode.INVALID_ARGUMENT and "never wakes" in res.error_msg
        res = _call_hibernate(executor, cli, Hibernate.Request(dwell_s=float("inf")), probe)
        assert res.error_code == ErrorCode.INVALID_ARGUMENT and "not encodable" in res.error_msg
        with emulator.locked() as board:
            assert board.hib_state is bd.HibState.AWAKE
    finally:
        client_node.destroy_node()


def test_hibernate_service_accepted_then_the_expected_silence(
    patient_rig: Any, ros_context: Any, emulator: PtyServer
) -> None:
    """Accepted: NONE; shutdown_s later the board cuts the companion and goes silent, and the
    node says so: board/state link_up false with no timeout counted, diagnostics OK and
    'hibernating', the board asleep (no HELLO woke it)."""
    _node, executor, probe = patient_rig
    client_node = Node("board_hibernate_client", context=ros_context)
    executor.add_node(client_node)
    try:
        cli = client_node.create_client(Hibernate, names.BOARD_HIBERNATE)
        assert spin_until(executor, cli.service_is_ready, 3.0)
        with emulator.locked() as board:
            board.digital_inputs = DigitalInput.FOOT_CONTACT | DigitalInput.UPRIGHT  # pawl free
        res = _call_hibernate(executor, cli, Hibernate.Request(shutdown_s=0.5), probe)
        assert res.error_code == ErrorCode.NONE and res.error_msg == "", res.error_msg
        # The timeouts counted so far (a busy machine may have made the link time out before
        # this test's request), from a board/state published after the board's answer: the
        # silence at the cut must add none.
        seen = len(probe.states)
        assert spin_until(executor, lambda: len(probe.states) > seen, 2.0)
        timeouts = probe.states[-1].timeouts
        with emulator.locked() as board:
            assert board.hib_state in (bd.HibState.GRACE, bd.HibState.ASLEEP)

        def hibernating() -> bool:
            for arr in reversed(probe.diags):
                for st in arr.status:
                    if st.name.endswith(": link"):
                        return "hibernating" in st.message
            return False

        assert spin_until(executor, lambda: hibernating() and not probe.states[-1].link_up, 5.0)
        assert _level(probe) == 0
        spin_until(executor, lambda: False, 0.5)
        assert probe.states[-1].timeouts == timeouts
        with emulator.locked() as board:
            assert board.hib_state is bd.HibState.ASLEEP
            assert board.wake_cause is bd.WakeCause.NONE
            assert board.outputs & DigitalOutput.POWER_CUT
    finally:
        client_node.destroy_node()
