"""The board step of ``hopper commission`` against both boards: the Python emulator in process
on the manual clock, and the board firmware in simavr on a real pty in real time (as
test_board_link_core does: it fails, never skips, when the firmware is not built)."""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path

import pytest

from hopper_core.cli.realtime import SystemClock
from hopper_core.commission.board import board_check
from hopper_core.commission.preflight import GO, NO_GO, NOT_CHECKED
from hopper_core.devices.board import BoardEmulator
from hopper_core.devices.firmware import FirmwareBoard
from hopper_core.devices.loopback import EmulatorTransport
from hopper_core.drivers.board_link import BoardLinkDriver, LinkSettings
from hopper_core.robot import DigitalInput, DigitalOutput
from hopper_core.timebase import ManualClock
from hopper_core.transport import SerialTransport


def test_the_emulated_board_passes_and_its_outputs_toggle_on_confirmation() -> None:
    clock = ManualClock(10.0)
    board = BoardEmulator(random.Random(2), start_time=10.0)
    board.digital_inputs = int(DigitalInput.UPRIGHT | DigitalInput.NUT_RETRACTED)
    transport = EmulatorTransport(board, clock)
    driver = BoardLinkDriver(lambda: transport, clock, clock.advance, LinkSettings(port="emu"))
    asked: list[str] = []
    toggled: list[int] = []
    original = board.receive

    def watch(data: bytes, t: float) -> list[tuple[float, bytes]]:
        out = original(data, t)
        if not toggled or toggled[-1] != board.outputs:
            toggled.append(board.outputs)
        return out

    board.receive = watch  # type: ignore[method-assign]
    report = board_check(
        driver, clock, clock.advance, confirm=lambda q: asked.append(q) or "fault" not in q
    )
    rows = {r.item: r for r in report.rows}
    assert report.go, report.text()
    assert rows["channel table"].verdict == GO and rows["ADC plausible"].verdict == GO
    assert report.inputs_seen == [int(DigitalInput.UPRIGHT | DigitalInput.NUT_RETRACTED)]
    assert "nut_retracted, upright" in rows["inputs live"].detail
    assert report.reports >= 30  # 20 Hz for 2 s
    assert rows["output camera_power"].verdict == GO and rows["output led_status"].verdict == GO
    assert rows["output led_fault"].verdict == NOT_CHECKED  # declined
    assert len(asked) == 3
    # each confirmed output went on and came back: camera power, then the status LED
    assert toggled == [0, int(DigitalOutput.CAMERA_POWER), 0, int(DigitalOutput.LED_STATUS), 0]
    assert board.outputs == 0


def test_an_implausible_adc_value_and_a_silent_board_are_no_go() -> None:
    clock = ManualClock(10.0)
    board = BoardEmulator(random.Random(2), start_time=10.0)
    board.adc_raw[0] = 2000  # beyond the 10-bit converter: garbage from the wire
    transport = EmulatorTransport(board, clock)
    driver = BoardLinkDriver(lambda: transport, clock, clock.advance, LinkSettings(port="emu"))
    report = board_check(driver, clock, clock.advance)
    rows = {r.item: r for r in report.rows}
    assert (
        rows["ADC plausible"].verdict == NO_GO and "solar_voltage" in rows["ADC plausible"].detail
    )
    assert rows["output camera_power"].verdict == NOT_CHECKED
    board.faults.mute = True
    report = board_check(driver, clock, clock.advance)
    assert [(r.item, r.verdict) for r in report.rows] == [("handshake", NO_GO)]


@pytest.fixture
def firmware(tmp_path: Path) -> Iterator[FirmwareBoard]:
    fw = FirmwareBoard(SystemClock(), link=str(tmp_path / "board"))
    fw.start()
    try:
        yield fw
    finally:
        fw.stop()


def test_the_board_firmware_in_simavr_passes(firmware: FirmwareBoard) -> None:
    clock = SystemClock()
    firmware.digital_inputs = int(DigitalInput.UPRIGHT)
    # real time on a shared machine: the host-side waits of test_board_link_core's firmware rig
    settings = LinkSettings(port=firmware.path, ack_timeout_s=0.1, link_timeout_s=1.5)
    driver = BoardLinkDriver(
        lambda: SerialTransport(settings.port, settings.baud, clock), clock, clock.sleep, settings
    )
    report = board_check(driver, clock, clock.sleep, watch_s=1.0, confirm=lambda q: True)
    assert report.go, report.text()
    assert report.firmware and report.inputs_seen[-1] == int(DigitalInput.UPRIGHT)
    # Every output back off (the harness reports the pins on its own thread, after the ACK).
    assert firmware.wait_outputs(lambda o: o == 0, 10.0), f"{firmware.outputs:#x} left on"
