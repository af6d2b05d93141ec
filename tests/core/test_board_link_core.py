"""The board link driver against both boards: the Python emulator and the real firmware.

``emulator``: in process on a manual clock. ``firmware``: the board firmware in simavr on a real
pty through pyserial, in real time (src/hopper_firmware; fails, never skips, when not built).
The same tests run against both, so the emulator and the firmware cannot disagree.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from hopper_core.cli.realtime import SystemClock
from hopper_core.cycle.machine import ErrorCode
from hopper_core.devices.board import BoardEmulator, HibState, WakeCause
from hopper_core.devices.firmware import FirmwareBoard
from hopper_core.devices.loopback import EmulatorTransport
from hopper_core.devices.servo_bus import ServoBusEmulator
from hopper_core.drivers.board_link import (
    WAKE_MARGIN_S,
    BoardLinkDriver,
    BoardRefusedError,
    LinkSettings,
    LinkState,
    TunnelTransport,
    hibernate_answer,
)
from hopper_core.drivers.servo_bus import ServoBusDriver
from hopper_core.drivers.servo_config import BusSettings
from hopper_core.errors import (
    CommandError,
    ConfigError,
    DeviceError,
    DeviceTimeoutError,
    HopperError,
)
from hopper_core.protocol.hopperlink import AckStatus, MsgType
from hopper_core.robot import ADC_CHANNELS, ServoCalibration, ServoSetpoint, WakeSettings
from hopper_core.robot import DigitalInput as DI  # noqa: N817
from hopper_core.robot import DigitalOutput as DO  # noqa: N817
from hopper_core.timebase import ManualClock
from hopper_core.transport import SerialTransport

OUTPUTS_ACK_BODY = 4 + 3 + 4  # header, acked_seq + status, outputs u32


class Rig:
    """The Python board emulator, in process on a manual clock."""

    latency_margin_s = 0.01

    def __init__(self, servo_ids: list[int] | None = None) -> None:
        self.clock = ManualClock(10.0)
        bus = ServoBusEmulator(servo_ids, random.Random(1), start_time=10.0) if servo_ids else None
        self.board = BoardEmulator(random.Random(2), start_time=10.0, servo_bus=bus)
        self.transport = EmulatorTransport(self.board, self.clock)
        self.log: list[str] = []
        self.sleep: Callable[[float], None] = self.clock.advance
        self.link = BoardLinkDriver(
            lambda: self.transport,
            self.clock,
            self.sleep,
            LinkSettings(port="emu"),
            log=self.log.append,
        )

    def close(self) -> None:
        self.link.close()

    def connect(self) -> None:
        """Open the link and step it until the handshake is done (bounded)."""
        self.link.open()
        self.run(0.2)
        for _ in range(10):  # a loaded machine: the HELLO is repeated every 0.2 s
            if self.link.state is LinkState.UP:
                return
            self.run(0.2)

    def run(self, seconds: float, period: float = 0.01) -> None:
        end = self.clock.monotonic() + seconds
        while self.clock.monotonic() < end:
            self.link.step()
            self.sleep(period)

    def run_board_seconds(self, seconds: float) -> None:
        """Let ``seconds`` pass on the board's clock and the host's, stepping the link."""
        self.run(seconds)

    def host_silence(self, seconds: float) -> None:
        """Time passes without the host sending (nor reading) anything."""
        self.clock.advance(seconds)
        self.board.poll(self.clock.monotonic())

    def outputs_become(self, predicate: Callable[[int], bool]) -> bool:
        return predicate(self.board.outputs)

    def mute(self, on: bool) -> None:
        self.board.faults.mute = on

    def corrupt(self, rate: float) -> None:
        self.board.faults.corruption_rate = rate

    def drop_next_outputs_ack(self) -> None:
        original = self.board._ack
        dropped: list[int] = []

        def drop_first(
            seq: int, status: int, payload: bytes, t: float
        ) -> list[tuple[float, bytes]]:
            if not dropped and payload:
                dropped.append(seq)
                original(seq, status, payload, t)
                return []
            return original(seq, status, payload, t)

        self.board._ack = drop_first  # type: ignore[method-assign]

    def commands_executed(self) -> int:
        return self.board.commands_executed

    def debug_state(self) -> str:
        return f"board outputs {self.board.outputs:#x}, link up {self.board.link_up}"

    def unplug(self, on: bool) -> None:
        self.transport.unplugged = on

    def reset_board(self) -> None:
        self.board.reset(self.clock.monotonic())


class FirmwareRig(Rig):
    """The board firmware in simavr on a pty, in real time."""

    latency_margin_s = 0.1  # tunnel: pty, harness, Python servo bus and back, under load

    def __init__(self, tmp_path: Path, servo_ids: list[int] | None = None) -> None:
        clock = SystemClock()
        self.clock = clock
        self.sleep = clock.sleep
        self.fw = FirmwareBoard(clock, link=str(tmp_path / "board"))
        self.board = self.fw  # the emulator's face: set_sensor, digital_inputs, outputs
        self.fw.start()
        if servo_ids:
            self.fw.attach_servo_bus(
                ServoBusEmulator(servo_ids, random.Random(1), start_time=clock.monotonic())
            )
        self.log = []
        # real time on a possibly loaded machine: host-side timeouts of 100 ms and more, and a
        # link timeout no descheduling of this process or the harness reaches (seen: 0.8 s)
        settings = LinkSettings(port=self.fw.path, ack_timeout_s=0.1, link_timeout_s=1.5)
        self.link = BoardLinkDriver(
            lambda: SerialTransport(settings.port, settings.baud, clock),
            clock,
            clock.sleep,
            settings,
            log=self.log.append,
        )

    def close(self) -> None:
        self.link.close()
        self.fw.stop()

    def run_board_seconds(self, seconds: float) -> None:
        # at least ``seconds`` on both clocks: a loaded simulation lags, then catches up
        start = self.link.reading().uptime_ms
        self.run(seconds)
        end = self.clock.monotonic() + 5.0
        while (
            self.link.reading().uptime_ms - start < seconds * 1000 and self.clock.monotonic() < end
        ):
            self.run(0.01)

    def host_silence(self, seconds: float) -> None:
        self.clock.sleep(seconds)

    def outputs_become(self, predicate: Callable[[int], bool]) -> bool:
        return self.fw.wait_outputs(predicate, 3.0)

    def mute(self, on: bool) -> None:
        self.fw.mute(on)

    def corrupt(self, rate: float) -> None:
        self.fw.corrupt(rate)

    def drop_next_outputs_ack(self) -> None:
        self.fw.drop_frames(MsgType.ACK, OUTPUTS_ACK_BODY, 1)

    def commands_executed(self) -> int:
        return self.fw.stats().commands_executed

    def debug_state(self) -> str:
        return f"{self.fw.stats()}, events {self.fw.events}, sim time {self.fw.sim_time():.3f} s"

    def unplug(self, on: bool) -> None:
        if on:
            self.fw.unplug()
        else:
            self.fw.replug()

    def reset_board(self) -> None:
        self.fw.reset()


BACKENDS = ["emulator", "firmware"]


def make_rig(backend: str, tmp_path: Path, servo_ids: list[int] | None = None) -> Rig:
    return FirmwareRig(tmp_path, servo_ids) if backend == "firmware" else Rig(servo_ids)


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def rig(backend: str, tmp_path: Path) -> Iterator[Rig]:
    r = make_rig(backend, tmp_path)
    try:
        r.connect()
        yield r
    finally:
        print("link log:", *r.log, r.link.counters, r.debug_state(), sep="\n  ")  # on failure
        r.close()


def test_handshake_and_reports(rig: Rig) -> None:
    assert rig.link.state is LinkState.UP
    rig.board.set_sensor("battery_voltage", 7.9)
    rig.board.digital_inputs = DI.UPRIGHT | DI.NUT_EXTENDED
    rig.run(0.2)
    r = rig.link.reading()
    assert r.link_up and r.protocol_version == 1 and r.firmware_version.startswith("hopper-fw")
    assert [a.name for a in r.adc] == [c.name for c in ADC_CHANNELS]
    assert r.value("battery_voltage") == pytest.approx(7.9, abs=0.01)
    assert {a.name: a.unit for a in r.adc}["battery_temperature"] == "degC"
    assert r.digital_inputs == DI.UPRIGHT | DI.NUT_EXTENDED
    assert r.round_trip_time < 10 * rig.latency_margin_s and r.uptime_ms > 0
    # in a second: 20 Hz reports, 5 Hz heartbeats, and an ACK per host heartbeat (10 Hz; one
    # may be in flight)
    before, sent_before = rig.link.counters.frames_received, rig.link.counters.frames_sent
    rig.run_board_seconds(1.0)
    sent = rig.link.counters.frames_sent - sent_before  # 10 unless the host was descheduled
    assert sent >= 1
    assert rig.link.counters.frames_received - before >= 20 + 5 + sent - 1


def test_outputs_are_acknowledged(rig: Rig) -> None:
    out = rig.link.set_outputs(DO.CAMERA_POWER | DO.LED_STATUS, DO.CAMERA_POWER)
    assert out == DO.CAMERA_POWER
    assert rig.outputs_become(lambda o: o == DO.CAMERA_POWER)
    with pytest.raises(DeviceError, match="BAD_VALUE"):
        rig.link.set_outputs(1 << 20, 1 << 20)
    with pytest.raises(CommandError):
        rig.link.submit_outputs(-1, 0)


def test_lost_ack_is_retried_without_double_execution(rig: Rig) -> None:
    rig.drop_next_outputs_ack()
    out = rig.link.set_outputs(DO.LED_STATUS, DO.LED_STATUS)
    assert out == DO.LED_STATUS
    assert rig.link.counters.retries >= 1
    assert rig.commands_executed() == 1


def test_corruption_is_counted(rig: Rig) -> None:
    rig.corrupt(0.01)
    rig.run(3.0)
    assert rig.link.counters.crc_errors > 0
    rig.corrupt(0.0)
    rig.run(0.5)
    assert rig.link.state is LinkState.UP


def test_silent_board_drops_link_and_recovers(rig: Rig) -> None:
    rig.mute(True)
    rig.run(rig.link.settings.link_timeout_s + 0.2)
    assert rig.link.state is LinkState.HANDSHAKE
    assert not rig.link.reading().link_up
    with pytest.raises(DeviceError):
        rig.link.submit_outputs(1, 1)
    rig.mute(False)
    rig.run(0.5)
    assert rig.link.state is LinkState.UP
    assert rig.link.counters.reconnects == 1


def test_board_safe_state_without_host(rig: Rig) -> None:
    rig.host_silence(1.5)
    assert rig.outputs_become(lambda o: bool(o & DO.LED_FAULT))
    rig.run(0.3)
    assert rig.link.state is LinkState.UP
    assert rig.outputs_become(lambda o: not o & DO.LED_FAULT)


def test_unplug_and_replug(rig: Rig) -> None:
    rig.unplug(True)
    rig.run(0.1)
    assert rig.link.state is LinkState.DISCONNECTED
    rig.unplug(False)
    rig.run(1.0)
    assert rig.link.state is LinkState.UP
    assert math.isfinite(rig.link.reading().round_trip_time)


def test_board_reset_is_noticed(rig: Rig) -> None:
    rig.reset_board()
    rig.run(0.6)
    assert rig.link.state is LinkState.UP


def test_servo_bus_through_the_tunnel(backend: str, tmp_path: Path) -> None:
    r = make_rig(backend, tmp_path, servo_ids=[2])
    try:
        r.connect()
        tunnel = TunnelTransport(r.link, r.clock, r.sleep)
        drv = ServoBusDriver(
            lambda: tunnel,
            r.clock,
            r.sleep,
            BusSettings(port="tunnel", latency_margin_s=r.latency_margin_s),
            [ServoCalibration(2, "pawl")],
        )
        drv.open()
        assert drv.states[0].online
        drv.apply([ServoSetpoint(2, goal=0.3)])
        for _ in range(50):
            drv.step()
            r.sleep(0.02)
        assert drv.states[0].position == pytest.approx(0.3, abs=0.02)
    finally:
        r.close()


def test_the_link_says_when_it_must_be_stepped_without_bytes() -> None:
    """``next_due``: what a worker that steps the link only on bytes and deadlines waits for
    (the board link node). Each deadline the link keeps is covered: the heartbeat and the
    silence timeout while UP, the retransmission of an unacknowledged command, the next hello
    while handshaking, nothing while closed."""
    rig = Rig()
    try:
        s = rig.link.settings
        assert rig.link.next_due() == math.inf  # closed, not wanted open
        rig.connect()
        assert rig.link.state is LinkState.UP
        now = rig.clock.monotonic()
        due = rig.link.next_due()
        assert now - 0.02 <= due <= now + s.heartbeat_period_s  # the next heartbeat
        rig.board.faults.mute = True
        seq = rig.link.submit_outputs(DO.LED_STATUS, DO.LED_STATUS)
        assert rig.link.next_due() <= rig.clock.monotonic() + s.ack_timeout_s  # retransmission
        # stepped only when due, the muted board's silence is noticed in time
        end = rig.clock.monotonic() + s.link_timeout_s + 0.2
        while rig.link.state is LinkState.UP and rig.clock.monotonic() < end:
            rig.clock.advance(max(0.0, rig.link.next_due() - rig.clock.monotonic()) + 1e-6)
            rig.link.step()
        assert rig.link.state is LinkState.HANDSHAKE
        assert rig.link.outputs_outcome(seq)[0]  # the command ended (the link went down)
        assert rig.link.next_due() <= rig.clock.monotonic() + s.hello_period_s
    finally:
        rig.close()


def test_the_link_is_up_to_its_readers_only_once_the_inputs_are_known() -> None:
    """Between the handshake and the board's first report the inputs read 0: a pawl found
    free, to a cycle holding a charge (the fault matrix saw a respawned board_link publish
    that, link up). Until the report, the reading says the link is not up."""
    rig = Rig()
    try:
        rig.board.digital_inputs = DI.PAWL_ENGAGED | DI.UPRIGHT
        rig.link.open()
        while rig.link.state is not LinkState.UP:
            rig.run(0.001, period=0.001)
        r = rig.link.reading()
        assert not r.link_up and r.digital_inputs == 0  # no report yet: unknown
        rig.run(0.2)
        r = rig.link.reading()
        assert r.link_up and r.digital_inputs == DI.PAWL_ENGAGED | DI.UPRIGHT
    finally:
        rig.close()


# ----- hibernation (HIBERNATE, issue #26 item 4) -----------------------------------------------
SPRING_SAFE = DI.PAWL_ENGAGED | DI.NUT_RETRACTED | DI.FOOT_CONTACT | DI.UPRIGHT  # at preload


def test_hibernate_is_refused_while_the_spring_is_held(rig: Rig) -> None:
    """The pawl holds the spring with the nut off its preload stop: the board reads both
    switches and refuses (UNSAFE); the refusal reaches the caller with the board's words, and
    the link stays up, no cut expected."""
    rig.board.digital_inputs = DI.PAWL_ENGAGED | DI.FOOT_CONTACT | DI.UPRIGHT
    rig.run(0.1)
    with pytest.raises(BoardRefusedError, match="board refused: UNSAFE") as refused:
        rig.link.hibernate(WakeSettings())
    assert refused.value.status is AckStatus.UNSAFE
    assert isinstance(refused.value, DeviceError)
    assert rig.link.state is LinkState.UP and rig.link.cut_due is None
    assert rig.link.counters.nacks == 1
    rig.run(0.5)
    assert rig.link.state is LinkState.UP and rig.outputs_become(lambda o: not o & DO.POWER_CUT)


def test_hibernate_the_board_cannot_wake_from_is_refused(rig: Rig) -> None:
    """A timed wake that rounds to 0 ms and no wake by light: the board's BAD_VALUE."""
    rig.board.digital_inputs = SPRING_SAFE
    rig.run(0.1)
    with pytest.raises(BoardRefusedError, match="board refused: BAD_VALUE") as refused:
        rig.link.hibernate(WakeSettings(by_light=False, wake_after_s=0.0004))
    assert refused.value.status is AckStatus.BAD_VALUE
    assert rig.link.state is LinkState.UP and rig.link.cut_due is None


def test_hibernate_needs_the_link_up_and_finite_settings() -> None:
    rig = Rig()
    try:
        with pytest.raises(DeviceError, match="disconnected"):
            rig.link.submit_hibernate(WakeSettings())
        rig.connect()
        for bad in (WakeSettings(dwell_s=math.inf), WakeSettings(wake_above_v=math.inf)):
            with pytest.raises(CommandError, match="not encodable"):
                rig.link.submit_hibernate(bad)
        assert rig.link.state is LinkState.UP and rig.link.cut_due is None
    finally:
        rig.close()


def _asleep(rig: Rig, settings: WakeSettings) -> float:
    """Hibernate the emulated board through the non-blocking face and step past the cut; the
    host time of the request."""
    rig.board.digital_inputs = SPRING_SAFE
    rig.run(0.1)
    asked = rig.clock.monotonic()
    seq = rig.link.submit_hibernate(settings)
    assert rig.link.hibernate_outcome(seq) == (False, None)
    rig.run(0.05)
    assert rig.link.hibernate_outcome(seq) == (True, None)
    assert rig.link.cut_due == pytest.approx(asked + settings.shutdown_s)
    assert isinstance(rig.board, BoardEmulator) and rig.board.hib_state is HibState.GRACE
    return asked


def test_the_silence_after_the_cut_is_expected_not_a_link_failure() -> None:
    """After the ACK the board keeps reporting through the grace (the link up), then cuts the
    companion: the driver calls that HIBERNATING, logged, no timeout, no disconnect, no HELLO
    (the board sleeps on, no safe state shown), and sends nothing more."""
    rig = Rig()
    try:
        rig.connect()
        settings = WakeSettings(shutdown_s=2.0)
        asked = _asleep(rig, settings)
        assert any("acknowledged HIBERNATE: cut in 2.0 s" in m for m in rig.log)
        rig.run(asked + settings.shutdown_s - 0.1 - rig.clock.monotonic())
        assert rig.link.state is LinkState.UP and rig.link.reading().link_up  # the grace
        rig.run(0.1 + rig.link.settings.link_timeout_s + 0.2)
        assert rig.board.hib_state is HibState.ASLEEP
        assert rig.board.outputs & DO.POWER_CUT and not rig.board.outputs & DO.LED_FAULT
        assert rig.link.state is LinkState.HIBERNATING and not rig.link.reading().link_up
        c = rig.link.counters
        assert (c.timeouts, c.disconnects, c.nacks) == (0, 0, 0)
        assert any("board hibernating" in m and "not a link failure" in m for m in rig.log)
        assert rig.link.next_due() == math.inf
        sent = c.frames_sent
        rig.run(5.0)
        assert c.frames_sent == sent and c.timeouts == 0
        assert rig.board.hib_state is HibState.ASLEEP and rig.board.wake_cause is WakeCause.NONE
        with pytest.raises(DeviceError, match="hibernating"):
            rig.link.submit_outputs(DO.LED_STATUS, DO.LED_STATUS)
    finally:
        rig.close()


def test_a_lost_hibernate_ack_is_retried_with_the_same_seq_and_the_cut_does_not_move() -> None:
    rig = Rig()
    try:
        rig.connect()
        original = rig.board._ack
        dropped: list[int] = []

        def drop_first_hibernate_ack(
            seq: int, status: int, payload: bytes, t: float
        ) -> list[tuple[float, bytes]]:
            out = original(seq, status, payload, t)
            if not dropped and rig.board.hib_state is HibState.GRACE:
                dropped.append(seq)
                return []
            return out

        rig.board._ack = drop_first_hibernate_ack  # type: ignore[method-assign]
        settings = WakeSettings(shutdown_s=1.0)
        rig.board.digital_inputs = SPRING_SAFE
        rig.run(0.1)
        asked = rig.clock.monotonic()
        rig.link.hibernate(settings)
        assert dropped and rig.link.counters.retries >= 1
        assert rig.link.cut_due == pytest.approx(asked + settings.shutdown_s)
        cut_at = rig.board.hibernation.cut_at_s
        assert cut_at - asked < settings.shutdown_s + 0.01  # from the first receipt
        rig.run(settings.shutdown_s + rig.link.settings.link_timeout_s + 0.2)
        assert rig.link.state is LinkState.HIBERNATING and rig.link.counters.timeouts == 0
        assert rig.board.hibernations == 1
    finally:
        rig.close()


@pytest.mark.parametrize("cause", [WakeCause.LIGHT, WakeCause.TIMER])
def test_a_hello_after_the_wake_establishes_a_new_session(cause: WakeCause) -> None:
    """The board wakes by the dawn (dark seen, then light held for the dwell) or by its timer,
    powers the companion back, and waits: the driver's HELLO (``open()`` again, or by itself
    once a timed wake is past; a rebooted companion's new driver) brings the link up, and the
    board says it woke by itself, not by that HELLO."""
    rig = Rig()
    try:
        rig.connect()
        rig.board.set_sensor("solar_voltage", 2.0)  # night: dark
        if cause is WakeCause.LIGHT:
            settings = WakeSettings(dwell_s=1.0, shutdown_s=0.5)
        else:
            settings = WakeSettings(by_light=False, wake_after_s=3.0, shutdown_s=0.5)
        _asleep(rig, settings)
        rig.run(settings.shutdown_s + rig.link.settings.link_timeout_s + 0.2)
        assert rig.link.state is LinkState.HIBERNATING
        rig.run(1.0)
        assert rig.board.hib_state is HibState.ASLEEP  # dark, or the timer not yet run out
        if cause is WakeCause.LIGHT:
            rig.board.set_sensor("solar_voltage", 8.0)  # dawn
            rig.run(settings.dwell_s + 0.3)
        else:
            assert rig.link.cut_due is not None
            wake_due = rig.link.cut_due + settings.wake_after_s
            rig.run(wake_due + 0.2 - rig.clock.monotonic())
        assert rig.board.hib_state is HibState.AWAKE and rig.board.wake_cause is cause
        assert not rig.board.outputs & DO.POWER_CUT
        assert rig.link.state is LinkState.HIBERNATING  # nothing sent: the board waits
        if cause is WakeCause.LIGHT:
            assert rig.link.next_due() == math.inf
            rig.link.open()
            rig.run(0.3)
        else:  # the driver knows when a timed wake is past and handshakes by itself after it
            assert rig.link.next_due() == pytest.approx(wake_due + WAKE_MARGIN_S)
            rig.run(rig.link.next_due() - rig.clock.monotonic() + 0.3)
            assert any("the timed wake is past" in m for m in rig.log)
        assert rig.link.state is LinkState.UP and rig.link.reading().link_up
        assert rig.link.cut_due is None and rig.board.wake_cause is cause  # not woken by HELLO
        assert rig.link.set_outputs(DO.LED_STATUS, DO.LED_STATUS) == DO.LED_STATUS
        assert rig.link.counters.timeouts == 0
    finally:
        rig.close()


def test_a_command_that_reaches_the_cut_board_ends_in_hibernating_not_a_handshake() -> None:
    """A SET_OUTPUTS sent after the cut, before the silence is noticed: the board answers
    NOT_READY, which after an acknowledged HIBERNATE means asleep (a HELLO would wake it)."""
    rig = Rig()
    try:
        rig.connect()
        settings = WakeSettings(shutdown_s=0.5)
        _asleep(rig, settings)
        while rig.board.hib_state is not HibState.ASLEEP:
            rig.run(0.01)
        assert rig.link.state is LinkState.UP  # silent for less than link_timeout_s yet
        seq = rig.link.submit_outputs(DO.LED_STATUS, DO.LED_STATUS)
        rig.run(0.05)
        done, _outputs, error = rig.link.outputs_outcome(seq)
        assert done and isinstance(error, DeviceError)
        assert rig.link.state is LinkState.HIBERNATING and rig.link.counters.timeouts == 0
        rig.run(1.0)
        assert rig.board.hib_state is HibState.ASLEEP and rig.board.wake_cause is WakeCause.NONE
    finally:
        rig.close()


@pytest.mark.parametrize(
    ("error", "code", "words"),
    [
        (None, ErrorCode.NONE, ""),
        (
            BoardRefusedError("board refused: UNSAFE", AckStatus.UNSAFE),
            ErrorCode.WRONG_PHASE,
            "discharge the spring first",
        ),
        (
            BoardRefusedError("board refused: BAD_VALUE", AckStatus.BAD_VALUE),
            ErrorCode.INVALID_ARGUMENT,
            "board refused: BAD_VALUE",
        ),
        (ConfigError("never wakes"), ErrorCode.INVALID_ARGUMENT, "never wakes"),
        (DeviceTimeoutError("no ACK for command 7"), ErrorCode.TIMEOUT, "no ACK"),
        (
            BoardRefusedError("board refused: NOT_READY", AckStatus.NOT_READY),
            ErrorCode.HARDWARE_FAULT,
            "NOT_READY",
        ),
        (DeviceError("board link is handshake"), ErrorCode.HARDWARE_FAULT, "handshake"),
    ],
)
def test_each_hibernate_outcome_has_its_code_and_words(
    error: HopperError | None, code: ErrorCode, words: str
) -> None:
    got_code, got_words = hibernate_answer(error)
    assert got_code is code and words in got_words
    assert bool(got_words) == (error is not None)


def test_a_status_the_host_does_not_know_is_a_refusal_in_words() -> None:
    """A newer board's NACK status (not in AckStatus) ends the command as refused, numbered."""
    rig = Rig()
    try:
        rig.connect()
        original = rig.board._ack

        def unknown_status(
            seq: int, status: int, payload: bytes, t: float
        ) -> list[tuple[float, bytes]]:
            return original(seq, 42 if status == AckStatus.UNSAFE else status, payload, t)

        rig.board._ack = unknown_status  # type: ignore[method-assign]
        rig.board.digital_inputs = DI.PAWL_ENGAGED | DI.UPRIGHT  # UNSAFE, renumbered
        rig.run(0.1)
        with pytest.raises(DeviceError, match="board refused: status 42") as refused:
            rig.link.hibernate(WakeSettings())
        assert not isinstance(refused.value, BoardRefusedError)
        assert hibernate_answer(refused.value)[0] is ErrorCode.HARDWARE_FAULT
        assert rig.link.state is LinkState.UP
    finally:
        rig.close()
