"""The long-horizon mode of the topic face (``leap_step_s``), without ROS: every wall instant is
the test's, so nothing here depends on how fast the machine is.

While the robot rests and the budget says the next hop is a while away (:meth:`PacedSim.hold`),
or the board sleeps, sim time leaps in rest steps, one frame with the board per step; a servo
command ends the leap, a paced node must stamp each step before the next, and the estimators
with ``max_dt_s`` at the leap step follow the world's charge.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pytest
from _world_helpers import predict
from test_sim_pacing import ManualExecutor

from hopper_core.drivers.board_link import BoardRefusedError, hibernate_answer
from hopper_core.errors import ConfigError
from hopper_core.lunar.site import SiteParams
from hopper_core.lunar.sun import sun_track
from hopper_core.power import BatteryParams, PowerEstimator, SolarParams
from hopper_core.protocol.hopperlink import AckStatus
from hopper_core.robot import MODE_JOINT, DigitalOutput, ServoSetpoint, WakeSettings
from hopper_core.world.hibernation import SleepState
from hopper_core.world.hopper import WorldParams
from hopper_core.world.pacing import Output, PacedSim, SimConfig

T0 = 500.0  # the steady clock at start (any value)
LEAP = 600.0


class Wall:
    """The test's wall clock: each call of ``tick`` advances it by one frame period."""

    def __init__(self, sim: PacedSim) -> None:
        self.sim = sim
        self.now = T0

    def tick(self, n: int = 1) -> Output:
        out = Output()
        for _ in range(n):
            self.now += self.sim.pacer.frame_wall_s
            o = self.sim.tick(self.now)
            out.frames += o.frames
            out.info += o.info
            out.samples += o.samples
        return out


def leaping(world: WorldParams | None = None, **kw: Any) -> PacedSim:
    cfg = {"time_scale": 20.0, "leap_step_s": LEAP, "leap_min_s": 60.0, **kw}
    return PacedSim(
        SimConfig(**cfg),
        world or WorldParams(),
        T0,
        executor=ManualExecutor(),
        predict=predict,
    )


def started(sim: PacedSim) -> Wall:
    wall = Wall(sim)
    wall.tick()  # the first frame anchors the pacer
    return wall


def test_a_hold_leaps_in_rest_steps_to_the_budget_time_with_a_board_per_step() -> None:
    sim = leaping()
    wall = started(sim)
    t_start = sim.world.time_s
    sim.hold(t_start + 3600.0)
    frames = []
    for _ in range(6):
        frames += wall.tick().frames
    assert sim.pacer.leaps == 6
    assert [f.time_s for f in frames] == pytest.approx([t_start + LEAP * k for k in range(1, 7)])
    assert all(f.board is not None for f in frames)  # each leap step reports the board
    assert sim.world.time_s == pytest.approx(t_start + 3600.0)
    # At the budget's time the full-rate frames come back: a frame is a few servo periods.
    out = wall.tick()
    assert sim.pacer.leaps == 6
    assert out.frames and out.frames[-1].time_s - t_start - 3600.0 <= sim.pacer.frame_s + 1e-9


def test_no_leap_while_the_spring_is_held_whatever_the_budget_says() -> None:
    """A locked, charged spring is a hop under way (its release is the cycle's next step): a
    budget that says the next hop is an hour away leaps nothing until the spring is safe; a
    leap then runs as before (lunar runs skipped ahead 1800 s steps with the screw holding)."""
    sim = leaping()
    wall = started(sim)
    w = sim.world
    w.pawl_engaged, w.crouched, w.nut = True, False, 0.5  # locked off the preload stop
    t_start = w.time_s
    sim.hold(t_start + 3600.0)
    wall.tick(6)
    assert sim.pacer.leaps == 0 and w.time_s - t_start < 6 * sim.pacer.frame_s + 1e-9
    w.pawl_engaged = False  # released (or discharged): nothing charged
    wall.tick(2)
    assert sim.pacer.leaps >= 1


def test_no_leap_while_the_robot_lies_fallen_whatever_the_budget_says() -> None:
    """A landing that left the robot down is followed by the cycle's righting (the arm's sweep,
    then the mechanics' rolls, seconds): the budget's next hop (12 h after the landing on the
    Moon) leaps nothing until it stands again."""
    sim = leaping()
    wall = started(sim)
    w = sim.world
    w.upright = False  # at rest on its back, the arm not yet out
    assert w.at_rest
    t_start = w.time_s
    sim.hold(t_start + 3600.0)
    wall.tick(6)
    assert sim.pacer.leaps == 0 and w.time_s - t_start < 6 * sim.pacer.frame_s + 1e-9
    w.upright = True  # righted
    wall.tick(2)
    assert sim.pacer.leaps >= 1


def test_a_short_wait_is_not_leapt_and_no_hold_runs_at_full_rate() -> None:
    sim = leaping()
    wall = started(sim)
    sim.hold(sim.world.time_s + 30.0)  # below leap_min_s
    wall.tick(5)
    assert sim.pacer.leaps == 0
    sim.hold(None)
    wall.tick(5)
    assert sim.pacer.leaps == 0
    assert sim.world.time_s == pytest.approx(10 * sim.pacer.frame_s)


def test_a_servo_command_ends_the_leap_and_a_moving_robot_never_leaps() -> None:
    sim = leaping()
    wall = started(sim)
    sim.hold(sim.world.time_s + 10 * LEAP)
    wall.tick(2)
    assert sim.pacer.leaps == 2
    slow = ServoSetpoint(id=3, mode=MODE_JOINT, goal=1.0, speed=0.1, torque_enable=True)
    assert sim.command(slow)  # 10 s of travel
    before = sim.world.time_s
    wall.tick()
    assert sim.pacer.leaps == 2 and sim.world.time_s - before < 1.0
    sim.hold(sim.world.time_s + 10 * LEAP)  # the next budget: the arm still turns
    wall.tick()
    assert sim.pacer.leaps == 2 and not sim.world.at_rest


def test_the_leap_stops_at_the_duration() -> None:
    sim = leaping(duration_s=2000.0)
    wall = started(sim)
    sim.hold(1e6)
    out = wall.tick(10)
    assert sim.pacer.finished
    assert sim.world.time_s <= 2000.0 + 1e-6
    assert any("stopping" in line for line in out.info)


def test_a_paced_leap_waits_for_the_paced_node_to_stamp_each_step() -> None:
    sim = leaping(pace_topic="hopper/state")
    wall = Wall(sim)
    sim.on_stamp(0.0, wall.now)
    wall.tick()
    sim.on_stamp(sim.world.time_s, wall.now)
    sim.hold(sim.world.time_s + 5 * LEAP)
    wall.tick()
    assert sim.pacer.leaps == 1
    leapt_to = sim.world.time_s
    wall.tick(3)  # no stamp of that instant yet: the clock stands (within pace_event_wait_s)
    assert sim.pacer.leaps == 1 and sim.world.time_s == leapt_to
    out = sim.on_stamp(leapt_to, wall.now)  # the paced node saw it: the next step at once
    assert sim.pacer.leaps == 2 and out.frames[-1].time_s == pytest.approx(leapt_to + LEAP)
    # A node that does not answer holds each step for pace_event_wait_s of wall time only: a
    # leap is a barrier, not a lead (a slow node after a jump of its clock never stops it).
    wait_s = sim.config.pace_event_wait_s
    ticks = round(wait_s / sim.pacer.frame_wall_s)
    wall.tick(ticks - 1)
    assert sim.pacer.leaps == 2
    wall.tick(2)
    assert sim.pacer.leaps == 3


def test_the_leap_keeps_the_ledger_and_the_estimators_follow_it() -> None:
    moon = WorldParams(site_body="moon", gravity_mps2=1.62, site_epoch_utc="2026-01-01T00:00:00Z")
    sim = leaping(moon, sample_period_s=LEAP)
    wall = started(sim)
    battery = BatteryParams(max_dt_s=LEAP)
    estimator = PowerEstimator(battery, SolarParams(max_dt_s=LEAP))
    strict = PowerEstimator(BatteryParams(), SolarParams())  # the robot's 5 s
    sim.hold(sim.world.time_s + 2 * 86400.0)
    w = sim.world
    soc0 = w.soc
    samples = []
    for _ in range(2 * 86400 // int(LEAP)):
        out = wall.tick()
        samples += out.samples
        for f in out.frames:
            assert f.board is not None
            estimator.update(f.board)
            strict.update(f.board)
    assert sim.pacer.leaps == 2 * 86400 // int(LEAP)
    assert abs(w.ledger_error_j) < 1e-6 * w.harvest_j
    assert w.harvest_j > 1000.0 and w.soc != soc0
    assert estimator.battery is not None and estimator.solar is not None
    assert estimator.battery.soc == pytest.approx(w.soc, abs=0.03)
    assert estimator.solar.harvested_j == pytest.approx(w.harvest_j, rel=0.02)
    # The robot's 5 s limit integrates nothing of the leap (its charge would freeze).
    assert strict.solar is not None and strict.solar.harvested_j == 0.0
    assert len(samples) == sim.pacer.leaps
    assert samples[-1]["harvest_j"] == pytest.approx(w.harvest_j)


def test_the_leap_step_must_cover_the_shortest_leap() -> None:
    with pytest.raises(ConfigError, match="leap_min_s"):
        SimConfig(leap_step_s=30.0, leap_min_s=60.0)


# ----- the board's hibernation on the topic face ----------------------------------------------
def _moon_sunset_and_dawn() -> tuple[datetime, float, float]:
    """An epoch 3 h before a sunset at 0 N 0 E on the Moon, and the sunset and dawn after it
    (sim s from that epoch, to the minute)."""
    start = datetime(2026, 1, 1, tzinfo=UTC)
    site = SiteParams(body="moon", epoch_utc="2026-01-01T00:00:00Z")
    t = site.epoch_s + 60.0 * np.arange(30 * 1440)
    up = sun_track(site.site, t).elevation_deg > 0.0
    sunset = int(np.argmax(up[:-1] & ~up[1:])) + 1
    dawn = sunset + int(np.argmax(up[sunset:]))
    epoch = start + timedelta(minutes=sunset - 180)
    return epoch, 180 * 60.0, (dawn - sunset + 180) * 60.0


def _stamp(epoch: datetime) -> str:
    return epoch.strftime("%Y-%m-%dT%H:%M:%SZ")


def test_hibernate_is_refused_as_the_board_refuses_it() -> None:
    sim = leaping()
    started(sim)
    w = sim.world
    w.pawl_engaged, w.crouched, w.nut = True, False, 0.6  # the spring held, off its stop
    with pytest.raises(BoardRefusedError) as e:
        sim.hibernate(WakeSettings())
    assert e.value.status is AckStatus.UNSAFE
    code, text = hibernate_answer(e.value)
    assert "discharge the spring first" in text and code != 0
    with pytest.raises(ConfigError):
        WakeSettings(dwell_s=0.1)  # the service's settings check, before the board's
    assert sim.sleep.state is SleepState.AWAKE


def test_the_cut_silences_the_robot_and_the_night_is_leapt_to_the_wake_by_light() -> None:
    epoch, sunset_s, dawn_s = _moon_sunset_and_dawn()
    world = WorldParams(site_body="moon", gravity_mps2=1.62, site_epoch_utc=_stamp(epoch))
    sim = leaping(world, leap_step_s=3600.0, time_scale=50.0)
    wall = started(sim)
    w = sim.world
    settings = WakeSettings(shutdown_s=20.0, dwell_s=300.0)
    sim.hibernate(settings)
    t_ack = w.time_s
    assert sim.sleep.state is SleepState.GRACE and not w.power_cut
    sim.hold(w.time_s + 1e6)  # the budget's hibernation: no leap in the 20 s grace
    cut = None
    for _ in range(round(25.0 / sim.pacer.frame_s)):
        frames = wall.tick().frames
        down = [f for f in frames if f.board is not None and not f.board.link_up]
        if down:
            cut = down[0]
            break
        assert sim.pacer.leaps == 0  # the grace is played at full rate
    assert cut is not None and cut.time_s == pytest.approx(t_ack + 20.0, abs=sim.pacer.frame_s)
    board = cut.board
    assert board is not None and board.digital_outputs & DigitalOutput.POWER_CUT
    assert all(not r.online for r in cut.servos)
    assert w.power_cut and sim.sleep.cut
    # Unpowered, the servos hear nothing; the leap goes on.
    assert not sim.command(ServoSetpoint(id=3, mode=MODE_JOINT, goal=0.5, torque_enable=True))
    load_w = w.load_j
    # Asleep, the night is leapt (the companion is off: the board's own events bound it).
    woke = None
    for _ in range(600):
        for f in wall.tick().frames:
            if f.board is not None and f.board.link_up:
                woke = f
                break
        if woke is not None:
            break
    assert woke is not None, "the board never woke"
    assert sim.sleep.wake_cause == "light" and not w.power_cut
    # Light is judged at each leap step, then the dwell: not before dawn + dwell, at most a
    # leap step after it.
    assert dawn_s + settings.dwell_s - 1.0 <= woke.time_s <= dawn_s + 3600.0 + settings.dwell_s
    assert sunset_s < dawn_s
    slept_s = woke.time_s - t_ack - 20.0
    # The board alone drew its sleep power (the companion and servos' share left).
    board_j = w.load_j - load_w
    assert board_j <= world.sleep_power_w * slept_s * 1.01 + 1e-6
    assert sim.pacer.leaps > 300  # some 15 days at 1 h steps
    assert [e.state for e in sim.events] == [SleepState.ASLEEP, SleepState.AWAKE]
    assert math.isfinite(w.ledger_error_j) and abs(w.ledger_error_j) < 1e-6 * max(w.harvest_j, 1)


def test_a_takeoff_is_computed_once_for_equal_model_inputs() -> None:
    executor = ManualExecutor()
    sim = PacedSim(SimConfig(), WorldParams(), T0, executor=executor, predict=predict)
    w = sim.world
    w.pawl_engaged, w.crouched, w.nut = True, False, 1.0
    request = w.armed_request()
    assert request is not None
    first = sim._submit(request)
    assert executor.finish() == 1 and first.done()
    again = sim._submit(request)  # the next equal hop of a mission: no new computation
    assert again.done() and again.result() is first.result()
    assert executor.jobs == []
