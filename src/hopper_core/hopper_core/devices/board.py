"""Wire-level emulation of the MultiFLEX2-AVR board speaking hopper-link (firmware side).

Pure: time comes in as arguments, randomness from an injected :class:`random.Random`. The
in-process API is what a simulator drives: :meth:`BoardEmulator.set_sensor` (SI values of the
named ADC channels), :attr:`BoardEmulator.digital_inputs`, and, optionally, an emulated servo
bus behind the tunnel. Served on a pseudo-terminal by :mod:`hopper_core.devices.pty_server`.
"""

from __future__ import annotations

import enum
import math
import random
from dataclasses import dataclass

from hopper_core.devices.faults import LineFaults
from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.errors import ProtocolError
from hopper_core.protocol import hopperlink as hl
from hopper_core.protocol.hopperlink import AckStatus, MsgType
from hopper_core.robot.board import ADC_CHANNELS as CHANNELS
from hopper_core.robot.board import (
    CONTROL_PERIOD_S,
    DO_HOST_MASK,
    HEATER_CHANNEL,
    HEATER_OFF_ABOVE_RAW,
    HEATER_ON_BELOW_RAW,
    HIBERNATE_MAX_CUT_AFTER_S,
    HIBERNATE_MIN_DWELL_S,
    WAKE_CHANNEL,
    DigitalInput,
    DigitalOutput,
    channel_index,
    spring_safe,
)
from hopper_core.transport import wire_time

DO_LED_FAULT = int(DigitalOutput.LED_FAULT)
DO_POWER_CUT = int(DigitalOutput.POWER_CUT)
DO_HEATER = int(DigitalOutput.HEATER)

FIRMWARE = "hopper-fw-emu 1.0.0"
REPORT_PERIOD = 0.05  # s, 20 Hz sensor reports
HEARTBEAT_PERIOD = 0.2  # s, board -> host
HOST_TIMEOUT = 1.0  # s without a host frame -> safe state (fault LED, tunnel closed)
LINK_BAUD = 115_200  # the board's USB-serial bridge


class HibState(enum.IntEnum):
    """Where the board is in a hibernation (the firmware's ``fw_stats.hib_state``)."""

    AWAKE = 0
    GRACE = 1  # HIBERNATE acknowledged, the companion shutting down before the cut
    ASLEEP = 2  # companion and servos cut off


class WakeCause(enum.IntEnum):
    """Why the board last woke (the firmware's ``fw_stats.wake_cause``)."""

    NONE = 0
    LIGHT = 1
    TIMER = 2
    HELLO = 3


@dataclass(frozen=True, slots=True)
class HibernateRule:
    """A HIBERNATE as the board's rules judge it, in the units of the face that asked: light
    levels in the wake channel's counts (this emulator) or volts (the simulator's topic face,
    :class:`~hopper_core.world.hibernation.BoardSleep`), times in s."""

    by_light: bool
    wake_level: float  # asleep, light above this for dwell_s, once dark was seen, wakes
    hysteresis: float  # dark: below wake_level - hysteresis (a dip that far restarts the dwell)
    dwell_s: float
    wake_after_s: float  # after the cut; 0: no timed wake
    cut_after_s: float  # from the acknowledgement to the cut (the companion's shutdown grace)


def hibernate_status(
    rule: HibernateRule, digital_inputs: int, level_range: tuple[float, float] = (0.0, math.inf)
) -> AckStatus:
    """The board's answer to a HIBERNATE (fw/main.c): BAD_VALUE for a wake it cannot do (light
    levels outside ``level_range`` or crossed, a dwell under the minimum, no wake at all) or a
    grace over the longest, UNSAFE while the spring is held, else OK."""
    if rule.by_light:
        low, high = level_range
        if not (
            low <= rule.wake_level <= high
            and 0 <= rule.hysteresis <= rule.wake_level
            and rule.dwell_s >= HIBERNATE_MIN_DWELL_S
        ):
            return AckStatus.BAD_VALUE
    elif not rule.wake_after_s > 0.0:
        return AckStatus.BAD_VALUE
    if rule.cut_after_s > HIBERNATE_MAX_CUT_AFTER_S:
        return AckStatus.BAD_VALUE
    if not spring_safe(digital_inputs):
        return AckStatus.UNSAFE
    return AckStatus.OK


class Hibernation:
    """The board's hibernation rules (fw/main.c's control()), judged by both faces of the
    board: this emulator on the wire and the simulator's stand-in firmware on topics.

    An acknowledged request starts the grace; ``cut_after_s`` later the cut (ASLEEP). Asleep,
    the board wakes by its timer (``wake_after_s`` after the cut), or by light: dark seen
    since the cut (dusk is not dawn), then light above the wake level held for the dwell. Time
    is passed in; :meth:`step` judges the rules at one instant with the light at that instant.
    """

    def __init__(self) -> None:
        self.state = HibState.AWAKE
        self.rule: HibernateRule | None = None
        self.cut_at_s = math.inf  # GRACE: when the cut comes
        self.asleep_at_s = math.nan
        self.armed = False  # dark seen since the cut
        self.lit_since_s: float | None = None  # the dwell's start (above the wake level)
        self.hibernations = 0
        self.wakes = 0
        self.wake_cause = WakeCause.NONE

    def acknowledge(self, rule: HibernateRule, t: float) -> None:
        """A HIBERNATE acknowledged at ``t``: the grace until the cut."""
        self.rule = rule
        self.cut_at_s = t + rule.cut_after_s
        self.state = HibState.GRACE

    def step(self, t: float, light: float) -> HibState | None:
        """Judge the rules at ``t`` with ``light`` on the wake channel; the state entered
        (ASLEEP: the cut; AWAKE: a wake, its cause in :attr:`wake_cause`), or None."""
        r = self.rule
        if self.state is HibState.GRACE and t >= self.cut_at_s - 1e-9:
            self.state = HibState.ASLEEP
            self.hibernations += 1
            self.asleep_at_s = t
            self.armed, self.lit_since_s = False, None
            return HibState.ASLEEP
        if self.state is not HibState.ASLEEP or r is None:
            return None
        if r.wake_after_s > 0.0 and t >= self.asleep_at_s + r.wake_after_s - 1e-9:
            return self.wake(WakeCause.TIMER)
        if not r.by_light:
            return None
        if light < r.wake_level - r.hysteresis:
            self.armed, self.lit_since_s = True, None
        elif self.armed and self.lit_since_s is None and light > r.wake_level:
            self.lit_since_s = t
        if self.lit_since_s is not None and t >= self.lit_since_s + r.dwell_s - 1e-9:
            return self.wake(WakeCause.LIGHT)
        return None

    def next_event_s(self) -> float:
        """The next instant the state may change by itself: the cut, the timed wake, or the end
        of a running dwell; inf when only a change of light can wake it."""
        r = self.rule
        if self.state is HibState.GRACE:
            return self.cut_at_s
        if self.state is not HibState.ASLEEP or r is None:
            return math.inf
        due = math.inf
        if r.wake_after_s > 0.0:
            due = self.asleep_at_s + r.wake_after_s
        if self.lit_since_s is not None:
            due = min(due, self.lit_since_s + r.dwell_s)
        return due

    def wake_by_hello(self) -> HibState | None:
        """A companion that talks is powered: asleep, the board wakes."""
        if self.state is not HibState.ASLEEP:
            return None
        return self.wake(WakeCause.HELLO)

    def wake(self, cause: WakeCause) -> HibState:
        self.state = HibState.AWAKE
        self.rule = None
        self.cut_at_s = math.inf
        self.lit_since_s = None
        self.wakes += 1
        self.wake_cause = cause
        return HibState.AWAKE


@dataclass
class BoardFaults(LineFaults):
    """Faults injected on the emulated board: its link's byte faults, and a hung firmware."""

    mute: bool = False  # firmware hung: nothing goes out


class BoardEmulator:
    """The board's firmware: handshake, heartbeats, sensor reports, outputs, servo tunnel."""

    def __init__(
        self,
        rng: random.Random,
        start_time: float = 0.0,
        servo_bus: ServoBusEmulator | None = None,
        baud: int = LINK_BAUD,
    ) -> None:
        self.rng = rng
        self.servo_bus = servo_bus
        self.baud = float(baud)
        self.faults = BoardFaults()
        self.channels = CHANNELS
        self.adc_raw = [
            c.to_raw(v) for c, v in zip(CHANNELS, (6.0, 0.3, 7.6, 0.2, 25.0, 30.0), strict=True)
        ]
        self.digital_inputs = int(
            DigitalInput.PAWL_ENGAGED | DigitalInput.FOOT_CONTACT | DigitalInput.UPRIGHT
        )
        self.outputs = 0
        self._boot = start_time
        self._now = start_time
        self._parser = hl.FrameParser()
        self._seq = 0
        self._link_up = False
        self._version = 0
        self._last_host_frame = -1e30
        self._next_report = start_time
        self._next_heartbeat = start_time
        self._tx_free = start_time
        self._last_cmd_seq: int | None = None
        self._last_cmd_ack = b""
        self.host_frames = 0
        self.commands_executed = 0
        #: HIBERNATE and the wake: the board's rules, in the wake channel's counts.
        self.hibernation = Hibernation()
        self._hib_seq = -1
        self._next_control = start_time

    # ----- in-process API -------------------------------------------------------------------
    def set_sensor(self, name: str, value: float) -> None:
        """Set a named ADC channel to an SI value (quantised to 10 bits as the ADC would)."""
        i = channel_index(self.channels, name)
        self.adc_raw[i] = self.channels[i].to_raw(value)

    def sensor(self, name: str) -> float:
        i = channel_index(self.channels, name)
        return self.channels[i].to_value(self.adc_raw[i])

    @property
    def link_up(self) -> bool:
        return self._link_up

    @property
    def hib_state(self) -> HibState:
        return self.hibernation.state

    @property
    def wake_cause(self) -> WakeCause:
        """Why the board last woke."""
        return self.hibernation.wake_cause

    @property
    def hibernations(self) -> int:
        """Power cuts done."""
        return self.hibernation.hibernations

    @property
    def wakes(self) -> int:
        return self.hibernation.wakes

    def reset(self, t: float, power_on: bool = True) -> None:
        """Board reset: outputs off, handshake needed again. A reset that keeps the RAM
        (``power_on=False``: watchdog, brown-out) resumes a hibernation asleep, its dwell
        started again (a reset in the grace cuts at once: the companion was shutting down)."""
        self._boot = t
        self._link_up = False
        self._last_cmd_seq = None
        self._next_control = t
        hib = self.hibernation
        if power_on or hib.state is HibState.AWAKE:
            self.outputs = 0
            hib.state = HibState.AWAKE
            return
        if hib.state is HibState.GRACE:
            hib.asleep_at_s = t
        hib.state = HibState.ASLEEP
        hib.lit_since_s = None
        self.outputs = DO_POWER_CUT

    def uptime_ms(self, t: float) -> int:
        return int((t - self._boot) * 1000) & 0xFFFFFFFF

    # ----- wire face ------------------------------------------------------------------------
    def receive(self, data: bytes, t: float) -> list[tuple[float, bytes]]:
        out = self.poll(t)
        for frame in self._parser.feed(self.faults.damage(data, self.rng)):
            out += self._handle(frame, t)
        return out

    def poll(self, t: float) -> list[tuple[float, bytes]]:
        self._now = t
        out: list[tuple[float, bytes]] = []
        while t >= self._next_control:
            self._control(self._next_control)
            self._next_control += CONTROL_PERIOD_S
        if (
            self._link_up
            and self.hib_state is HibState.AWAKE
            and t - self._last_host_frame > HOST_TIMEOUT
        ):
            self._link_up = False
            self.outputs |= DO_LED_FAULT  # safe state: show the fault, keep the rest
        if self._link_up:
            while t >= self._next_report:
                self._next_report += REPORT_PERIOD
                out += self._send(MsgType.SENSOR_REPORT, hl.sensor_report(self._report(t)), t)
            while t >= self._next_heartbeat:
                self._next_heartbeat += HEARTBEAT_PERIOD
                out += self._send(MsgType.HEARTBEAT, hl.heartbeat(self.uptime_ms(t)), t)
        if self.servo_bus is not None:
            self.servo_bus.advance_to(t)
        return out

    def next_wakeup(self, t: float) -> float:
        if not self._link_up:
            return self._next_control
        return min(self._next_report, self._next_heartbeat, self._next_control)

    # ----- hibernation and the heater thermostat (fw/main.c's control()) -------------------
    def _control(self, t: float) -> None:
        temp = self.adc_raw[channel_index(self.channels, HEATER_CHANNEL)]
        if temp < HEATER_ON_BELOW_RAW:
            self.outputs |= DO_HEATER
        elif temp > HEATER_OFF_ABOVE_RAW:
            self.outputs &= ~DO_HEATER
        light = self.adc_raw[channel_index(self.channels, WAKE_CHANNEL)]
        entered = self.hibernation.step(t, light)
        if entered is HibState.ASLEEP:
            self._link_up = False
            self.outputs = DO_POWER_CUT | (self.outputs & DO_HEATER)
        elif entered is HibState.AWAKE:
            self.outputs &= ~DO_POWER_CUT

    def _hibernate(self, f: hl.Frame, t: float) -> int:
        if self.hib_state is HibState.GRACE and f.seq == self._hib_seq:
            return AckStatus.OK  # a repeat (the ACK was lost): the cut does not move
        h = hl.parse_hibernate(f.payload)
        rule = HibernateRule(
            by_light=h.wake_raw != hl.LIGHT_WAKE_OFF,
            wake_level=h.wake_raw,
            hysteresis=h.hysteresis_raw,
            dwell_s=h.dwell_ms / 1000.0,
            wake_after_s=h.wake_after_ms / 1000.0,
            cut_after_s=h.cut_after_ms / 1000.0,
        )
        status = hibernate_status(rule, self.digital_inputs, level_range=(1, 1023))
        if status is AckStatus.OK:
            self._hib_seq = f.seq
            self.hibernation.acknowledge(rule, t)
        return status

    def _report(self, t: float) -> hl.SensorReport:
        return hl.SensorReport(
            self.uptime_ms(t), self.digital_inputs, self.outputs, tuple(self.adc_raw)
        )

    def _send(
        self, t_type: int, payload: bytes, t: float, flags: int = 0
    ) -> list[tuple[float, bytes]]:
        if self.faults.mute:
            return []
        self._seq = (self._seq + 1) & 0xFFFF
        wire = hl.encode_frame(hl.Frame(t_type, self._seq, payload, flags))
        start = max(t, self._tx_free)
        self._tx_free = start + wire_time(len(wire), self.baud)
        return [(self._tx_free, self.faults.damage(wire, self.rng))]

    def _ack(self, seq: int, status: int, payload: bytes, t: float) -> list[tuple[float, bytes]]:
        return self._send(MsgType.ACK, hl.ack(hl.Ack(seq, status, payload)), t)

    def _handle(self, f: hl.Frame, t: float) -> list[tuple[float, bytes]]:
        self.host_frames += 1
        self._last_host_frame = t
        try:
            if f.type == MsgType.HELLO:
                lo, hi = hl.parse_hello(f.payload)
                if not lo <= hl.PROTOCOL_VERSION <= hi:
                    return self._ack(f.seq, AckStatus.VERSION, bytes((hl.PROTOCOL_VERSION,)), t)
                self._version = hl.PROTOCOL_VERSION
                self._last_cmd_seq = None  # a new session numbers its commands afresh
                if self.hibernation.wake_by_hello() is HibState.AWAKE:
                    self.outputs &= ~DO_POWER_CUT
                was_up = self._link_up
                self._link_up = True
                if not was_up:
                    self.outputs &= ~DO_LED_FAULT
                self._next_report = t + REPORT_PERIOD
                self._next_heartbeat = t + HEARTBEAT_PERIOD
                reply = hl.HelloReply(self._version, FIRMWARE, self.channels)
                return self._send(
                    MsgType.HELLO_REPLY, hl.ack(hl.Ack(f.seq, 0, hl.hello_reply(reply))), t
                )
            if not self._link_up:
                if f.ack_requested:
                    return self._ack(f.seq, AckStatus.NOT_READY, b"", t)
                return []
            if f.type == MsgType.HEARTBEAT:
                hl.parse_heartbeat(f.payload)
                return self._ack(f.seq, AckStatus.OK, b"", t) if f.ack_requested else []
            if f.type == MsgType.SET_OUTPUTS:
                if f.seq == self._last_cmd_seq:
                    # a retransmission: the ACK was lost, do not execute twice
                    return self._ack(f.seq, AckStatus.OK, self._last_cmd_ack, t)
                mask, values = hl.parse_set_outputs(f.payload)
                if mask & ~DO_HOST_MASK:
                    return self._ack(
                        f.seq, AckStatus.BAD_VALUE, hl.outputs_ack_payload(self.outputs), t
                    )
                self.outputs = (self.outputs & ~mask) | (values & mask)
                self.commands_executed += 1
                self._last_cmd_seq = f.seq
                self._last_cmd_ack = hl.outputs_ack_payload(self.outputs)
                return self._ack(f.seq, AckStatus.OK, self._last_cmd_ack, t)
            if f.type == MsgType.HIBERNATE:
                try:
                    status = self._hibernate(f, t)
                except ProtocolError:
                    status = AckStatus.BAD_LENGTH  # always answered, as SET_OUTPUTS
                return self._ack(f.seq, status, b"", t)
            if f.type == MsgType.SERVO_TX:
                return self._tunnel(f.payload, t)
            return self._ack(f.seq, AckStatus.UNKNOWN_TYPE, b"", t) if f.ack_requested else []
        except ProtocolError:
            return self._ack(f.seq, AckStatus.BAD_LENGTH, b"", t) if f.ack_requested else []

    def _tunnel(self, data: bytes, t: float) -> list[tuple[float, bytes]]:
        if self.servo_bus is None:
            return []
        out: list[tuple[float, bytes]] = []
        for when, chunk in self.servo_bus.receive(data, t):
            for k in range(0, len(chunk), 200):
                out += self._send(MsgType.SERVO_RX, chunk[k : k + 200], when)
        return out
