"""The unchanged board_link node against the firmware in simavr: pin voltages and switches on
the simulated board arrive on ``board/state`` as SI values and bits (ADC scaling end to end)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from _auth import sign
from _ros_helpers import spin_until
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_control.board_link import BoardLinkNode
from hopper_core import names
from hopper_core.devices.firmware import VREF_MV, FirmwareBoard
from hopper_core.robot import ADC_CHANNELS, ADC_FULL_SCALE
from hopper_msgs.msg import BoardState, ErrorCode
from hopper_msgs.srv import SetBoardOutputs
from hopper_ros import qos

pytestmark = pytest.mark.ros


@pytest.fixture
def rig(
    ros_context: Context, executor: SingleThreadedExecutor, firmware: FirmwareBoard
) -> Iterator[tuple[SingleThreadedExecutor, Any]]:
    node = BoardLinkNode(
        context=ros_context, parameter_overrides=[Parameter("port", value=firmware.path)]
    )
    probe = Node("board_probe", context=ros_context)
    states: list[BoardState] = []
    probe.create_subscription(
        BoardState, names.BOARD_STATE, states.append, qos.of(names.BOARD_STATE)
    )
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: bool(states) and states[-1].link_up, 10.0)
        yield executor, states
    finally:
        node.release()
        node.destroy_node()
        probe.destroy_node()


def _values(m: BoardState) -> dict[str, float]:
    return dict(zip(m.adc_names, m.adc_values, strict=True))


def test_pin_voltages_arrive_as_si_values(rig: Any, firmware: FirmwareBoard) -> None:
    executor, states = rig
    pins_mv = {  # what a meter on the board's ADC pins would read
        "solar_voltage": 2500,
        "solar_current": 1000,
        "battery_voltage": 3800,
        "battery_current": 2600,
        "battery_temperature": 1500,
        "board_temperature": 2200,
    }
    index = {c.name: i for i, c in enumerate(ADC_CHANNELS)}
    for name, mv in pins_mv.items():
        firmware.set_pin_mv(index[name], mv)
    firmware.set_digital_inputs(BoardState.DI_PAWL_ENGAGED | BoardState.DI_NUT_RETRACTED)
    want = {}
    for c in ADC_CHANNELS:
        raw = pins_mv[c.name] * ADC_FULL_SCALE // VREF_MV  # simavr's ADC transfer
        want[c.name] = raw * c.scale + c.offset
    assert want["battery_voltage"] == pytest.approx(7.6, abs=0.01)  # 3.8 V behind a 1:2 divider

    def arrived() -> bool:
        got = _values(states[-1])
        return all(abs(got[k] - v) < 1e-4 for k, v in want.items())

    assert spin_until(executor, arrived, 5.0), _values(states[-1])
    m = states[-1]
    assert m.digital_inputs == BoardState.DI_PAWL_ENGAGED | BoardState.DI_NUT_RETRACTED
    assert m.firmware_version.startswith("hopper-fw") and m.protocol_version == 1
    assert list(m.adc_units) == [c.unit for c in ADC_CHANNELS]


def test_si_values_set_through_the_channel_table(rig: Any, firmware: FirmwareBoard) -> None:
    executor, states = rig
    firmware.set_sensor("solar_voltage", 12.5)
    firmware.set_sensor("battery_current", -1.25)
    firmware.set_digital_inputs(BoardState.DI_FOOT_CONTACT | BoardState.DI_UPRIGHT)

    def arrived() -> bool:
        got = _values(states[-1])
        lsb_sv, lsb_bc = 25.0 / 1023, 10.0 / 1023
        return (
            abs(got["solar_voltage"] - 12.5) <= lsb_sv
            and abs(got["battery_current"] + 1.25) <= lsb_bc
        )

    assert spin_until(executor, arrived, 5.0), _values(states[-1])
    assert spin_until(
        executor,
        lambda: states[-1].digital_inputs == BoardState.DI_FOOT_CONTACT | BoardState.DI_UPRIGHT,
        3.0,
    )


def test_set_outputs_service_drives_the_pins(
    rig: Any, ros_context: Context, firmware: FirmwareBoard
) -> None:
    executor, _states = rig
    client_node = Node("board_client", context=ros_context)
    executor.add_node(client_node)
    try:
        cli = client_node.create_client(SetBoardOutputs, names.BOARD_SET_OUTPUTS)
        assert spin_until(executor, cli.service_is_ready, 5.0)
        req = SetBoardOutputs.Request(
            mask=BoardState.DO_CAMERA_POWER, values=BoardState.DO_CAMERA_POWER
        )
        fut = cli.call_async(sign(req, cli.srv_name))
        assert spin_until(executor, fut.done, 5.0)
        assert fut.result().error_code == ErrorCode.NONE, fut.result().error_msg
        assert firmware.wait_outputs(lambda o: o == BoardState.DO_CAMERA_POWER, 3.0)
    finally:
        client_node.destroy_node()
