"""CDS5500 smart-servo protocol (Dynamixel protocol 1.0 framing): codec and streaming parser.

Instruction ``FF FF ID LEN INST P1..Pn CHK``, status ``FF FF ID LEN ERR P1..Pn CHK``,
``LEN = n + 2``, ``CHK = ~(ID + LEN + INST/ERR + sum(P)) & 0xFF``. Both directions share the
frame, so one :class:`Packet` type and one :class:`PacketParser` serve the host and the
emulated servos; ``code`` is the instruction or the status error byte.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from hopper_core.errors import ChecksumError, DeviceError, ProtocolError

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 0xFD
#: Smallest frame: header, id, len, code, checksum.
MIN_FRAME = 6


class Instruction(enum.IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RESET = 0x06
    SYNC_WRITE = 0x83


class StatusError(enum.IntFlag):
    """Bits of the status packet error byte (same values as hopper_msgs/ServoState.ERROR_*)."""

    NONE = 0
    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40


def describe_error(bits: int) -> str:
    """'OVERHEATING|OVERLOAD' for an error byte, 'NONE' for 0."""
    names = [e.name for e in StatusError if e and (bits & e) and e.name]
    unknown = bits & 0x80
    if unknown:
        names.append("BIT7")
    return "|".join(names) if names else "NONE"


class ServoStatusError(DeviceError):
    """A servo answered with error bits set. ``bits`` is the raw error byte."""

    def __init__(self, servo_id: int, bits: int, context: str = "") -> None:
        self.servo_id = servo_id
        self.bits = bits
        where = f" ({context})" if context else ""
        super().__init__(f"servo {servo_id} reports {describe_error(bits)} (0x{bits:02X}){where}")


class ServoInstructionError(ServoStatusError):
    """Instruction bit: unknown instruction, or ACTION with nothing registered."""


class ServoRangeError(ServoStatusError):
    """Range bit: value out of range, or a write to an address locked by register 47."""


class ServoChecksumError(ServoStatusError):
    """Checksum bit: the servo received our packet corrupted."""


class ServoAlarmError(ServoStatusError):
    """Overload, overheating, angle limit or input voltage alarm."""


def status_error_for(servo_id: int, bits: int, context: str = "") -> ServoStatusError:
    """The most specific typed error for a status error byte (command faults first)."""
    if bits & StatusError.INSTRUCTION:
        return ServoInstructionError(servo_id, bits, context)
    if bits & StatusError.CHECKSUM:
        return ServoChecksumError(servo_id, bits, context)
    if bits & StatusError.RANGE:
        return ServoRangeError(servo_id, bits, context)
    return ServoAlarmError(servo_id, bits, context)


def checksum(body: bytes | bytearray | memoryview) -> int:
    """Checksum over ID, LEN, code and parameters (the bytes between header and checksum)."""
    return (~sum(body)) & 0xFF


@dataclass(frozen=True, slots=True)
class Packet:
    """One protocol 1.0 frame. ``code``: instruction (host -> servo) or error byte (status)."""

    id: int
    code: int
    params: bytes = b""

    def encode(self) -> bytes:
        return encode(self.id, self.code, self.params)

    @property
    def error(self) -> int:
        """The status error byte (for a status packet)."""
        return self.code


def encode(servo_id: int, code: int, params: bytes | bytearray | Sequence[int] = b"") -> bytes:
    """Frame one packet; raises ProtocolError on ids/params that cannot be framed."""
    if not 0 <= servo_id <= BROADCAST_ID:
        raise ProtocolError(f"servo id {servo_id} outside 0..0xFE")
    if not 0 <= code <= 0xFF:
        raise ProtocolError(f"instruction/error byte {code} outside 0..255")
    p = bytes(params)
    if len(p) > 253:
        raise ProtocolError(f"{len(p)} parameter bytes do not fit one packet (max 253)")
    body = bytes((servo_id, len(p) + 2, code)) + p
    return HEADER + body + bytes((checksum(body),))


def decode(frame: bytes) -> Packet:
    """Decode exactly one whole frame (strict; use :class:`PacketParser` for streams)."""
    if len(frame) < MIN_FRAME or frame[:2] != HEADER:
        raise ProtocolError(f"not a protocol 1.0 frame: {frame.hex(' ')}")
    length = frame[3]
    if length < 2 or len(frame) != length + 4:
        raise ProtocolError(f"length byte {length} does not match a {len(frame)}-byte frame")
    if frame[2] == 0xFF:
        raise ProtocolError("id 0xFF is not valid")
    body = frame[2:-1]
    if checksum(body) != frame[-1]:
        raise ChecksumError(f"checksum 0x{frame[-1]:02X}, expected 0x{checksum(body):02X}")
    return Packet(frame[2], frame[4], bytes(frame[5:-1]))


# ----- instruction builders ------------------------------------------------------------------


def ping(servo_id: int) -> bytes:
    return encode(servo_id, Instruction.PING)


def read(servo_id: int, address: int, length: int) -> bytes:
    _check_span(address, length)
    return encode(servo_id, Instruction.READ, (address, length))


def write(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    _check_span(address, len(data))
    return encode(servo_id, Instruction.WRITE, bytes((address,)) + bytes(data))


def reg_write(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    _check_span(address, len(data))
    return encode(servo_id, Instruction.REG_WRITE, bytes((address,)) + bytes(data))


def action(servo_id: int = BROADCAST_ID) -> bytes:
    return encode(servo_id, Instruction.ACTION)


def reset(servo_id: int) -> bytes:
    return encode(servo_id, Instruction.RESET)


def sync_write(address: int, length: int, items: Iterable[tuple[int, bytes]]) -> bytes:
    """SYNC_WRITE (broadcast): ``length`` bytes at ``address`` for each ``(id, data)``."""
    _check_span(address, length)
    params = bytearray((address, length))
    seen: set[int] = set()
    for servo_id, data in items:
        if not 0 <= servo_id <= MAX_ID:
            raise ProtocolError(f"servo id {servo_id} cannot be addressed in SYNC_WRITE")
        if servo_id in seen:
            raise ProtocolError(f"servo id {servo_id} twice in one SYNC_WRITE")
        if len(data) != length:
            raise ProtocolError(
                f"SYNC_WRITE item for id {servo_id}: {len(data)} bytes, not {length}"
            )
        seen.add(servo_id)
        params.append(servo_id)
        params += data
    return encode(BROADCAST_ID, Instruction.SYNC_WRITE, params)


def status(servo_id: int, error: int = 0, params: bytes | Sequence[int] = b"") -> bytes:
    return encode(servo_id, error, params)


def _check_span(address: int, length: int) -> None:
    if not 0 <= address <= 0xFF or not 0 <= length <= 0xFF:
        raise ProtocolError(f"address {address} / length {length} outside one byte")


def u16(value: int) -> bytes:
    """Little-endian 16-bit word (protocol 1.0 byte order)."""
    return bytes((value & 0xFF, (value >> 8) & 0xFF))


def from_u16(data: bytes, offset: int = 0) -> int:
    return data[offset] | (data[offset + 1] << 8)


# ----- streaming parser ----------------------------------------------------------------------


class PacketParser:
    """Streaming frame parser that resynchronises after garbage.

    Bytes go in with :meth:`feed`; whole frames with a good checksum come out. On a bad
    checksum (or impossible header) only the first header byte is dropped and the scan
    restarts, so a valid frame that began inside a corrupted one is still found. Counters say
    what was thrown away; no input raises.
    """

    def __init__(self, max_length: int = 255, *, skip_bad_frames: bool = False) -> None:
        self._buf = bytearray()
        self.max_length = max_length
        #: Firmware-style resync: drop a whole frame on a bad checksum (what a servo does).
        self.skip_bad_frames = skip_bad_frames
        #: Ids of frames that arrived whole with a bad checksum during the last :meth:`feed`.
        self.bad_frame_ids: list[int] = []
        self.garbage_bytes = 0
        self.checksum_errors = 0
        self.frames = 0

    def reset(self) -> None:
        """Forget partial input (after a timeout the rest of a frame is not coming)."""
        self.garbage_bytes += len(self._buf)
        self._buf.clear()

    def flush(self) -> list[Packet]:
        """End of input (a timeout): give up on the partial frame at the front and rescan.

        A false header in garbage can claim more bytes than will ever come; dropping it byte by
        byte recovers any whole frame behind it. Whatever is left is discarded.
        """
        out: list[Packet] = []
        while self._buf:
            self.garbage_bytes += 1
            del self._buf[:1]
            out += self.feed(b"")
        return out

    @property
    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes | bytearray) -> list[Packet]:
        self._buf += data
        self.bad_frame_ids = []
        out: list[Packet] = []
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # Keep a trailing 0xFF: it may be the first header byte of the next frame.
                keep = 1 if buf[-1:] == b"\xff" else 0
                self.garbage_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if start:
                self.garbage_bytes += start
                del buf[:start]
            if len(buf) < 4:
                break
            servo_id, length = buf[2], buf[3]
            if servo_id == 0xFF or length < 2 or length > self.max_length:
                # 'FF FF FF ..' is a longer preamble; others cannot start a frame.
                self.garbage_bytes += 1
                del buf[:1]
                continue
            end = 4 + length
            if len(buf) < end:
                break
            if checksum(buf[2 : end - 1]) != buf[end - 1]:
                self.checksum_errors += 1
                self.bad_frame_ids.append(servo_id)
                drop = end if self.skip_bad_frames else 1
                self.garbage_bytes += drop
                del buf[:drop]
                continue
            out.append(Packet(servo_id, buf[4], bytes(buf[5 : end - 1])))
            self.frames += 1
            del buf[:end]
        return out
