"""Wire-level emulation of a bus of CDS5500 servos.

Pure and deterministic: time comes in as arguments (seconds on any monotonic clock) and
randomness from an injected :class:`random.Random`. :class:`ServoBusEmulator.receive` takes
the bytes a host wrote and returns the bytes the bus answers with the time each is fully on the
wire, honouring the baud rate, every servo's return delay and status return level. A
real-time face (:mod:`hopper_core.devices.pty_server`) serves it on a pseudo-terminal; a
simulator drives it in-process through :class:`EmulatedServo`'s physical inputs
(``external_torque``, ``supply_voltage``, ``ambient_temperature``).

Mis-set like real servos (#24): each servo listens and answers at the rate of its own baud
register (``bps = 2e6 / (value + 1)``) while the host talks at :attr:`ServoBusEmulator.baud`
(:meth:`~ServoBusEmulator.set_host_baud`, or a :class:`HostPort` per host rate). Where the two
differ, the bytes are not handed over clean: the line is modelled bit by bit
(:func:`line_lows`, :func:`uart_receive`) and the receiver gets what its UART samples, framing
errors included, which is garbage at any rate other than its own. Several servos may share an
id (:meth:`~ServoBusEmulator.add_servo`): each answers after its own return delay without
listening first, so replies that overlap are combined on the wire (a 0 wins: wired-AND) and
the host's UART reads the mix. Decisions on what the sources leave open (docs/bring-up.md):

* RESET restores every register to its factory default, the baud rate (1 Mbps) and the id (1)
  included; its status goes out with the old id at the old rate, then the new rate applies.
  Likewise a WRITE of the baud register is answered at the old rate.
* RESET is refused (RANGE bit) while the lock register (47) is set: the lock keeps 0..23 as
  they are until the power is cycled, and a RESET would rewrite them.
* A servo's reply starts up to :data:`REPLY_JITTER_S` after its return delay (its firmware's
  loop). Alone, that is invisible to a host, so the jitter is drawn from the bus's generator
  only when two or more servos answer one packet (the draws of a one-servo bus stay as before).
* A servo's UART keeps a byte with a framing error (the parser sees it); the host's Linux tty
  in raw mode without ``IGNPAR``/``PARMRK`` reads such a byte as ``0x00``, as modelled here.
* A servo does not hear another servo's status packets.
* OVERLOAD (status bit 5): set when an outside torque beyond the servo's torque back-drives it,
  and when it has driven into a stop at its torque limit, not moving, for
  :data:`OVERLOAD_AFTER_S` (the manual says when the load "cannot be controlled" and gives no
  time; a stall held for a second, not a start's peak). Then the servo keeps
  :data:`OVERLOAD_TORQUE_FACTOR` of its torque instead of switching it off (the CDS's
  behaviour; the alarm shutdown register does not free it for overload) until torque enable
  is written again or the power is cycled; the alarm LED (register 17) has no face here.
"""

from __future__ import annotations

import bisect
import contextlib
import math
import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from hopper_core.devices.faults import LineFaults
from hopper_core.protocol import cds5500 as p
from hopper_core.protocol import control_table as ct
from hopper_core.protocol.cds5500 import Instruction, StatusError
from hopper_core.robot.servo import MECHANICAL_HALF_RANGE_RAD
from hopper_core.robot.servo import NO_LOAD_SPEED_RAD_S as NO_LOAD_SPEED
from hopper_core.robot.servo import NOMINAL_VOLTAGE_V as NOMINAL_VOLTAGE
from hopper_core.robot.servo import STALL_TORQUE_NM as STALL_TORQUE
from hopper_core.transport import BITS_PER_BYTE, wire_time

PHYSICS_DT = 0.004  # s, the servo's internal 250 Hz loop
THERMAL_TIME_CONSTANT = 120.0  # s
STALL_TEMPERATURE_RISE = 60.0  # degC above ambient at continuous full duty
OVERLOAD_TORQUE_FACTOR = 0.2  # fraction of max torque kept after an overload alarm
#: Time a servo drives into a stop at its torque limit before its OVERLOAD alarm, s
#: (emulator's decision, see the module docstring).
OVERLOAD_AFTER_S = 1.0
ACCEL_UNIT = 2.0  # rad/s^2 per unit of registers 34/35 (0 = unlimited)
BACKDRIVE_FACTOR = 0.2  # free (torque off) output speed per unit of external/stall torque
#: Longest extra wait of a servo's reply after its return delay, s (emulator's decision; the
#: manual gives "response up to 2 ms" and nothing on its spread).
REPLY_JITTER_S = 8e-6
#: What a host's Linux tty (raw, no IGNPAR/PARMRK) reads for a byte with a framing error.
FRAMING_ERROR_BYTE = 0x00


# ----- the line, bit by bit -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Burst:
    """Bytes one transmitter puts on the line back to back from ``start`` (s) at ``baud``."""

    start: float
    baud: float
    data: bytes

    @property
    def end(self) -> float:
        return self.start + wire_time(len(self.data), self.baud)


def line_lows(bursts: Iterable[Burst]) -> list[tuple[float, float]]:
    """When the line is low: sorted, disjoint ``(from, to)`` intervals, s.

    8N1 frames (start 0, data LSB first, stop 1), idle high; several transmitters at once
    combine as a wired-AND (any one driving 0 pulls the line low).
    """
    lows: list[tuple[float, float]] = []
    for b in bursts:
        bit = 1.0 / b.baud
        for k, byte in enumerate(b.data):
            t0 = b.start + k * BITS_PER_BYTE * bit
            run_start = 0  # the start bit is low
            for i in range(1, BITS_PER_BYTE):
                level = 1 if i == BITS_PER_BYTE - 1 else (byte >> (i - 1)) & 1
                if level and run_start >= 0:
                    lows.append((t0 + run_start * bit, t0 + i * bit))
                    run_start = -1
                elif not level and run_start < 0:
                    run_start = i
    lows.sort()
    merged: list[tuple[float, float]] = []
    for a, z in lows:
        if merged and a <= merged[-1][1]:
            if z > merged[-1][1]:
                merged[-1] = (merged[-1][0], z)
        else:
            merged.append((a, z))
    return merged


def uart_receive(lows: Sequence[tuple[float, float]], baud: float) -> list[tuple[float, int, bool]]:
    """What a UART at ``baud`` makes of the line ``lows``: ``(time, byte, framing error)``.

    It waits for a falling edge, checks the start bit half a bit later (high again: a glitch,
    ignored), samples eight data bits and the stop bit at their middles (a low stop bit is a
    framing error) and then waits for the next falling edge, as an AVR's receiver does.
    """
    starts = [a for a, _ in lows]

    def low(t: float) -> bool:
        j = bisect.bisect_right(starts, t) - 1
        return j >= 0 and t < lows[j][1]

    bit = 1.0 / baud
    out: list[tuple[float, int, bool]] = []
    i = 0
    while i < len(starts):
        edge = starts[i]
        if not low(edge + 0.5 * bit):
            i = bisect.bisect_right(starts, edge + 0.5 * bit)
            continue
        value = 0
        for k in range(8):
            if not low(edge + (1.5 + k) * bit):
                value |= 1 << k
        stop = edge + 9.5 * bit
        out.append((edge + BITS_PER_BYTE * bit, value, low(stop)))
        i = bisect.bisect_right(starts, stop)
    return out


def resample(data: bytes, start: float, tx_baud: float, rx_baud: float) -> bytes:
    """``data`` sent at ``tx_baud`` as a UART at ``rx_baud`` receives it (framing errors kept)."""
    return bytes(b for _, b, _ in uart_receive(line_lows([Burst(start, tx_baud, data)]), rx_baud))


def register_for_baud(baud: float) -> int:
    """The baud register value whose rate is nearest ``baud`` bps (115200 -> 16)."""
    return min(range(255), key=lambda v: abs(ct.baud_from_register(v) - baud))


@dataclass
class BusFaults(LineFaults):
    """Faults injected on the emulated bus: the wire's byte faults, and the bus's own."""

    #: Servo ids that do not answer (wire cut, dead servo); they still execute.
    silent_ids: set[int] = field(default_factory=set)
    #: Emulate an adapter that echoes TX on RX.
    echo: bool = False
    #: Seconds a servo ignores the bus after an EEPROM write (it still answers that write).
    #: 0 (the default) answers back-to-back EEPROM writes, as the protocol 1.0 tools assume;
    #: the CDS5500 datasheet gives no write time, so a deaf window is a fault, not a spec.
    eeprom_deaf_s: float = 0.0
    #: Seconds a USB-serial adapter holds what the bus sends before the host sees it: every
    #: answer reaches the host no earlier than this long after the request (an FTDI latency
    #: timer: 16 ms by default, 1 ms when set low; 0 = a perfect adapter).
    adapter_latency_s: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("eeprom_deaf_s", "adapter_latency_s"):
            value = getattr(self, name)
            if not value >= 0.0:
                raise ValueError(f"{name} must be >= 0 s, got {value!r}")


class EmulatedServo:
    """One CDS5500: its control table with EEPROM/RAM/lock semantics and a physical model."""

    def __init__(self, servo_id: int, baud_register: int = 1) -> None:
        self.table = ct.default_image()
        self.table[3] = servo_id
        self.table[4] = baud_register
        # physics state (rad about the centre tick, CCW positive)
        self.angle = 0.0
        self.velocity = 0.0
        self.duty = 0.0
        self.temperature = 25.0
        # physical inputs, set by a simulator or a test
        self.external_torque = 0.0  # N m on the output shaft, CCW positive
        self.supply_voltage = NOMINAL_VOLTAGE  # V
        self.ambient_temperature = 25.0  # degC
        #: A hard stop in the output's way (the mechanism's: an arm against the body), rad about
        #: the centre tick (lo, hi); None: only the potentiometer's own range. The motor stalls
        #: against it: the angle stays, the speed reads 0, the duty (load) stays up.
        self.stops: tuple[float, float] | None = None
        # internal state
        self._registered: tuple[int, bytes] | None = None
        self._angle_limit_error = False
        self._overload = False
        self._overheat_latched = False
        self._stalled_s = 0.0  # time driven into a stop at the torque limit
        #: When the last EEPROM write was applied (s); the bus's deaf-window fault uses it.
        self.eeprom_written_at = -math.inf
        self.power_cycles = 0
        #: On the bus (False: its cable is out, so it is unpowered, hears and says nothing).
        self.plugged = True
        self._sync_registers()

    # ----- table access -------------------------------------------------------------------
    @property
    def id(self) -> int:
        return self.table[3]

    def get(self, name: str) -> int:
        r = ct.BY_NAME[name]
        return int.from_bytes(self.table[r.address : r.end], "little")

    def _set(self, name: str, value: int) -> None:
        r = ct.BY_NAME[name]
        self.table[r.address : r.end] = int(value).to_bytes(r.size, "little")

    @property
    def wheel_mode(self) -> bool:
        return self.get("cw_angle_limit") == 0 and self.get("ccw_angle_limit") == 0

    @property
    def return_delay_s(self) -> float:
        return self.table[5] * 2e-6

    @property
    def baud(self) -> float:
        """The rate this servo's UART runs at, bps (its baud register through the formula)."""
        return ct.baud_from_register(self.table[4])

    def alarm_bits(self) -> int:
        bits = 0
        volts = self.supply_voltage * 10.0
        if not self.get("min_voltage") <= volts <= self.get("max_voltage"):
            bits |= StatusError.INPUT_VOLTAGE
        if self._angle_limit_error:
            bits |= StatusError.ANGLE_LIMIT
        if self.temperature > self.get("temperature_limit"):
            bits |= StatusError.OVERHEATING
        if self._overload:
            bits |= StatusError.OVERLOAD
        return bits

    def power_cycle(self) -> None:
        """Brownout or power cycle: RAM back at its defaults (EEPROM and the motor state stay)."""
        defaults = ct.default_image()
        self.table[ct.RAM_START :] = defaults[ct.RAM_START :]
        self._set("goal_position", max(0, min(1023, round(ct.rad_to_ticks(self.angle)))))
        self._registered = None
        self._overload = False
        self._overheat_latched = False
        self._stalled_s = 0.0
        self._angle_limit_error = False
        self.power_cycles += 1
        self._sync_registers()

    def factory_reset(self) -> None:
        """Every register at its factory default: id 1, 1 Mbps, RAM as at power-up."""
        self.table[:] = ct.default_image()
        self._registered = None
        self._overload = False
        self._angle_limit_error = False
        self._sync_registers()

    # ----- instructions -------------------------------------------------------------------
    def execute(self, packet: p.Packet, now: float) -> tuple[int, bytes] | None:
        """Run one instruction addressed to this servo (or broadcast).

        Returns ``(error byte, params)`` for a status packet, or None when the servo stays
        silent for this instruction because of the status return level.
        """
        inst, params = packet.code, packet.params
        level = self.table[16]
        replies = (
            inst == Instruction.PING or level == 2 or (level == 1 and inst == Instruction.READ)
        )
        try:
            error, data = self._dispatch(inst, params, now)
        except _Refused as r:
            error, data = r.bits, b""
        if not replies:
            return None
        return error | self.alarm_bits(), data

    def _dispatch(self, inst: int, params: bytes, now: float) -> tuple[int, bytes]:
        if inst == Instruction.PING:
            return 0, b""
        if inst == Instruction.READ:
            if len(params) != 2:
                raise _Refused(StatusError.INSTRUCTION)
            addr, n = params
            if n == 0 or addr + n > ct.TABLE_SIZE:
                raise _Refused(StatusError.RANGE)
            return 0, bytes(self.table[addr : addr + n])
        if inst == Instruction.WRITE:
            if len(params) < 2:
                raise _Refused(StatusError.INSTRUCTION)
            self.write(params[0], params[1:], now)
            return 0, b""
        if inst == Instruction.REG_WRITE:
            if len(params) < 2:
                raise _Refused(StatusError.INSTRUCTION)
            self._validate(params[0], params[1:])
            self._registered = (params[0], bytes(params[1:]))
            self.table[44] = 1
            return 0, b""
        if inst == Instruction.ACTION:
            if self._registered is None:
                raise _Refused(StatusError.INSTRUCTION)
            addr, data = self._registered
            self._registered = None
            self.table[44] = 0
            self.write(addr, data, now)
            return 0, b""
        if inst == Instruction.RESET:
            if self.table[47] == 1:
                raise _Refused(StatusError.RANGE)  # the lock keeps the EEPROM until power-off
            self.factory_reset()
            return 0, b""
        raise _Refused(StatusError.INSTRUCTION)

    def _validate(self, addr: int, data: bytes) -> None:
        if addr + len(data) > ct.TABLE_SIZE:
            raise _Refused(StatusError.RANGE)
        locked = self.table[47] == 1
        i = addr
        end = addr + len(data)
        while i < end:
            reg = ct.owner_of(i)
            if reg is None:
                i += 1
                continue  # reserved bytes swallow writes
            if reg.access is ct.Access.R:
                raise _Refused(StatusError.RANGE)
            if locked and reg.address not in ct.LOCK_WRITABLE:
                raise _Refused(StatusError.RANGE)
            # a partial write of a word combines with the byte already there
            word = bytearray(self.table[reg.address : reg.end])
            for k in range(reg.size):
                if addr <= reg.address + k < end:
                    word[k] = data[reg.address + k - addr]
            value = int.from_bytes(word, "little")
            if not reg.minimum <= value <= reg.maximum:
                raise _Refused(StatusError.RANGE)
            i = reg.end

    def write(self, addr: int, data: bytes, now: float) -> None:
        """WRITE semantics: validate the whole span, then apply it (raises _Refused)."""
        self._validate(addr, data)
        end = addr + len(data)
        torque_written = addr <= 24 < end
        goal_written = addr <= 31 and end > 30
        for i, b in enumerate(data):
            if ct.owner_of(addr + i) is not None:
                self.table[addr + i] = b
        if torque_written:
            # writing torque enable again clears the latched overload/overheat reductions
            self._overload = False
            self._overheat_latched = False
            self._stalled_s = 0.0
        if goal_written and not self.wheel_mode:
            goal = self.get("goal_position")
            lo, hi = self.get("cw_angle_limit"), self.get("ccw_angle_limit")
            self._angle_limit_error = not lo <= goal <= hi
            if self._angle_limit_error:
                self._set("goal_position", min(max(goal, lo), hi))
        if addr < ct.RAM_START:
            self.eeprom_written_at = now

    # ----- physics ------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the motor, the temperature and the present-value registers by ``dt`` s."""
        scale = max(self.supply_voltage, 0.0) / NOMINAL_VOLTAGE
        v_nl = NO_LOAD_SPEED * scale
        t_stall = STALL_TORQUE * scale
        torque_on = self.table[24] == 1
        u_max = self.get("max_torque") / 1023.0 if torque_on else 0.0
        if self._overload:
            u_max *= OVERLOAD_TORQUE_FACTOR
        load_ratio = self.external_torque / t_stall if t_stall > 0 else 0.0
        if not torque_on or v_nl <= 0.0:
            u = 0.0
            v = NO_LOAD_SPEED * BACKDRIVE_FACTOR * load_ratio
        else:
            v_des = self._desired_velocity(v_nl)
            u_want = v_des / v_nl - load_ratio
            u = min(max(u_want, -u_max), u_max)
            v = v_nl * (u + load_ratio)
            # overload: the motor cannot hold against the outside torque
            saturated = abs(u_want) > u_max + 1e-9 and u_max > 0
            if saturated and abs(self.external_torque) > u_max * t_stall:
                self._overload = True
        self.velocity = v
        self.duty = u
        self.angle += v * dt
        if not self.wheel_mode:
            # the potentiometer covers 330 deg: +-165 deg about the centre tick
            limit = MECHANICAL_HALF_RANGE_RAD
            if abs(self.angle) > limit:
                self.angle = math.copysign(limit, self.angle)
                self.velocity = 0.0
        blocked = False
        if self.stops is not None:
            lo, hi = self.stops
            if not lo <= self.angle <= hi:
                # Driving into the stop (not pushed there): the position loop never gets
                # there, the drive saturates at the torque limit.
                blocked = u_max > 0.0 and (u > 0.0 if self.angle > hi else u < 0.0)
                self.angle = min(max(self.angle, lo), hi)
                self.velocity = 0.0
        if blocked:
            u = math.copysign(u_max, u)
            self._stalled_s += dt
            if self._stalled_s >= OVERLOAD_AFTER_S - 1e-12:
                self._overload = True
        else:
            self._stalled_s = 0.0
        self.duty = u
        rise = STALL_TEMPERATURE_RISE * u * u
        self.temperature += (self.ambient_temperature + rise - self.temperature) * (
            dt / THERMAL_TIME_CONSTANT
        )
        bits = self.alarm_bits()
        shutdown = self.table[18]
        if bits & shutdown & ~StatusError.OVERLOAD and torque_on:
            self.table[24] = 0  # alarms other than overload free the servo
        self._sync_registers()

    def _desired_velocity(self, v_nl: float) -> float:
        speed_reg = self.get("moving_speed")
        if self.wheel_mode:
            magnitude = ct.speed_units_to_rad_s(speed_reg & 0x3FF)
            v_des = -magnitude if speed_reg & ct.DIRECTION_BIT else magnitude
        else:
            goal = ct.ticks_to_rad(self.get("goal_position"))
            err = goal - self.angle
            margin = (self.table[26] if err < 0 else self.table[27]) / ct.TICKS_PER_RAD
            if abs(err) <= margin:
                v_des = 0.0
            else:
                slope = self.table[28] if err < 0 else self.table[29]
                gain = 40.0 * 32.0 / max(slope, 1)  # 1/s
                v_des = gain * err
            limit = ct.speed_units_to_rad_s(speed_reg & 0x3FF) if speed_reg & 0x3FF else v_nl
            v_des = min(max(v_des, -limit), limit)
        accel = self.table[34] if abs(v_des) > abs(self.velocity) else self.table[35]
        if accel:
            dv_max = accel * ACCEL_UNIT * PHYSICS_DT
            v_des = min(max(v_des, self.velocity - dv_max), self.velocity + dv_max)
        return v_des

    def _sync_registers(self) -> None:
        shown = self.angle
        if self.wheel_mode:
            shown = math.remainder(shown, math.radians(330.0))
        self._set("present_position", min(max(ct.rad_to_ticks(shown), 0), 1023))
        speed_units = round(self.velocity / ct.RAD_S_PER_SPEED_UNIT)
        self._set("present_speed", ct.direction_from_signed(speed_units))
        self._set("present_load", ct.direction_from_signed(round(self.duty * 1023)))
        self._set("present_voltage", min(255, max(0, round(self.supply_voltage * 10))))
        self._set("present_temperature", min(255, max(0, round(self.temperature))))
        goal_err = self.get("goal_position") - self.get("present_position")
        moving = abs(self.velocity) > 0.01 or (
            not self.wheel_mode and self.table[24] == 1 and abs(goal_err) > self.table[27]
        )
        self.table[46] = 1 if moving else 0


class _Refused(Exception):  # noqa: N818 - internal control flow carrying error bits
    def __init__(self, bits: int) -> None:
        super().__init__(bits)
        self.bits = int(bits)


class ServoBusEmulator:
    """A half-duplex bus of :class:`EmulatedServo`, each at its own baud register.

    ``servos`` maps a plug slot to each servo: the id it was built with for the constructor's
    servos, 254 upwards for those added by :meth:`add_servo` (several servos may share an id;
    a slot stays fixed whatever id the servo takes). The host talks at :attr:`baud`.
    """

    def __init__(
        self,
        ids: Iterable[int],
        rng: random.Random,
        baud: int = 1_000_000,
        faults: BusFaults | None = None,
        start_time: float = 0.0,
    ) -> None:
        reg = register_for_baud(baud)
        #: The host's rate, bps. Built matched to the servos (115200 -> the 117647 the
        #: register gives); :meth:`set_host_baud` sets the rate a host adapter really uses.
        self.baud = ct.baud_from_register(reg)
        self.servos: dict[int, EmulatedServo] = {}
        for i in ids:
            if not 0 <= i <= p.MAX_ID:
                raise ValueError(f"servo id {i} outside 0..253")
            self.servos[i] = EmulatedServo(i, reg)
        self.wire_baud_register = reg
        self.rng = rng
        self.faults = faults or BusFaults()
        #: One receiver per servo rate (servos at one rate hear the same bytes).
        self._parsers: dict[int, p.PacketParser] = {}
        self._now = start_time
        self._physics_time = start_time
        self._bus_free = start_time
        self.packets_received = 0
        self.replies_sent = 0
        #: Bytes with a framing error the servos' UARTs took (host at another rate).
        self.servo_framing_errors = 0
        #: Bytes with a framing error the host's UART took (servos at another rate, collisions).
        self.host_framing_errors = 0
        #: Status packets that met another on the wire (two servos on one id).
        self.collisions = 0

    # ----- in-process API -------------------------------------------------------------------
    def servo(self, servo_id: int) -> EmulatedServo:
        for s in self.servos.values():
            if s.id == servo_id:
                return s
        raise KeyError(f"no emulated servo with id {servo_id}")

    def servos_with_id(self, servo_id: int) -> list[EmulatedServo]:
        return [s for s in self.servos.values() if s.id == servo_id]

    def add_servo(
        self, servo_id: int, baud: float = 1_000_000, return_delay: int | None = None
    ) -> EmulatedServo:
        """Plug in one more servo, mis-set as a real one may be: any id (a taken one too),
        the baud register nearest ``baud`` bps, the return delay register (2 us units)."""
        if not 0 <= servo_id <= p.MAX_ID:
            raise ValueError(f"servo id {servo_id} outside 0..253")
        s = EmulatedServo(servo_id, register_for_baud(baud))
        if return_delay is not None:
            s.table[5] = return_delay
        self.servos[max([p.MAX_ID, *self.servos]) + 1] = s
        return s

    def unplug(self, servo: EmulatedServo) -> None:
        """Take the servo's cable out: it is unpowered and off the bus."""
        servo.plugged = False

    def plug(self, servo: EmulatedServo) -> None:
        """Plug it back: it powers up (RAM at its defaults, the lock cleared)."""
        if not servo.plugged:
            servo.plugged = True
            servo.power_cycle()

    def set_host_baud(self, baud: float) -> None:
        """The rate the host's adapter talks at, bps (a port opened at another baud)."""
        if not baud > 0:
            raise ValueError(f"baud must be positive, got {baud!r}")
        self.baud = float(baud)

    def brownout(self, ids: Iterable[int] | None = None) -> None:
        """Reset the RAM of ``ids`` (all when None), as a supply dip does."""
        targets = list(self.servos.values()) if ids is None else [self.servo(i) for i in ids]
        for s in targets:
            s.power_cycle()

    def byte_time(self) -> float:
        """Wire time of one byte at the host's rate, s."""
        return wire_time(1, self.baud)

    def advance_to(self, t: float) -> None:
        """Run the servos' physics up to time ``t`` in fixed internal steps."""
        while self._physics_time + PHYSICS_DT <= t:
            for s in self.servos.values():
                if s.plugged:
                    s.step(PHYSICS_DT)
            self._physics_time += PHYSICS_DT
        self._now = max(self._now, t)

    def poll(self, t: float) -> list[tuple[float, bytes]]:
        """Servos never talk unasked; keep the physics running."""
        self.advance_to(t)
        return []

    def next_wakeup(self, t: float) -> float:
        return self._physics_time + 0.05  # physics catches up at least at 20 Hz when idle

    # ----- wire face ------------------------------------------------------------------------
    def receive(self, data: bytes, t: float) -> list[tuple[float, bytes]]:
        """The host wrote ``data`` at time ``t``; return ``(time fully sent, bytes)`` answers."""
        self.advance_to(t)
        out: list[tuple[float, bytes]] = []
        start = max(t, self._bus_free)
        rx_done = start + len(data) * self.byte_time()
        self._bus_free = rx_done
        if self.faults.echo:
            out.append((rx_done, bytes(data)))
        data = self.faults.damage(data, self.rng)
        groups: dict[int, list[EmulatedServo]] = {}
        for s in self.servos.values():
            if s.plugged:
                groups.setdefault(s.table[4], []).append(s)
        bursts: list[Burst] = []
        for reg, group in sorted(groups.items()):
            rate = ct.baud_from_register(reg)
            if rate == self.baud:
                heard = data
            else:
                frames = uart_receive(line_lows([Burst(start, self.baud, data)]), rate)
                self.servo_framing_errors += sum(1 for *_, bad in frames if bad)
                heard = bytes(b for _, b, _ in frames)
            parser = self._parsers.get(reg)
            if parser is None:
                parser = self._parsers[reg] = p.PacketParser(skip_bad_frames=True)
            packets = parser.feed(heard)
            for bad_id in parser.bad_frame_ids:
                for s in group:
                    if s.id == bad_id and s.table[16] == 2 and not self._deaf(s, rx_done):
                        error = StatusError.CHECKSUM | s.alarm_bits()
                        bursts += self._answer([(s, p.status(s.id, error), reg)], rx_done)
            for pkt in packets:
                self.packets_received += 1
                bursts += self._handle(pkt, rx_done, group)
        out += self._to_host(bursts)
        latency = self.faults.adapter_latency_s
        if latency > 0.0:  # the adapter sits on what the bus sent until its timer fires
            out = [(max(done, t + latency), chunk) for done, chunk in out]
        return out

    def _find(self, servo_id: int) -> EmulatedServo | None:
        for s in self.servos.values():
            if s.id == servo_id and s.plugged:
                return s
        return None

    def _deaf(self, s: EmulatedServo, now: float) -> bool:
        """The injected deaf window after an EEPROM write (never with the default faults)."""
        return now < s.eeprom_written_at + self.faults.eeprom_deaf_s

    def _handle(self, pkt: p.Packet, now: float, group: list[EmulatedServo]) -> list[Burst]:
        listening = [s for s in group if not self._deaf(s, now)]
        if pkt.id == p.BROADCAST_ID:
            if pkt.code == Instruction.SYNC_WRITE:
                self._sync_write(pkt.params, listening, now)
            else:
                for s in listening:
                    s.execute(pkt, now)
            return []
        replies: list[tuple[EmulatedServo, bytes, int]] = []
        for s in listening:
            if s.id != pkt.id:
                continue
            rate_before = s.table[4]  # a baud write (or RESET) is answered at the old rate
            answer = s.execute(pkt, now)
            if answer is not None:
                replies.append((s, p.status(pkt.id, answer[0], answer[1]), rate_before))
        return self._answer(replies, now)

    def _answer(self, replies: list[tuple[EmulatedServo, bytes, int]], now: float) -> list[Burst]:
        """Each replying servo's burst (its rate register given): after its own return delay,
        once the bus is free of what came before this packet; no servo listens before it talks."""
        free = self._bus_free
        bursts: list[Burst] = []
        several = len(replies) > 1
        for s, frame, reg in replies:
            if s.id in self.faults.silent_ids:
                continue
            jitter = self.rng.uniform(0.0, REPLY_JITTER_S) if several else 0.0
            begin = max(now + s.return_delay_s + jitter, free)
            burst = Burst(begin, ct.baud_from_register(reg), self.faults.damage(frame, self.rng))
            self._bus_free = max(self._bus_free, burst.end)
            self.replies_sent += 1
            bursts.append(burst)
        return bursts

    def _to_host(self, bursts: list[Burst]) -> list[tuple[float, bytes]]:
        """What the host's UART reads of the servos' bursts: a lone burst at the host's rate
        as sent; overlapping ones, or one at another rate, through the line model."""
        out: list[tuple[float, bytes]] = []
        bursts = sorted(bursts, key=lambda b: b.start)
        k = 0
        while k < len(bursts):
            cluster = [bursts[k]]
            end = bursts[k].end
            k += 1
            while k < len(bursts) and bursts[k].start < end:
                cluster.append(bursts[k])
                end = max(end, bursts[k].end)
                k += 1
            if len(cluster) == 1 and cluster[0].baud == self.baud:
                out.append((cluster[0].end, cluster[0].data))
                continue
            if len(cluster) > 1:
                self.collisions += len(cluster)
            frames = uart_receive(line_lows(cluster), self.baud)
            if not frames:
                continue
            self.host_framing_errors += sum(1 for *_, bad in frames if bad)
            chunk = bytes(FRAMING_ERROR_BYTE if bad else b for _, b, bad in frames)
            out.append((max(end, frames[-1][0]), chunk))
        return out

    def _sync_write(self, params: bytes, listening: list[EmulatedServo], now: float) -> None:
        if len(params) < 2:
            return
        addr, n = params[0], params[1]
        body = params[2:]
        if n == 0 or len(body) % (n + 1):
            return
        by_id: dict[int, list[EmulatedServo]] = {}
        for s in listening:
            by_id.setdefault(s.id, []).append(s)
        for k in range(0, len(body), n + 1):
            for s in by_id.get(body[k], []):
                # no status for a broadcast: a refused item is simply not applied
                with contextlib.suppress(_Refused):
                    s.write(addr, bytes(body[k + 1 : k + 1 + n]), now)


class HostPort:
    """The bus as a host adapter opened at ``baud`` sees it (a :class:`WireDevice` for
    :class:`~hopper_core.devices.loopback.EmulatorTransport`): each write sets the host's rate."""

    def __init__(self, bus: ServoBusEmulator, baud: float) -> None:
        self.bus = bus
        self.baud = float(baud)

    def receive(self, data: bytes, t: float) -> list[tuple[float, bytes]]:
        self.bus.set_host_baud(self.baud)
        return self.bus.receive(data, t)

    def poll(self, t: float) -> list[tuple[float, bytes]]:
        return self.bus.poll(t)

    def next_wakeup(self, t: float) -> float:
        return self.bus.next_wakeup(t)
