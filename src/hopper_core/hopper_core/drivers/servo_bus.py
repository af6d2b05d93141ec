"""The CDS5500 bus driver: transactions, polling, calibration, brownout and reconnect handling.

Pure core: the driver takes a transport factory, a :class:`~hopper_core.timebase.Clock` and a
``sleep`` callable; a node (or a test with a manual clock) calls :meth:`ServoBusDriver.step`
periodically and reads :attr:`ServoBusDriver.states`. Every public method returns normally on
bus faults (they land in states and counters) except command validation, which raises
:class:`~hopper_core.errors.CommandError` with a message for the operator.

Recovery behaviour (docs/hardware-io.md):

* at connect the driver times a few READs and takes the adapter's latency (a USB adapter's
  latency timer: up to 16 ms on FTDI by default) from them; each transaction's deadline is the
  wire time of both packets at the configured baud, the servo's return delay, that latency and
  a margin, with a retry budget; corrupted answers and CHECKSUM status bits are counted and
  retried; RANGE/INSTRUCTION are not retried;
* a late answer is never taken for a retry's: input is flushed before a retry, try k of a READ
  asks for k bytes more (its answer has another length), and an answer that completes sooner
  than its wire time after the request is dropped;
* the poll cycle has a budget (``cycle_budget_ratio`` of the poll period): the servos the cycle
  needs at its rate (``every_cycle_roles``) are read every cycle; the others and the slow poll
  fill what is left, earliest due first, and at least one of them runs every
  ``background_min_interval_s``; so a slow adapter slows the background, not the cycle;
* a servo that fails ``offline_after`` poll cycles in a row goes offline and is probed with
  PING every ``offline_probe_s``; when it answers it is configured again before it is used;
* a brownout (RAM back at power-up values without an alarm to explain it) is detected by the
  slow poll and by the check that precedes every command; the configuration is re-applied
  before the command is sent;
* a lost port (TransportError) takes every servo offline; the port is reopened with
  exponential backoff (``reconnect_min_s`` .. ``reconnect_max_s``) and every servo configured
  again.
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from hopper_core.drivers.reconnect import Reconnect
from hopper_core.drivers.servo_config import BusSettings
from hopper_core.errors import (
    CommandError,
    DeviceError,
    DeviceTimeoutError,
    HopperError,
    ProtocolError,
    TransportError,
)
from hopper_core.health import Level as Health
from hopper_core.protocol import cds5500 as p
from hopper_core.protocol import control_table as ct
from hopper_core.protocol.cds5500 import StatusError
from hopper_core.robot import MODE_JOINT, MODE_WHEEL, ServoCalibration, ServoReading
from hopper_core.robot import ServoSetpoint as Command
from hopper_core.timebase import Clock
from hopper_core.transport import Transport, wire_time

NAN = math.nan
SHUTDOWN_ALARMS = StatusError.INPUT_VOLTAGE | StatusError.ANGLE_LIMIT | StatusError.OVERHEATING
_A = ct.ADDR
#: Fast poll: present position, speed, load.
FAST_ADDR, FAST_LEN = _A["present_position"], 6
#: Slow poll: the whole RAM from torque enable to lock.
SLOW_ADDR, SLOW_LEN = ct.RAM_START, _A["lock"] + 1 - ct.RAM_START
#: Pre-command check: RAM from torque enable to deceleration (compliance, goal, speed, accel)
#: and on to the present position, speed and load: the reading just before the write.
CHECK_ADDR, CHECK_LEN = ct.RAM_START, FAST_ADDR + FAST_LEN - ct.RAM_START
#: The EEPROM block the driver keeps: return delay .. alarm shutdown.
EEPROM_ADDR = _A["return_delay"]
EEPROM_LEN = _A["alarm_shutdown"] + 1 - EEPROM_ADDR
_TORQUE = _A["torque_enable"]
_GOAL = _A["goal_position"]
_POSITION = _A["present_position"]
_MAX_TORQUE = _A["max_torque"]
_LIMITS = _A["cw_angle_limit"]
_COMPLIANCE = _A["cw_compliance_margin"]
_ACCEL = _A["acceleration"]
_PUNCH = _A["punch"]
_RETURN_DELAY = _A["return_delay"]
_ID = _A["id"]
# Plain ints for the per-transaction checks (IntFlag arithmetic costs microseconds each).
_CHECKSUM_BIT = int(StatusError.CHECKSUM)
#: Before the first retry after silence: zero bytes that end any frame a servo still waits
#: for. A corrupted LEN byte makes a servo's parser take the next (up to 255) bytes as that
#: frame, retries included. Zeros, not 0xFF: a zero cannot start a header and is no valid
#: LEN, where a 0xFF after a corrupted id would itself be read as a 255-byte LEN.
RESYNC = bytes(255)
_REFUSED_BITS = int(StatusError.RANGE | StatusError.INSTRUCTION)


@dataclass(slots=True)
class Counters:
    transactions: int = 0
    timeouts: int = 0
    checksum_errors: int = 0  # corrupted answers + CHECKSUM status bits
    retries: int = 0
    failures: int = 0  # transactions that exhausted the retry budget
    refused: int = 0  # RANGE/INSTRUCTION answers
    brownouts: int = 0
    reconnects: int = 0
    disconnects: int = 0
    commands_sent: int = 0
    commands_refused: int = 0
    commands_retried: int = 0  # undelivered commands delivered by a later poll cycle
    commands_dropped: int = 0  # undelivered commands given up after command_retry_s
    stale_replies: int = 0  # answers dropped as late (an abandoned try) or foreign
    flushes: int = 0  # input flushed before a retry
    resyncs: int = 0  # 0xFF runs sent before a retry after silence
    cycles: int = 0  # poll cycles (step() while connected)
    over_budget_cycles: int = 0  # cycles whose every-cycle polls alone spent the budget
    deferred_polls: int = 0  # background polls put off to a later cycle for lack of budget
    latency_last_s: float = NAN
    latency_max_s: float = 0.0
    latency_sum_s: float = 0.0

    @property
    def latency_mean_s(self) -> float:
        return self.latency_sum_s / self.transactions if self.transactions else NAN


@dataclass(slots=True)
class _Servo:
    cal: ServoCalibration
    reading: ServoReading
    configured: bool = False
    next_probe: float = 0.0
    torque_wanted: bool = False  # what the operator asked for
    torque_shadow: bool = False  # what we believe register 24 holds
    goal_ticks: int = 512
    speed_word: int = 0
    mode: int = MODE_JOINT
    max_torque_word: int = 1023
    alarm_latched: int = 0
    poll_failures: int = 0  # failed poll cycles in a row
    every_cycle: bool = False  # read every cycle (the cycle needs it at its rate)
    fast_due: float = 0.0  # background servos: when the next fast poll is due
    slow_due: float = 0.0  # when the next slow poll is due
    counters: Counters = field(default_factory=Counters)


class ServoBusDriver:
    """Runs one CDS5500 bus. Construction does no I/O; :meth:`open` starts connecting."""

    def __init__(
        self,
        transport_factory: Callable[[], Transport],
        clock: Clock,
        sleep: Callable[[float], None],
        settings: BusSettings,
        calibrations: Sequence[ServoCalibration],
        *,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if not calibrations:
            raise CommandError("no servos configured")
        self._factory = transport_factory
        self._clock = clock
        self._sleep = sleep
        self.settings = settings
        self._log = log or (lambda _msg: None)
        self._servos: dict[int, _Servo] = {
            c.id: _Servo(
                c,
                ServoReading(c.id, c.name, c.mode),
                mode=c.mode,
                every_cycle=c.role in settings.every_cycle_roles,
            )
            for c in sorted(calibrations, key=lambda c: c.id)
        }
        if not any(s.every_cycle for s in self._servos.values()):
            for s in self._servos.values():  # no cycle roles (a test bench): all at the poll rate
                s.every_cycle = True
        self._transport: Transport | None = None
        self._parser = p.PacketParser()
        self.counters = Counters()
        self.connected = False
        self._wanted_open = False
        self._reconnect = Reconnect(settings.reconnect_min_s, settings.reconnect_max_s)
        self._last_background = -math.inf
        self.last_error = ""
        self._baud = float(ct.baud_from_register(ct.baud_register_for(settings.baud)))
        self._read_frames: dict[tuple[int, int, int], bytes] = {}
        #: Adapter latency measured at connect: least and worst excess over the wire time, s
        #: (NaN until measured; 0 when ``measure_latency`` is off).
        self.latency_floor_s = NAN
        self.latency_worst_s = NAN
        #: What the transport did about the adapter's latency at open.
        self.link_info = ""
        self._dirty = False  # a try failed: flush the input before the next request
        #: Commands the bus failed to deliver, per servo (a newer one replaces it), and since
        #: when: sent again at each poll cycle for command_retry_s (a stop must not be lost to
        #: one servo that missed its answer).
        self._undelivered: dict[int, Command] = {}
        self._undelivered_since = NAN
        self._heard = False  # the last await read any byte at all
        #: Every servo's reading just before a command's write and, where the command changed
        #: a wheel's speed, just after it (copies, oldest first; :meth:`take_command_readings`).
        self._command_readings: list[list[ServoReading]] = []

    # ----- public state ---------------------------------------------------------------------
    @property
    def ids(self) -> list[int]:
        return list(self._servos)

    @property
    def states(self) -> list[ServoReading]:
        """Latest reading of every configured servo, sorted by id."""
        return [s.reading for s in self._servos.values()]

    def take_command_readings(self) -> list[list[ServoReading]]:
        """The readings the last commands took around their writes, to publish before the next
        poll's: a consumer that integrates a wheel's speed over the readings' stamps (the
        cycle's charge) then has a reading on each side of the step. Without them a poll gap
        over the write (a stalled process) is bridged by a trapezoid that halves the turn."""
        taken, self._command_readings = self._command_readings, []
        return taken

    def servo_counters(self, servo_id: int) -> Counters:
        return self._servos[servo_id].counters

    def health(self) -> tuple[Health, str]:
        if not self.connected:
            return Health.ERROR, f"bus disconnected: {self.last_error or 'not open'}"
        offline = [s.cal.name for s in self._servos.values() if not s.reading.online]
        if len(offline) == len(self._servos):
            return Health.ERROR, "no servo answers"
        alarms = [
            f"{s.cal.name}: {p.describe_error(s.reading.error)}"
            for s in self._servos.values()
            if s.reading.error
        ]
        if offline or alarms:
            parts = ([f"offline: {', '.join(offline)}"] if offline else []) + alarms
            return Health.WARN, "; ".join(parts)
        return Health.OK, "all servos online"

    # ----- lifecycle ------------------------------------------------------------------------
    def open(self) -> None:
        """Start connecting (now, then with backoff until it works)."""
        self._wanted_open = True
        now = self._clock.monotonic()
        self._reconnect.at(now)
        self._try_connect(now)

    def close(self, torque_off: bool = True) -> None:
        """Free every servo (one broadcast WRITE) and release the port."""
        self._wanted_open = False
        if self._transport is not None and self.connected and torque_off:
            try:
                self._transport.write(p.write(p.BROADCAST_ID, _TORQUE, [0]))
                for s in self._servos.values():
                    s.torque_shadow = s.torque_wanted = False
                    s.reading.torque_enabled = False
            except HopperError as e:
                self._log(f"torque off on close failed: {e}")
        self._drop_transport()
        self.connected = False
        for s in self._servos.values():
            s.reading.online = False
            s.configured = False

    def _drop_transport(self) -> None:
        if self._transport is not None:
            with contextlib.suppress(HopperError):
                self._transport.close()
        self._transport = None

    def _lost(self, now: float, err: Exception) -> None:
        if self.connected:
            self.counters.disconnects += 1
            self._log(f"servo bus lost: {err}")
        self.last_error = str(err)
        self.connected = False
        self._drop_transport()
        for s in self._servos.values():
            s.reading.online = False
            s.configured = False
        self._reconnect.failed(now)

    def _try_connect(self, now: float) -> None:
        t, why = self._reconnect.open(self._factory, self.settings.port, now)
        if t is None:
            self.last_error = why
            return
        self._transport = t
        self._parser.reset()
        self._dirty = False
        self.link_info = t.describe_link()
        self._log(f"servo bus {self.settings.port} open: {self.link_info}")
        # another adapter may be behind the path now: measure its latency again
        self.latency_floor_s = self.latency_worst_s = NAN if self.settings.measure_latency else 0.0
        was_lost = self.counters.disconnects > 0
        self.connected = True
        self.last_error = ""
        if was_lost:
            self.counters.reconnects += 1
            self._log("servo bus reconnected")
        try:
            for s in self._servos.values():
                self._bring_up(s, now)
        except TransportError as e:
            self._lost(now, e)

    # ----- the periodic step --------------------------------------------------------------
    def step(self) -> None:
        """One poll cycle: reconnect/probe as due, then the polls in priority order.

        The every-cycle servos are read each cycle (their slow poll, when due, replaces the
        fast one: the RAM block holds position, speed and load too); then the background
        (fast polls of the other servos, due each cycle, and slow polls, one servo per
        ``slow_period_s / N``) runs earliest due first while the cycle budget lasts, and one of
        it at least every ``background_min_interval_s`` whatever the budget.
        """
        now = self._clock.monotonic()
        if not self.connected:
            if self._wanted_open and now >= self._reconnect.due:
                self._try_connect(now)
            if not self.connected:
                return
        self.counters.cycles += 1
        budget_end = now + self.settings.cycle_budget_s
        try:
            self._deliver_undelivered(now)
            for s in self._servos.values():
                if not s.configured and now >= s.next_probe:
                    self._bring_up(s, now)
            for s in self._servos.values():
                if s.configured and s.every_cycle:
                    if now >= s.slow_due:
                        self._slow_poll(s, now)
                    else:
                        self._fast_poll(s)
            if self._clock.monotonic() >= budget_end:
                self.counters.over_budget_cycles += 1
            self._background(now, budget_end)
        except TransportError as e:
            self._lost(self._clock.monotonic(), e)

    def _background(self, now: float, budget_end: float) -> None:
        """Background polls, earliest due first, within the budget (one at least per interval)."""
        due: list[tuple[float, int, bool]] = []  # (due time, id, slow?)
        for s in self._servos.values():
            if not s.configured:
                continue
            if now >= s.slow_due:
                due.append((s.slow_due, s.cal.id, True))
            elif not s.every_cycle and now >= s.fast_due:
                due.append((s.fast_due, s.cal.id, False))
        due.sort()
        forced = now - self._last_background >= self.settings.background_min_interval_s
        for k, (_, sid, slow) in enumerate(due):
            s = self._servos[sid]
            t = self._clock.monotonic()
            cost = self._expected_s(8, 6 + (SLOW_LEN if slow else FAST_LEN), s)
            if t + cost > budget_end and not forced:
                self.counters.deferred_polls += len(due) - k
                return
            forced = False
            self._last_background = t
            if slow:
                self._slow_poll(s, now)
            else:
                self._fast_poll(s)
                s.fast_due = now + self.settings.poll_period_s * 0.5  # due next cycle

    # ----- transactions ---------------------------------------------------------------------
    def _return_delay_s(self, s: _Servo | None) -> float:
        return (s.cal.return_delay_us if s is not None and s.configured else 500) * 1e-6

    def latency_allowance_s(self) -> float:
        """What a reply deadline allows over the wire time and return delay, s: the measured
        worst adapter latency + margin (the probe wait while unmeasured)."""
        worst = self.latency_worst_s
        if math.isnan(worst):
            return self.settings.latency_probe_s
        st = self.settings
        return worst + max(st.latency_margin_s, st.latency_margin_ratio * worst)

    def _deadline(self, tx_len: int, rx_len: int, s: _Servo | None) -> float:
        wire = wire_time(tx_len + rx_len, self._baud)
        return wire + self._return_delay_s(s) + self.latency_allowance_s()

    def _expected_s(self, tx_len: int, rx_len: int, s: _Servo | None) -> float:
        """How long a transaction should take (the cycle budget's unit), s."""
        floor = self.latency_worst_s if math.isfinite(self.latency_worst_s) else 0.0
        return wire_time(tx_len + rx_len, self._baud) + self._return_delay_s(s) + floor

    def _earliest_s(self, tx_len: int, rx_len: int) -> float:
        """No answer to this request can complete sooner after it than its wire time, s.

        Not the return delay (a WRITE of it is answered with the new one), and not the
        measured latency: on a loaded host that is scheduling delay, not a property of the
        link, and an answer that beats it is still this request's.
        """
        return 0.9 * wire_time(tx_len + rx_len, self._baud)

    def transact(self, servo_id: int, frame: bytes, reply_params: int | None) -> p.Packet | None:
        """Send ``frame``; if ``reply_params`` is not None, wait for that servo's status.

        Retries timeouts and corrupted answers up to the budget; raises DeviceTimeoutError
        when the budget is spent, a typed ServoStatusError on RANGE/INSTRUCTION, and
        TransportError when the port is gone.
        """
        return self._transact(servo_id, (frame,), (reply_params,))

    def _transact(
        self,
        servo_id: int,
        frames: tuple[bytes, ...],
        reply_params: tuple[int | None, ...],
        tries: int | None = None,
    ) -> p.Packet | None:
        """:meth:`transact` with a request (and answer length) per try, cycling."""
        t = self._transport
        if t is None:
            raise TransportError("servo bus not open")
        s = self._servos.get(servo_id)
        c = s.counters if s is not None else Counters()
        last: HopperError | None = None
        resynced = False
        for attempt in range(self.settings.retries + 1 if tries is None else tries):
            frame = frames[attempt % len(frames)]
            n_params = reply_params[attempt % len(reply_params)]
            if attempt:
                self.counters.retries += 1
                c.retries += 1
            if attempt and not self._heard and not resynced:
                resynced = True  # silence: a servo may still be reading a long bad frame
                self.counters.resyncs += 1
                t.write(RESYNC)
            if self._dirty:  # a late answer to a failed try must not meet this request
                self._dirty = False
                self.counters.flushes += 1
                t.discard_input()
                self._parser.reset()
            start = self._clock.monotonic()
            self.counters.transactions += 1
            c.transactions += 1
            t.write(frame)
            if n_params is None:
                return None
            rx_len = 6 + n_params
            try:
                pkt = self._await(
                    servo_id,
                    n_params,
                    start + self._deadline(len(frame), rx_len, s),
                    start + self._earliest_s(len(frame), rx_len),
                )
            except (DeviceTimeoutError, ProtocolError) as e:
                if isinstance(e, DeviceTimeoutError):
                    self.counters.timeouts += 1
                    c.timeouts += 1
                else:
                    self.counters.checksum_errors += 1
                    c.checksum_errors += 1
                self._dirty = True  # a late answer to this try must not meet the next request
                last = e
                continue
            latency = self._clock.monotonic() - start
            for k in (self.counters, c):
                k.latency_last_s = latency
                k.latency_max_s = max(k.latency_max_s, latency)
                k.latency_sum_s += latency
            if pkt.code & _CHECKSUM_BIT:
                self.counters.checksum_errors += 1
                c.checksum_errors += 1
                last = p.status_error_for(servo_id, pkt.error, "servo saw a corrupted request")
                continue
            if pkt.code & _REFUSED_BITS:
                self.counters.refused += 1
                raise p.status_error_for(servo_id, pkt.error, f"request {frame.hex(' ')}")
            return pkt
        self.counters.failures += 1
        c.failures += 1
        assert last is not None
        if isinstance(last, DeviceTimeoutError):
            raise DeviceTimeoutError(
                f"servo {servo_id}: no valid answer after {attempt + 1} tries ({last})"
            ) from last
        raise DeviceTimeoutError(f"servo {servo_id}: {last}") from last

    def _await(self, servo_id: int, n_params: int, deadline: float, earliest: float) -> p.Packet:
        """This request's status by ``deadline``; what completes before ``earliest`` is stale."""
        t = self._transport
        assert t is not None
        self._parser.max_length = n_params + 2
        bad_before = self._parser.checksum_errors
        self._heard = False
        drained = False
        while True:
            remaining = deadline - self._clock.monotonic()
            if remaining <= 0.0 and not drained:
                # Once more without waiting: a reader woken late (a loaded host) finds an
                # answer that came in time waiting in the OS buffer; it is not a timeout.
                drained = True
                remaining = 0.0
            elif remaining <= 0.0:
                for pkt in self._parser.flush():
                    if pkt.id == servo_id and len(pkt.params) == n_params:
                        return pkt
                    self.counters.stale_replies += 1
                if self._parser.checksum_errors > bad_before:
                    raise ProtocolError(f"servo {servo_id}: corrupted answer")
                raise DeviceTimeoutError(
                    f"servo {servo_id}: no answer within the wire time + "
                    f"{self.latency_allowance_s() * 1e3:.1f} ms"
                )
            data = t.read(64, remaining)
            if not data:
                continue
            self._heard = True
            fresh = self._clock.monotonic() >= earliest
            found: p.Packet | None = None
            for pkt in self._parser.feed(data):
                # of several in one read, the last is the newest: an earlier one is a late
                # answer to an abandoned try (or another servo's), never this request's
                if fresh and pkt.id == servo_id and len(pkt.params) == n_params:
                    if found is not None:
                        self.counters.stale_replies += 1
                    found = pkt
                else:
                    self.counters.stale_replies += 1
            if found is not None:
                return found

    def _read_frame(self, servo_id: int, address: int, length: int) -> bytes:
        key = (servo_id, address, length)
        frame = self._read_frames.get(key)
        if frame is None:  # the polls repeat a handful of requests: frame each once
            frame = self._read_frames[key] = p.read(servo_id, address, length)
        return frame

    def read(self, servo_id: int, address: int, length: int) -> tuple[bytes, int]:
        """READ; returns (data, status error byte).

        Try k asks for k bytes more where the table has them, so the late answer to an earlier
        try (shorter) can never be taken for a later one's.
        """
        extra = max(0, min(self.settings.retries, ct.TABLE_SIZE - address - length))
        lengths = tuple(length + k for k in range(extra + 1))
        frames = tuple(self._read_frame(servo_id, address, n) for n in lengths)
        pkt = self._transact(servo_id, frames, lengths)
        assert pkt is not None
        return pkt.params[:length], pkt.error

    def ping(self, servo_id: int, tries: int | None = None) -> None:
        """Is it there? PING, retried as READs of its id (1, 2 bytes): distinct answers."""
        frames = (p.ping(servo_id), *(self._read_frame(servo_id, _ID, n) for n in (1, 2)))
        self._transact(servo_id, frames, (0, 1, 2), tries)

    def write(self, servo_id: int, address: int, data: bytes) -> int:
        """WRITE with status (level 2); returns the status error byte."""
        pkt = self.transact(servo_id, p.write(servo_id, address, data), 0)
        return pkt.error if pkt is not None else 0

    # ----- configuration ------------------------------------------------------------------
    def _bring_up(self, s: _Servo, now: float) -> None:
        """PING and configure one servo; on silence, schedule the next probe."""
        s.next_probe = now + self.settings.offline_probe_s
        try:
            # until the adapter's latency is known a probe waits long: one try, not three
            unmeasured = math.isnan(self.latency_worst_s)
            self.ping(s.cal.id, tries=1 if unmeasured else None)
            if unmeasured:
                self._measure_latency(s)
            self._configure(s)
        except (DeviceTimeoutError, DeviceError) as e:
            if s.reading.online:
                self._log(f"servo {s.cal.name} ({s.cal.id}) offline: {e}")
            s.reading.online = False
            s.configured = False
            return
        s.configured = True
        s.reading.online = True
        s.poll_failures = 0
        t = self._clock.monotonic()
        s.fast_due = t
        # stagger the slow polls over the slow period (by position in the table)
        k = list(self._servos).index(s.cal.id)
        s.slow_due = t + self.settings.slow_period_s * k / len(self._servos)
        self._log(f"servo {s.cal.name} ({s.cal.id}) configured")

    def _measure_latency(self, s: _Servo) -> None:
        """Time ``latency_samples`` READs of the return delay; the excess is the adapter's.

        Excess = round trip - wire time of both packets - the servo's return delay (read in
        the same answer). The least is the floor (logged, in diagnostics); the worst sizes the
        deadlines.
        """
        sid = s.cal.id
        frame = self._read_frame(sid, _RETURN_DELAY, 1)
        excess: list[float] = []
        for _ in range(self.settings.latency_samples):
            start = self._clock.monotonic()
            try:
                pkt = self._transact(sid, (frame,), (1,), tries=1)
            except (DeviceTimeoutError, DeviceError):
                continue
            assert pkt is not None
            rtt = self._clock.monotonic() - start
            wire = wire_time(len(frame) + 7, self._baud) + pkt.params[0] * 2e-6
            excess.append(max(0.0, rtt - wire))
        if not excess:
            raise DeviceTimeoutError(f"servo {sid}: no answer while timing the adapter latency")
        self.latency_floor_s, self.latency_worst_s = min(excess), max(excess)
        wire = wire_time(8 + 12, self._baud)
        self._log(
            f"servo bus latency floor {self.latency_floor_s * 1e3:.2f} ms (worst of "
            f"{len(excess)}: {self.latency_worst_s * 1e3:.2f} ms) over a fast poll's wire time "
            f"of {wire * 1e3:.2f} ms; reply deadline = wire time + return delay + "
            f"{self.latency_allowance_s() * 1e3:.2f} ms; {self.link_info}"
        )

    def _configure(self, s: _Servo) -> None:
        sid = s.cal.id
        data, _ = self.read(sid, EEPROM_ADDR, EEPROM_LEN)
        want = s.cal.eeprom_image()
        if s.mode != s.cal.mode:
            want.update(_limit_bytes(s.cal, s.mode))
        current = {EEPROM_ADDR + i: b for i, b in enumerate(data)}
        if any(current[a] != v for a, v in want.items()):
            block = bytes(
                want.get(a, current[a]) for a in range(EEPROM_ADDR, EEPROM_ADDR + EEPROM_LEN)
            )
            self.write(sid, EEPROM_ADDR, block)
            self._after_eeprom_write(sid)
        s.max_torque_word = round(s.cal.max_torque * 1023)
        self._apply_ram(s)

    def _after_eeprom_write(self, servo_id: int) -> None:
        """Wait out a possible deaf period after an EEPROM write, then PING until it answers.

        The CDS5500's EEPROM write time is not documented (docs/hardware-io.md). A servo that
        still commits would miss the broadcasts that follow (SYNC_WRITE has no status), so a
        command would be lost silently; the PING, with the retry budget, makes a longer deaf
        period a retry, and one beyond the budget a DeviceTimeoutError instead of a lost write.
        """
        self._sleep(self.settings.eeprom_write_s)
        self.ping(servo_id)

    def _apply_ram(self, s: _Servo) -> None:
        """Write the RAM settings, the goal (= where the servo is, unless commanded) and torque."""
        sid = s.cal.id
        ram = s.cal.ram_image()
        self.write(sid, _COMPLIANCE, bytes(ram[a] for a in range(_COMPLIANCE, _COMPLIANCE + 4)))
        self.write(sid, _ACCEL, bytes((ram[_ACCEL], ram[_ACCEL + 1])))
        self.write(sid, _PUNCH, bytes((ram[_PUNCH], ram[_PUNCH + 1])))
        if not s.torque_wanted:
            pos, _ = self.read(sid, _POSITION, 2)
            s.goal_ticks = p.from_u16(pos)
            if s.mode == MODE_WHEEL:
                s.speed_word = 0
        self.write(sid, _GOAL, p.u16(s.goal_ticks) + p.u16(s.speed_word))
        self.write(sid, _TORQUE, bytes((1 if s.torque_wanted else 0,)))
        s.torque_shadow = s.torque_wanted
        s.reading.torque_enabled = s.torque_wanted
        s.alarm_latched = 0

    def _ram_matches(self, s: _Servo, block: bytes, error: int) -> bool:
        """Does RAM 24.. (at least 12 bytes) hold what we wrote? Alarms explain torque off."""
        ram = s.cal.ram_image()
        checked = (*range(_COMPLIANCE, _COMPLIANCE + 4), _ACCEL, _ACCEL + 1)
        if any(block[a - CHECK_ADDR] != ram[a] for a in checked):
            return False
        if s.torque_shadow and block[_TORQUE - CHECK_ADDR] == 0:
            if error & SHUTDOWN_ALARMS:
                s.alarm_latched = error & SHUTDOWN_ALARMS
                s.torque_shadow = False  # the servo freed itself; clear_errors re-enables
                s.reading.torque_enabled = False
                self._log(f"servo {s.cal.name}: alarm {p.describe_error(error)}, torque off")
                return True
            return False
        return True

    def _check_brownout(self, s: _Servo, block: bytes, error: int) -> None:
        if self._ram_matches(s, block, error):
            return
        s.counters.brownouts += 1
        self.counters.brownouts += 1
        self._log(
            f"servo {s.cal.name} ({s.cal.id}): RAM lost (brownout), re-applying configuration"
        )
        self._apply_ram(s)

    # ----- polling --------------------------------------------------------------------------
    def _offline(self, s: _Servo, err: Exception) -> None:
        s.poll_failures = 0
        if s.reading.online:
            self._log(f"servo {s.cal.name} ({s.cal.id}) offline: {err}")
        s.reading.online = False
        s.configured = False
        s.next_probe = self._clock.monotonic() + self.settings.offline_probe_s

    def _poll_failed(self, s: _Servo, err: Exception) -> None:
        # A noisy bus loses a poll now and then: offline only after ``offline_after`` failed
        # cycles in a row (the reading's stamp shows how old its values are).
        s.poll_failures += 1
        if s.poll_failures >= self.settings.offline_after:
            self._offline(s, err)

    def _poll_read(self, s: _Servo, address: int, length: int) -> tuple[bytes, int] | None:
        """A poll's READ of ``s``; None, counted as a failed poll, when it fails."""
        try:
            answer = self.read(s.cal.id, address, length)
        except (DeviceTimeoutError, DeviceError) as e:
            self._poll_failed(s, e)
            return None
        s.poll_failures = 0
        return answer

    def _fast_poll(self, s: _Servo) -> None:
        answer = self._poll_read(s, FAST_ADDR, FAST_LEN)
        if answer is not None:
            self._update_fast(s, *answer, self._clock.monotonic())

    def _update_fast(self, s: _Servo, data: bytes, error: int, stamp: float) -> None:
        r = s.reading
        raw_pos = p.from_u16(data, 0)
        speed = ct.signed_from_direction(p.from_u16(data, 2))
        load = ct.signed_from_direction(p.from_u16(data, 4))
        r.raw_position = raw_pos
        r.position = s.cal.ticks_to_joint(raw_pos) if s.mode == MODE_JOINT else NAN
        r.velocity = ct.speed_units_to_rad_s(speed) * s.cal.direction
        r.load = load / 1023.0 * s.cal.direction
        r.moving = speed != 0
        r.error = error
        r.mode = s.mode
        r.stamp = stamp
        r.online = True

    def _slow_poll(self, s: _Servo, cycle_start: float) -> None:
        """The RAM block 24..47 (also position, speed, load); a failure counts as a poll's."""
        period = self.settings.slow_period_s
        s.slow_due = max(s.slow_due + period, cycle_start + period / 2)  # no burst when late
        answer = self._poll_read(s, SLOW_ADDR, SLOW_LEN)
        if answer is None:
            return
        block, error = answer
        now = self._clock.monotonic()
        s.fast_due = cycle_start + self.settings.poll_period_s * 0.5
        base = SLOW_ADDR
        self._update_fast(s, block[FAST_ADDR - base : FAST_ADDR - base + FAST_LEN], error, now)
        r = s.reading
        r.voltage = block[_A["present_voltage"] - base] / 10.0
        r.temperature = float(block[_A["present_temperature"] - base])
        r.moving = block[_A["moving"] - base] == 1
        r.slow_stamp = now
        try:
            self._check_brownout(s, block, error)
        except (DeviceTimeoutError, DeviceError) as e:
            self._offline(s, e)

    # ----- commands -------------------------------------------------------------------------
    def validate(self, commands: Iterable[Command]) -> list[Command]:
        """Refuse (CommandError, with the reason) a batch with any bad command in it."""
        batch = list(commands)
        seen: set[int] = set()
        for c in batch:
            s = self._servos.get(c.id)
            if s is None:
                raise CommandError(f"servo id {c.id} is not configured (known: {self.ids})")
            if c.id in seen:
                raise CommandError(f"servo id {c.id} appears twice in one command")
            seen.add(c.id)
            s.cal.check(c)
        return batch

    def apply(self, commands: Iterable[Command]) -> None:
        """Validate, check every target's RAM (re-applying after a brownout), then send.

        Goals and speeds of all servos go out in one SYNC_WRITE. Raises CommandError on a bad
        command (nothing sent), DeviceError when the bus is down (nothing sent), when a target
        is offline (its command dropped, the others' sent) or when one missed its answer (the
        others' sent, its command sent again at each poll cycle for ``command_retry_s``).
        """
        try:
            batch = self.validate(commands)
        except CommandError:
            self.counters.commands_refused += 1
            raise
        if not batch:
            return
        if not self.connected:
            self.counters.commands_refused += 1
            raise DeviceError(f"servo bus disconnected ({self.last_error}); command dropped")
        offline = [c.id for c in batch if not self._servos[c.id].configured]
        online = [c for c in batch if c.id not in offline]
        if not online:
            self.counters.commands_refused += 1
            raise DeviceError(f"servo(s) {offline} offline; command dropped")
        # What an earlier command left undelivered goes out with it (this batch's wins); an
        # offline servo's command is dropped, the others' still go (a screw's stop among them).
        pending = {**self._undelivered, **{c.id: c for c in online}}
        try:
            try:
                self._send(list(pending.values()))
                failed: dict[int, Command] = {}
            except (DeviceTimeoutError, DeviceError):
                # One servo that missed its answer must not hold back the others' commands (a
                # screw's stop): each alone, and what still fails is kept for the next cycle.
                failed = self._send_each(pending)
        except TransportError as e:
            self._lost(self._clock.monotonic(), e)
            raise DeviceError(f"servo bus lost while commanding: {e}") from e
        self._keep_undelivered(failed)
        self.counters.commands_sent += 1
        if offline:
            self.counters.commands_refused += 1
            raise DeviceError(
                f"servo(s) {offline} offline; their command dropped, the others' sent"
                + (
                    f"; servo(s) {sorted(failed)} failed, sent again at each cycle"
                    if failed
                    else ""
                )
            )
        if failed:
            raise DeviceError(
                f"command failed for servo(s) {sorted(failed)}: {self.last_error} "
                "(sent again at each poll cycle)"
            )

    def _send_each(self, pending: dict[int, Command]) -> dict[int, Command]:
        """Send each command alone; the ones the bus failed to deliver (TransportError: out)."""
        failed = {}
        for cid, c in pending.items():
            try:
                self._send([c])
            except (DeviceTimeoutError, DeviceError) as e:
                self.last_error = str(e)
                failed[cid] = c
        return failed

    def _keep_undelivered(self, failed: dict[int, Command]) -> None:
        if failed and not self._undelivered:
            self._undelivered_since = self._clock.monotonic()
        self._undelivered = failed

    def _deliver_undelivered(self, now: float) -> None:
        """Send again what the bus failed to deliver, until it is delivered or too old."""
        if not self._undelivered:
            return
        if now - self._undelivered_since > self.settings.command_retry_s:
            ids = sorted(self._undelivered)
            self.counters.commands_dropped += 1
            self._undelivered = {}
            self._log(
                f"servo command for {ids} dropped: not delivered within "
                f"{self.settings.command_retry_s:.1f} s"
            )
            return
        reachable = {k: c for k, c in self._undelivered.items() if self._servos[k].configured}
        failed = self._send_each(reachable)
        delivered = sorted(set(reachable) - set(failed))
        self._undelivered = {k: c for k, c in self._undelivered.items() if k not in delivered}
        if delivered:
            self.counters.commands_retried += 1
            self._log(f"servo command for {delivered} delivered on a later cycle")

    def _send(self, batch: list[Command]) -> None:
        # What each wheel was driven at before this batch (its speed word and torque).
        before = {
            c.id: (self._servos[c.id].speed_word, self._servos[c.id].torque_wanted) for c in batch
        }
        for c in batch:
            s = self._servos[c.id]
            block, error = self.read(c.id, CHECK_ADDR, CHECK_LEN)
            fast = block[FAST_ADDR - CHECK_ADDR :]
            self._update_fast(s, fast, error, self._clock.monotonic())
            self._check_brownout(s, block, error)
            if c.mode != s.mode:
                s.mode = c.mode
                self._set_mode(s)
            if not math.isnan(c.torque_limit):
                word = round(c.torque_limit * s.cal.max_torque * 1023)
                if word != s.max_torque_word:
                    self.write(c.id, _MAX_TORQUE, p.u16(word))  # EEPROM on the CDS (no RAM limit)
                    self._after_eeprom_write(c.id)
                    s.max_torque_word = word
        # torque off first, so a freed servo never moves to the new goal
        off = [c for c in batch if not c.torque_enable and self._servos[c.id].torque_shadow]
        if off:
            self._sync(_TORQUE, [(c.id, b"\x00") for c in off])
        items: list[tuple[int, bytes]] = []
        for c in batch:
            s = self._servos[c.id]
            s.torque_wanted = c.torque_enable
            if not c.torque_enable:
                continue
            if c.mode == MODE_JOINT:
                s.goal_ticks = s.cal.joint_to_ticks(c.goal)
                s.speed_word = ct.rad_s_to_speed_units(c.speed) if c.speed > 0.0 else 0
            else:
                v = max(-s.cal.max_speed, min(s.cal.max_speed, c.goal)) * s.cal.direction
                units = ct.rad_s_to_speed_units(v)
                # bit 10 = CW = negative raw direction
                s.speed_word = units | (ct.DIRECTION_BIT if v < 0 and units else 0)
            items.append((c.id, p.u16(s.goal_ticks) + p.u16(s.speed_word)))
        # Wheels whose drive this batch changes (speed, or torque on/off): a step in their speed.
        wheels = [
            s
            for c in batch
            if (s := self._servos[c.id]).mode == MODE_WHEEL
            and (s.speed_word, s.torque_wanted) != before[c.id]
        ]
        if wheels:
            self._command_readings.append(self._snapshot())
        if items:
            self._sync(_GOAL, items)
        on = [c for c in batch if c.torque_enable and not self._servos[c.id].torque_shadow]
        if on:
            self._sync(_TORQUE, [(c.id, b"\x01") for c in on])
        for c in batch:
            s = self._servos[c.id]
            s.torque_shadow = c.torque_enable
            s.reading.torque_enabled = c.torque_enable
        for s in wheels:  # the step's other side, before anything else can run
            self._fast_poll(s)
        if wheels:
            self._command_readings.append(self._snapshot())

    def _snapshot(self) -> list[ServoReading]:
        return [copy.copy(s.reading) for s in self._servos.values()]

    def _sync(self, address: int, items: list[tuple[int, bytes]]) -> None:
        self.transact(p.BROADCAST_ID, p.sync_write(address, len(items[0][1]), items), None)

    def _set_mode(self, s: _Servo) -> None:
        limits = _limit_bytes(s.cal, s.mode)
        self.write(s.cal.id, _LIMITS, bytes(limits[a] for a in range(_LIMITS, _LIMITS + 4)))
        self._after_eeprom_write(s.cal.id)
        s.reading.mode = s.mode
        if s.mode == MODE_WHEEL:
            s.speed_word = 0

    # ----- services -------------------------------------------------------------------------
    def _targets(self, ids: Sequence[int]) -> list[_Servo]:
        unknown = [i for i in ids if i not in self._servos]
        if unknown:
            raise CommandError(f"servo id(s) {unknown} not configured (known: {self.ids})")
        return [self._servos[i] for i in ids] if ids else list(self._servos.values())

    def set_torque(self, ids: Sequence[int], enable: bool) -> None:
        """Enable/disable torque (empty ids = all). Raises CommandError/DeviceError."""
        targets = self._targets(ids)
        if not self.connected:
            raise DeviceError("servo bus disconnected")
        failed = []
        for s in targets:
            try:
                if enable and not s.torque_shadow:
                    pos, _ = self.read(s.cal.id, _POSITION, 2)
                    if s.mode == MODE_JOINT:
                        s.goal_ticks = p.from_u16(pos)
                        self.write(s.cal.id, _GOAL, p.u16(s.goal_ticks))
                self.write(s.cal.id, _TORQUE, bytes((1 if enable else 0,)))
                s.torque_wanted = s.torque_shadow = enable
                s.reading.torque_enabled = enable
            except (DeviceTimeoutError, DeviceError) as e:
                failed.append(f"{s.cal.name}: {e}")
            except TransportError as e:
                self._lost(self._clock.monotonic(), e)
                raise DeviceError(f"servo bus lost: {e}") from e
        if failed:
            raise DeviceError("; ".join(failed))

    def clear_errors(self, ids: Sequence[int]) -> None:
        """Clear latched alarms (rewrite torque enable as wanted) and the error counters."""
        targets = self._targets(ids)
        for s in targets:
            s.counters = Counters()
            s.alarm_latched = 0
            s.reading.error = 0
            if s.configured and self.connected:
                try:
                    self.write(s.cal.id, _TORQUE, bytes((1 if s.torque_wanted else 0,)))
                    s.torque_shadow = s.torque_wanted
                    s.reading.torque_enabled = s.torque_wanted
                except (DeviceTimeoutError, DeviceError) as e:
                    raise DeviceError(f"{s.cal.name}: {e}") from e
                except TransportError as e:
                    self._lost(self._clock.monotonic(), e)
                    raise DeviceError(f"servo bus lost: {e}") from e
        if not ids:
            keep = (self.counters.reconnects, self.counters.disconnects)
            self.counters = Counters()
            self.counters.reconnects, self.counters.disconnects = keep


def _limit_bytes(cal: ServoCalibration, mode: int) -> dict[int, int]:
    cw, ccw = cal.angle_limit_ticks(mode)
    return {
        _LIMITS: cw & 0xFF,
        _LIMITS + 1: cw >> 8,
        _LIMITS + 2: ccw & 0xFF,
        _LIMITS + 3: ccw >> 8,
    }
