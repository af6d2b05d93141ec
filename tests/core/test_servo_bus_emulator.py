"""The servo emulator on a real pty: an existing protocol 1.0 client (ROBOTIS dynamixel-sdk)
talks to it as to a real CDS5500; EEPROM/RAM/lock, status return level, wire timing."""

from __future__ import annotations

import random
import time
from collections.abc import Iterator

import pytest

from hopper_core.cli.realtime import SystemClock
from hopper_core.devices.pty_server import PtyServer
from hopper_core.devices.servo_bus import EmulatedServo, ServoBusEmulator
from hopper_core.protocol import cds5500 as p
from hopper_core.protocol.cds5500 import StatusError

dxl = pytest.importorskip("dynamixel_sdk")


@pytest.fixture
def served() -> Iterator[tuple[PtyServer, ServoBusEmulator]]:
    clock = SystemClock()
    bus = ServoBusEmulator([1, 2, 3, 4], random.Random(0), start_time=clock.monotonic())
    with PtyServer(bus, clock) as server:
        yield server, bus


def test_dynamixel_sdk_talks_to_the_emulator(served: tuple[PtyServer, ServoBusEmulator]) -> None:
    server, bus = served
    port = dxl.PortHandler(server.path)
    ph = dxl.PacketHandler(1.0)
    assert port.openPort() and port.setBaudRate(1_000_000)
    try:
        # ping reads a 2-byte model number at 0: on a CDS that is (reserved 0, model 55)
        model, result, error = ph.ping(port, 3)
        assert result == dxl.COMM_SUCCESS and error == 0 and model == 55 << 8
        assert ph.ping(port, 9)[1] == dxl.COMM_RX_TIMEOUT
        assert ph.read1ByteTxRx(port, 1, 1) == (55, dxl.COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 2, 24, 1) == (dxl.COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 2, 30, 700) == (dxl.COMM_SUCCESS, 0)
        # write to a read-only register: range error bit
        assert ph.write1ByteTxRx(port, 2, 43, 1) == (dxl.COMM_SUCCESS, StatusError.RANGE)
        sync = dxl.GroupSyncWrite(port, ph, 30, 2)
        for i in (3, 4):
            sync.addParam(i, [0x00, 0x02 + i - 3])
        assert sync.txPacket() == dxl.COMM_SUCCESS
        time.sleep(0.4)
        pos, result, error = ph.read2ByteTxRx(port, 2, 36)
        assert result == dxl.COMM_SUCCESS and abs(pos - 700) <= 3
        with server.locked():
            assert bus.servo(3).get("goal_position") == 0x200
            assert bus.servo(4).get("goal_position") == 0x300
    finally:
        port.closePort()


def test_eeprom_ram_and_lock_semantics() -> None:
    s = EmulatedServo(1)
    s.write(24, b"\x01", 0.0)
    s.write(11, bytes((70,)), 0.0)
    s.write(47, b"\x01", 0.0)
    with pytest.raises(Exception):  # noqa: B017 - internal refusal carries the range bit
        s.write(11, bytes((60,)), 1.0)
    answer = s.execute(p.Packet(1, p.Instruction.WRITE, bytes((11, 60))), 1.0)
    assert answer is not None and answer[0] & StatusError.RANGE
    assert s.execute(p.Packet(1, p.Instruction.WRITE, bytes((26, 5))), 1.0) == (0, b"")
    s.power_cycle()
    assert s.table[24] == 0 and s.table[47] == 0 and s.table[26] == 2  # RAM back at defaults
    assert s.table[11] == 70  # EEPROM kept


def test_status_return_level_and_instruction_errors() -> None:
    s = EmulatedServo(1)
    s.table[16] = 1
    assert s.execute(p.Packet(1, p.Instruction.WRITE, bytes((25, 1))), 0.0) is None
    assert s.execute(p.Packet(1, p.Instruction.READ, bytes((25, 1))), 0.0) == (0, b"\x01")
    s.table[16] = 0
    assert s.execute(p.Packet(1, p.Instruction.READ, bytes((25, 1))), 0.0) is None
    assert s.execute(p.Packet(1, p.Instruction.PING), 0.0) == (0, b"")
    s.table[16] = 2
    assert s.execute(p.Packet(1, p.Instruction.ACTION), 0.0) == (StatusError.INSTRUCTION, b"")
    assert s.execute(p.Packet(1, 0x77), 0.0) == (StatusError.INSTRUCTION, b"")
    assert s.execute(p.Packet(1, p.Instruction.READ, bytes((45, 10))), 0.0) == (
        StatusError.RANGE,
        b"",
    )


def test_wire_timing_follows_baud_and_return_delay() -> None:
    for baud in (1_000_000, 115_200):
        bus = ServoBusEmulator([1], random.Random(0), baud=baud)
        bus.servo(1).table[5] = 50  # 100 us
        req = p.read(1, 36, 6)
        [(t_done, reply)] = bus.receive(req, 0.0)
        real_baud = 1_000_000 if baud == 1_000_000 else 117_647.06
        expected = (len(req) + len(reply)) * 10 / real_baud + 100e-6
        assert t_done == pytest.approx(expected, rel=1e-5)
        assert bus.baud == pytest.approx(real_baud)


def test_physics_speed_torque_temperature_and_voltage() -> None:
    s = EmulatedServo(1)
    s.write(24, b"\x01", 0.0)
    s.write(30, p.u16(1023), 0.0)
    for _ in range(25):
        s.step(0.004)
    assert s.velocity == pytest.approx(5.8, rel=0.05)  # no-load speed
    s.external_torque = -2.0  # more than stall: the servo is pushed back and reports overload
    for _ in range(50):
        s.step(0.004)
    assert s.velocity < 0 and s.alarm_bits() & StatusError.OVERLOAD
    assert s.table[24] == 1  # overload reduces torque, it does not free the servo
    hot = EmulatedServo(2)
    hot.write(24, b"\x01", 0.0)
    hot.write(30, p.u16(1023), 0.0)
    hot.external_torque = -1.2  # below stall: full duty, no overload, the motor heats up
    for _ in range(15000):  # 60 s
        hot.step(0.004)
    assert not hot.alarm_bits() & StatusError.OVERLOAD
    assert hot.temperature > 40.0
    s.supply_voltage = 5.0
    s.step(0.004)
    assert s.alarm_bits() & StatusError.INPUT_VOLTAGE and s.get("present_voltage") == 50
