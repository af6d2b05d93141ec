"""The servo bus driver against the emulated bus, in process on a manual clock (no OS, exact
wire timing): configuration, polling, commands, brownout, corruption, silence, unplug."""

from __future__ import annotations

import math
import os
import random
from collections.abc import Callable
from pathlib import Path

import pytest

from hopper_core.cli.realtime import SystemClock
from hopper_core.cycle.controller import ScrewTurn
from hopper_core.devices.loopback import EmulatorTransport
from hopper_core.devices.pty_server import PtyServer
from hopper_core.devices.servo_bus import BusFaults, ServoBusEmulator
from hopper_core.drivers.servo_bus import Command, Health, ServoBusDriver
from hopper_core.drivers.servo_config import BusSettings
from hopper_core.errors import CommandError, ConfigError, DeviceError
from hopper_core.protocol import cds5500 as p
from hopper_core.robot import (
    MODE_JOINT,
    MODE_WHEEL,
    ServoCalibration,
    ServoReading,
    load_servo_table,
)
from hopper_core.timebase import ManualClock
from hopper_core.transport import SerialTransport

CALS = [
    ServoCalibration(1, "screw", mode=MODE_WHEEL, compliance_margin=1, acceleration=40),
    ServoCalibration(2, "pawl", min_angle=-0.5, max_angle=0.8, compliance_margin=1),
    ServoCalibration(
        3, "righting", direction=-1, offset=0.2, min_angle=-2.0, max_angle=2.0, compliance_margin=1
    ),
    ServoCalibration(4, "steering", min_angle=-1.0, max_angle=1.0, compliance_margin=1),
]


class Rig:
    def __init__(
        self, faults: BusFaults | None = None, settings: BusSettings | None = None
    ) -> None:
        self.clock = ManualClock(100.0)
        self.bus = ServoBusEmulator([1, 2, 3, 4], random.Random(7), faults=faults, start_time=100.0)
        self.transport = EmulatorTransport(self.bus, self.clock)
        self.log: list[str] = []
        self.driver = ServoBusDriver(
            lambda: self.transport,
            self.clock,
            self.clock.advance,
            settings or BusSettings(port="emulated"),
            CALS,
            log=self.log.append,
        )
        self.wire: list[bytes] = []
        original = self.bus.receive

        def spy(data: bytes, t: float) -> list[tuple[float, bytes]]:
            self.wire.append(data)
            return original(data, t)

        self.bus.receive = spy  # type: ignore[method-assign]

    def run(self, seconds: float, period: float = 0.02) -> None:
        end = self.clock.monotonic() + seconds
        while self.clock.monotonic() < end:
            self.driver.step()
            self.clock.advance(period)


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.driver.open()
    return r


def test_open_configures_every_servo(rig: Rig) -> None:
    assert rig.driver.connected
    assert all(s.online for s in rig.driver.states)
    screw = rig.bus.servo(1)
    assert screw.wheel_mode
    assert rig.bus.servo(2).get("cw_angle_limit") == CALS[1].angle_limit_ticks()[0]
    assert rig.bus.servo(2).table[5] == 10  # return delay 20 us
    assert rig.bus.servo(3).table[26] == 1
    assert rig.driver.health()[0] is Health.OK


def test_fast_and_slow_poll_rates(rig: Rig) -> None:
    rig.wire.clear()
    rig.run(1.0)
    reads = [p.decode(w) for w in rig.wire if w[4] == p.Instruction.READ]
    fast = [r for r in reads if r.params == bytes((36, 6))]
    slow = [r for r in reads if r.params == bytes((24, 24))]
    assert len(fast) >= 4 * 45
    assert 3 <= len(slow) <= 6
    states = rig.driver.states
    assert all(math.isfinite(s.voltage) and math.isfinite(s.temperature) for s in states)
    assert math.isnan(states[0].position)  # wheel mode
    assert states[1].position == pytest.approx(0.0, abs=0.01)


def test_joint_command_moves_servo_with_calibration(rig: Rig) -> None:
    rig.driver.apply([Command(3, MODE_JOINT, goal=0.5, speed=2.0)])
    rig.run(1.0)
    s3 = rig.driver.states[2]
    assert s3.torque_enabled
    assert s3.position == pytest.approx(0.5, abs=0.02)
    # direction -1 and offset 0.2: raw = 0.2 - 0.5
    assert rig.bus.servo(3).angle == pytest.approx(-0.3, abs=0.02)


def test_commands_to_several_servos_use_one_sync_write(rig: Rig) -> None:
    rig.wire.clear()
    rig.driver.apply(
        [Command(2, goal=0.3), Command(4, goal=-0.2), Command(1, MODE_WHEEL, goal=2.0)]
    )
    syncs = [p.decode(w) for w in rig.wire if w[2] == p.BROADCAST_ID and w[4] == 0x83]
    goal_syncs = [s for s in syncs if s.params[0] == 30]
    assert len(goal_syncs) == 1
    assert goal_syncs[0].params[1] == 4 and len(goal_syncs[0].params) == 2 + 3 * 5
    rig.run(0.5)
    assert rig.bus.servo(1).velocity == pytest.approx(2.0, abs=0.1)


def test_wheel_direction_bit(rig: Rig) -> None:
    rig.driver.apply([Command(1, MODE_WHEEL, goal=-1.5)])
    rig.run(0.5)
    assert rig.bus.servo(1).get("moving_speed") & 0x400
    assert rig.driver.states[0].velocity == pytest.approx(-1.5, abs=0.1)


def test_mode_change_is_an_eeprom_write(rig: Rig) -> None:
    rig.driver.apply([Command(4, MODE_WHEEL, goal=1.0)])
    assert rig.bus.servo(4).wheel_mode
    rig.run(0.2)
    rig.driver.apply([Command(4, MODE_JOINT, goal=0.1)])
    assert not rig.bus.servo(4).wheel_mode
    rig.run(1.0)
    assert rig.driver.states[3].position == pytest.approx(0.1, abs=0.02)


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (Command(9, goal=0.0), "not configured"),
        (Command(2, goal=2.0), "outside the calibrated limits"),
        (Command(2, goal=math.nan), "must be finite"),
        (Command(2, goal=0.1, speed=math.inf), "must be finite"),
        (Command(2, goal=0.1, speed=-1.0), "speed"),
        (Command(2, goal=0.1, torque_limit=1.5), "torque_limit"),
    ],
)
def test_bad_commands_are_refused_with_a_clear_message(
    rig: Rig, command: Command, message: str
) -> None:
    rig.wire.clear()
    with pytest.raises(CommandError, match=message):
        rig.driver.apply([command])
    assert rig.wire == []  # nothing reached the bus
    assert rig.driver.counters.commands_refused == 1


def test_duplicate_ids_refused(rig: Rig) -> None:
    with pytest.raises(CommandError, match="twice"):
        rig.driver.apply([Command(2, goal=0.1), Command(2, goal=0.2)])


def test_brownout_reapplies_configuration_before_next_command(rig: Rig) -> None:
    rig.driver.apply([Command(2, goal=0.4)])
    rig.run(0.5)
    rig.bus.brownout([2])
    assert rig.bus.servo(2).table[24] == 0 and rig.bus.servo(2).table[26] == 2
    rig.wire.clear()
    rig.driver.apply([Command(2, goal=0.6)])
    frames = [p.decode(w) for w in rig.wire]
    writes = [f for f in frames if f.code == p.Instruction.WRITE and f.id == 2]
    sync = next(i for i, f in enumerate(frames) if f.code == p.Instruction.SYNC_WRITE)
    # compliance (26) and torque enable (24) rewritten before the SYNC_WRITE of the goal
    assert any(w.params[0] == 26 for w in writes)
    first_cfg = next(
        i for i, f in enumerate(frames) if f.code == p.Instruction.WRITE and f.params[0] == 26
    )
    assert first_cfg < sync
    assert rig.driver.counters.brownouts == 1
    rig.run(0.8)
    assert rig.bus.servo(2).table[26] == 1
    assert rig.driver.states[1].position == pytest.approx(0.6, abs=0.02)


def test_brownout_detected_by_slow_poll_without_commands(rig: Rig) -> None:
    rig.driver.apply([Command(4, goal=0.2)])
    rig.run(0.2)
    rig.bus.brownout([4])
    rig.run(1.5)
    assert rig.driver.counters.brownouts == 1
    assert rig.bus.servo(4).table[24] == 1
    assert any("brownout" in m for m in rig.log)


def test_corruption_is_counted_and_retried() -> None:
    r = Rig(faults=BusFaults(corruption_rate=0.01, byte_loss_rate=0.003))
    r.driver.open()
    r.run(3.0)
    c = r.driver.counters
    assert c.checksum_errors + c.timeouts > 0
    assert c.retries > 0
    assert c.retries >= c.failures
    # most cycles succeed despite the noise
    assert sum(s.online for s in r.driver.states) >= 3


def test_silent_servo_goes_offline_and_comes_back() -> None:
    r = Rig()
    r.driver.open()
    r.bus.faults.silent_ids.add(3)
    r.run(0.3)
    assert not r.driver.states[2].online
    assert r.driver.health()[0] is Health.WARN
    with pytest.raises(DeviceError, match="offline"):
        r.driver.apply([Command(3, goal=0.0)])
    r.bus.faults.silent_ids.clear()
    r.run(1.0)
    assert r.driver.states[2].online


def test_unplug_and_replug(rig: Rig) -> None:
    rig.transport.unplugged = True
    rig.run(0.1)
    assert not rig.driver.connected
    assert rig.driver.health()[0] is Health.ERROR
    assert not any(s.online for s in rig.driver.states)
    with pytest.raises(DeviceError, match="disconnected"):
        rig.driver.apply([Command(2, goal=0.0)])
    rig.run(1.0)  # backoff keeps trying
    rig.transport.unplugged = False
    rig.run(1.0)
    assert rig.driver.connected and all(s.online for s in rig.driver.states)
    assert rig.driver.counters.reconnects == 1


def test_alarm_is_not_a_brownout_and_clear_errors_reenables(rig: Rig) -> None:
    rig.driver.apply([Command(2, goal=0.3)])
    rig.run(0.3)
    rig.bus.servo(2).temperature = 95.0
    rig.bus.servo(2).ambient_temperature = 95.0
    rig.run(1.5)
    s2 = rig.driver.states[1]
    assert s2.error & p.StatusError.OVERHEATING
    assert not s2.torque_enabled
    assert rig.driver.counters.brownouts == 0
    rig.bus.servo(2).temperature = 30.0
    rig.bus.servo(2).ambient_temperature = 30.0
    rig.driver.clear_errors([2])
    rig.run(0.3)
    assert rig.bus.servo(2).table[24] == 1


def test_torque_off_on_close(rig: Rig) -> None:
    rig.driver.apply([Command(2, goal=0.3), Command(4, goal=0.1)])
    rig.driver.close()
    assert all(rig.bus.servo(i).table[24] == 0 for i in (1, 2, 3, 4))


def test_set_torque_service(rig: Rig) -> None:
    rig.driver.set_torque([], True)
    assert all(rig.bus.servo(i).table[24] == 1 for i in (1, 2, 3, 4))
    rig.driver.set_torque([2], False)
    assert rig.bus.servo(2).table[24] == 0
    with pytest.raises(CommandError):
        rig.driver.set_torque([7], True)


@pytest.mark.parametrize("deaf_s", [0.03, 0.04], ids=["as-long-as-the-wait", "longer"])
def test_driver_copes_with_the_eeprom_deaf_window_fault(deaf_s: float) -> None:
    r = Rig(faults=BusFaults(eeprom_deaf_s=deaf_s))
    r.driver.open()  # every servo needs its EEPROM written (return delay, limits)
    assert all(s.online for s in r.driver.states)
    assert r.bus.servo(1).wheel_mode and r.bus.servo(2).table[5] == 10
    # a mode change is an EEPROM write followed by broadcasts that have no status to miss
    r.driver.apply([Command(4, MODE_WHEEL, goal=1.0)])
    r.run(0.5)
    assert r.bus.servo(4).velocity == pytest.approx(1.0, abs=0.1)
    r.driver.apply([Command(2, goal=0.3, torque_limit=0.5)])  # max torque: EEPROM as well
    r.run(1.0)
    assert r.bus.servo(2).get("max_torque") == round(0.5 * 1023)
    assert r.driver.states[1].position == pytest.approx(0.3, abs=0.02)
    assert r.driver.counters.failures == 0
    if deaf_s > BusSettings().eeprom_write_s:
        assert r.driver.counters.timeouts > 0  # the PING after the wait was retried


def test_a_deaf_window_beyond_the_retry_budget_fails_loudly_then_recovers() -> None:
    r = Rig(faults=BusFaults(eeprom_deaf_s=0.3))
    r.driver.open()
    assert not any(s.online for s in r.driver.states)  # deaf after the EEPROM write
    r.run(1.5)  # probed again: the EEPROM already holds the configuration
    assert all(s.online for s in r.driver.states)
    with pytest.raises(DeviceError, match="command failed"):
        r.driver.apply([Command(4, MODE_WHEEL, goal=1.0)])  # not a silently lost command
    r.run(1.5)
    assert r.driver.states[3].online
    r.driver.apply([Command(4, MODE_WHEEL, goal=1.0)])
    r.run(0.5)
    assert r.bus.servo(4).velocity == pytest.approx(1.0, abs=0.1)


def test_timeouts_follow_baud_and_return_delay() -> None:
    r = Rig()
    r.driver.open()
    r.bus.faults.silent_ids.add(2)
    t0 = r.clock.monotonic()
    with pytest.raises(Exception, match="no valid answer"):
        r.driver.read(2, 36, 6)
    spent = r.clock.monotonic() - t0
    # 3 tries of (8 + 12 bytes at 1 Mbps + 20 us + 5 ms margin)
    assert spent == pytest.approx(3 * (20e-5 + 20e-6 + 0.005), rel=0.05)


def test_calibration_yaml_validation(tmp_path: object) -> None:
    table = load_servo_table({"servos": [{"id": 1, "name": "screw", "mode": "wheel"}]})
    assert table.servos[0].mode == MODE_WHEEL
    with pytest.raises(ConfigError, match="unknown"):
        load_servo_table({"servos": [{"id": 1, "name": "x", "bogus": 1}]})
    with pytest.raises(ConfigError, match="duplicate"):
        load_servo_table({"servos": [{"id": 1, "name": "a"}, {"id": 1, "name": "b"}]})
    with pytest.raises(ConfigError, match="300 deg"):
        load_servo_table({"servos": [{"id": 1, "name": "a", "offset": 2.0}]})
    with pytest.raises(ConfigError, match="250000"):
        BusSettings(baud=250_000)


def test_a_replug_with_a_new_device_node_behind_the_by_id_link_is_recovered(
    tmp_path: Path,
) -> None:
    # a real pty behind a by-id style symlink; the replug gets another /dev/pts node
    clock = SystemClock()
    bus = ServoBusEmulator([1, 2, 3, 4], random.Random(5), start_time=clock.monotonic())
    link = str(tmp_path / "usb-hopper-servo-bus")
    settings = BusSettings(port=link, reconnect_min_s=0.01, reconnect_max_s=0.05)
    with PtyServer(bus, clock, link=link) as server:
        driver = ServoBusDriver(
            lambda: SerialTransport(settings.port, settings.baud, clock),
            clock,
            clock.sleep,
            settings,
            CALS,
        )

        def step_until(cond: Callable[[], bool], bound_s: float = 10.0) -> bool:
            end = clock.monotonic() + bound_s  # a bound only: the test waits for events
            while not cond() and clock.monotonic() < end:
                driver.step()
                clock.sleep(0.01)
            return cond()

        driver.open()
        assert step_until(lambda: all(s.online for s in driver.states))
        old_node = server.slave_path
        # as with ttyUSB0 -> ttyUSB1: the driver still holds the old node while the adapter
        # comes back, so the kernel hands out another one behind the same symlink
        server.disconnect()
        server.reconnect()
        assert server.slave_path != old_node
        assert os.path.realpath(link) == server.slave_path
        assert step_until(lambda: driver.counters.disconnects == 1)
        assert step_until(lambda: driver.connected and all(s.online for s in driver.states))
        assert driver.counters.reconnects == 1
        driver.close()


def test_a_servo_that_misses_its_answer_does_not_hold_back_the_screws_stop() -> None:
    """A batch (screw stop, pawl) while the pawl does not answer: the screw stops at once, the
    pawl's command is sent again at each poll cycle and lands when the pawl answers again
    (under load, CI once lost a screw stop this way: the whole batch failed on the pawl)."""
    r = Rig()
    r.driver.open()
    r.driver.apply([Command(1, MODE_WHEEL, goal=2.0)])
    r.run(0.5)
    assert r.bus.servo(1).velocity == pytest.approx(2.0, abs=0.1)
    r.bus.faults.silent_ids.add(2)
    with pytest.raises(DeviceError, match=r"command failed for servo\(s\) \[2\]"):
        r.driver.apply([Command(1, MODE_WHEEL, goal=0.0), Command(2, goal=0.3)])
    r.run(0.1)
    assert r.bus.servo(1).velocity == pytest.approx(0.0, abs=0.05)  # stopped: not held back
    assert r.bus.servo(2).get("goal_position") != CALS[1].joint_to_ticks(0.3)  # not there yet
    r.bus.faults.silent_ids.clear()
    r.run(0.3)
    assert r.bus.servo(2).get("goal_position") == CALS[1].joint_to_ticks(0.3)
    assert r.driver.counters.commands_retried == 1 and r.driver.counters.commands_dropped == 0
    assert any("delivered on a later cycle" in line for line in r.log)


def test_an_undelivered_command_is_dropped_after_its_retry_time_and_an_offline_one_alone() -> None:
    r = Rig(settings=BusSettings(port="emulated", command_retry_s=0.2))
    r.driver.open()
    r.bus.faults.silent_ids.add(2)
    with pytest.raises(DeviceError, match="sent again"):
        r.driver.apply([Command(2, goal=0.3)])
    r.run(1.0)  # silent beyond the retry time (and long enough to be called offline)
    assert r.driver.counters.commands_dropped == 1
    assert any("dropped: not delivered within 0.2 s" in line for line in r.log)
    assert not r.driver.states[1].online
    # An offline servo's command is dropped, the others' go out.
    with pytest.raises(DeviceError, match=r"offline; their command dropped, the others' sent"):
        r.driver.apply([Command(2, goal=0.1), Command(4, goal=0.2)])
    r.run(0.5)
    assert r.driver.states[3].position == pytest.approx(0.2, abs=0.02)
    r.bus.faults.silent_ids.clear()
    r.run(1.5)
    assert r.bus.servo(2).get("goal_position") != CALS[1].joint_to_ticks(0.3)  # stays dropped


def test_a_wheel_step_is_read_on_both_sides_of_its_write(rig: Rig) -> None:
    """A command that starts or stops the screw takes every servo's reading just before its
    write and the screw's just after. Until the write nothing can change the screw's speed, so
    a stall of the process before it (no polls) is read at the speed it had, not bridged from
    the last poll's speed to the next one's: the cycle integrates the screw's speed over the
    readings' stamps into its charge. A joint's goal, or the same wheel speed again, takes
    none."""
    rig.run(0.2)
    assert rig.driver.take_command_readings() == []
    turn = ScrewTurn()

    def integrate(readings: list[ServoReading]) -> None:
        turn.add(readings[0].stamp, readings[0].velocity)

    integrate(rig.driver.states)  # (the driver's live readings: read at once)
    last_stamp = rig.driver.states[0].stamp
    rig.clock.advance(1.5)  # the process stalled 1.5 s before it wrote the start
    rig.driver.apply([Command(1, MODE_WHEEL, goal=2.0)])
    before, after = rig.driver.take_command_readings()
    assert [r.id for r in before] == [1, 2, 3, 4]
    assert before[0].velocity == 0.0 and before[0].stamp > last_stamp + 1.5
    assert after[0].stamp > before[0].stamp
    integrate(before)
    integrate(after)

    def poll(seconds: float) -> None:  # polls at 50 Hz, each reading integrated
        end = rig.clock.monotonic() + seconds
        while rig.clock.monotonic() < end:
            rig.driver.step()
            integrate(rig.driver.states)
            rig.clock.advance(0.02)

    poll(1.0)  # the screw running
    rig.driver.apply([Command(1, MODE_WHEEL, goal=2.0)])  # the same speed: no step
    rig.driver.apply([Command(4, goal=0.2)])  # a joint's goal: no wheel step
    assert rig.driver.take_command_readings() == []
    rig.clock.advance(1.0)  # stalled again, the screw running, before it wrote the stop
    rig.driver.apply([Command(1, MODE_WHEEL, goal=0.0)])
    stop = rig.driver.take_command_readings()
    assert len(stop) == 2 and stop[0][0].velocity == pytest.approx(2.0, abs=0.05)
    for snapshot in stop:
        integrate(snapshot)
    poll(0.5)
    assert rig.driver.states[0].velocity == 0.0
    # 2 s at 2 rad/s between the writes (the ramps last a few ms): bridging the stalls from
    # one poll to the next would have made 1.5 rad of the still screw and 1 rad of the running.
    assert turn.total_rad == pytest.approx(2.0 * 2.0, abs=0.1)
