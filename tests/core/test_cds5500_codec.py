"""CDS5500 protocol 1.0 codec: the reference's golden vectors and the control table."""

from __future__ import annotations

import random

import pytest

from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.errors import ChecksumError, ProtocolError
from hopper_core.protocol import cds5500 as p
from hopper_core.protocol import control_table as ct

H = bytes.fromhex

GOLDEN_REQUESTS = [
    ("ping id1", p.ping(1), "FF FF 01 02 01 FB"),
    ("read temp id1", p.read(1, 43, 1), "FF FF 01 04 02 2B 01 CC"),
    ("write id=1 bcast", p.write(p.BROADCAST_ID, 3, [1]), "FF FF FE 04 03 03 01 F6"),
    ("reset id0", p.reset(0), "FF FF 00 02 06 F7"),
    ("reg_write id1", p.reg_write(1, 0x1E, [0xFF, 0x03]), "FF FF 01 05 04 1E FF 03 D5"),
    ("action bcast", p.action(), "FF FF FE 02 05 FA"),
    (
        "sync_write 4 servos",
        p.sync_write(
            0x1E,
            4,
            [
                (0, H("10 00 50 01")),
                (1, H("20 02 60 03")),
                (2, H("30 00 70 01")),
                (3, H("20 02 80 03")),
            ],
        ),
        "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12",
    ),
]

GOLDEN_STATUS = [
    (p.status(1), "FF FF 01 02 00 FC"),
    (p.status(1, 0, [0x20]), "FF FF 01 03 00 20 DB"),
    (p.status(0), "FF FF 00 02 00 FD"),
]


@pytest.mark.parametrize(
    ("name", "built", "wire"), GOLDEN_REQUESTS, ids=[g[0] for g in GOLDEN_REQUESTS]
)
def test_golden_requests_encode(name: str, built: bytes, wire: str) -> None:
    assert built == H(wire)


@pytest.mark.parametrize(("built", "wire"), GOLDEN_STATUS)
def test_golden_status_encode_and_decode(built: bytes, wire: str) -> None:
    assert built == H(wire)
    pkt = p.decode(H(wire))
    assert pkt.encode() == H(wire)


def test_golden_stream_parses_every_frame() -> None:
    stream = b"".join(H(w) for _, _, w in GOLDEN_REQUESTS) + b"".join(
        H(w) for _, w in GOLDEN_STATUS
    )
    parser = p.PacketParser()
    packets = parser.feed(stream)
    assert [x.encode() for x in packets] == [H(w) for _, _, w in GOLDEN_REQUESTS] + [
        H(w) for _, w in GOLDEN_STATUS
    ]
    assert parser.garbage_bytes == 0


def test_decode_rejects_bad_checksum_and_shape() -> None:
    with pytest.raises(ChecksumError):
        p.decode(H("FF FF 01 02 01 FA"))
    with pytest.raises(ProtocolError):
        p.decode(H("FF 01 02 01 FB"))
    with pytest.raises(ProtocolError):
        p.decode(H("FF FF 01 05 01 FB"))


def test_builders_refuse_unframeable_input() -> None:
    with pytest.raises(ProtocolError):
        p.encode(0xFF, 1)
    with pytest.raises(ProtocolError):
        p.sync_write(30, 2, [(1, b"\x00")])
    with pytest.raises(ProtocolError):
        p.sync_write(30, 1, [(1, b"\x00"), (1, b"\x01")])


def test_status_error_bits_decode_into_typed_errors() -> None:
    assert isinstance(p.status_error_for(1, 0x40), p.ServoInstructionError)
    assert isinstance(p.status_error_for(1, 0x10), p.ServoChecksumError)
    assert isinstance(p.status_error_for(1, 0x08), p.ServoRangeError)
    err = p.status_error_for(1, 0x24)
    assert isinstance(err, p.ServoAlarmError)
    assert "OVERHEATING" in str(err) and "OVERLOAD" in str(err)
    assert isinstance(err, RuntimeError)
    assert p.describe_error(0) == "NONE"


def test_control_table_cds_differences_from_ax12() -> None:
    assert ct.register("model_number").address == 1 and ct.register("model_number").size == 1
    assert ct.register("acceleration").address == 34 and ct.register("acceleration").size == 1
    assert ct.register("deceleration").address == 35
    assert ct.register("temperature_limit").default == 80
    assert ct.register("max_voltage").default == 160
    assert ct.register("cw_compliance_margin").default == 2
    assert ct.register("torque_enable").area is ct.Area.RAM
    assert ct.register("ccw_angle_limit").area is ct.Area.EEPROM
    image = ct.default_image()
    assert len(image) == ct.TABLE_SIZE and image[0] == 0
    # registers never overlap
    seen: set[int] = set()
    for r in ct.REGISTERS:
        span = set(range(r.address, r.end))
        assert not span & seen, r.name
        seen |= span


def test_units_round_trip() -> None:
    assert ct.rad_to_ticks(0.0) == 512
    assert ct.ticks_to_rad(ct.rad_to_ticks(1.0)) == pytest.approx(1.0, abs=0.003)
    assert ct.signed_from_direction(ct.direction_from_signed(-300)) == -300
    assert ct.signed_from_direction(1023) == 1023
    assert ct.speed_units_to_rad_s(1023) == pytest.approx(62 * 2 * 3.14159265 / 60, rel=1e-4)
    assert ct.baud_from_register(16) == pytest.approx(117647, rel=1e-4)
    assert ct.baud_register_for(1_000_000) == 1
    with pytest.raises(ValueError, match="250000"):
        ct.baud_register_for(250_000)


def _bus() -> ServoBusEmulator:
    bus = ServoBusEmulator([1], random.Random(0))
    bus.servo(1).temperature = 32.0
    bus.servo(1).ambient_temperature = 32.0
    bus.advance_to(0.0)
    return bus


@pytest.mark.parametrize(
    ("request_hex", "reply_hex"),
    [
        ("FF FF 01 02 01 FB", "FF FF 01 02 00 FC"),
        ("FF FF 01 04 02 2B 01 CC", "FF FF 01 03 00 20 DB"),
        ("FF FF 01 05 04 1E FF 03 D5", "FF FF 01 02 00 FC"),
    ],
)
def test_golden_vectors_against_emulator(request_hex: str, reply_hex: str) -> None:
    bus = _bus()
    bus.servo(1).step(0.004)  # publish the 32 degC into the present-temperature register
    answers = bus.receive(H(request_hex), 1.0)
    assert [a for _, a in answers] == [H(reply_hex)]


def test_golden_reset_and_broadcasts_against_emulator() -> None:
    bus = ServoBusEmulator([0], random.Random(0))
    answers = bus.receive(H("FF FF 00 02 06 F7"), 0.0)
    assert [a for _, a in answers] == [H("FF FF 00 02 00 FD")]
    assert bus.servo(1).id == 1  # RESET: factory defaults, ID becomes 1
    assert bus.receive(H("FF FF FE 04 03 03 01 F6"), 1.0) == []
    assert bus.receive(H("FF FF FE 02 05 FA"), 2.0) == []
