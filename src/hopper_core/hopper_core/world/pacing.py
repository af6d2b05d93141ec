"""The topic-face simulator's time keeping, on a clock passed in: frames, catch-up, pacing.

:class:`Pacer` is the policy alone (no world, no clock: every call takes ``now``, steady wall
seconds) and :class:`PacedSim` binds it to a :class:`~hopper_core.world.hopper.HopperWorld`:
the sim node reads the clock once per callback, hands it over and publishes what comes back.

Frames. The world is stepped in *frames*: whole servo periods of simulated time, as many per
frame as keep ``/clock`` at or below ``clock_rate_hz`` of wall time (at 100 Hz: two periods at
4x, ten at 20x), because every message costs each onboard process its executor's overhead: the
stack's CPU grows with the /clock rate, not with the time scale. Frames follow the wall clock
times ``time_scale`` from an *anchor* (wall time, steps), at most ``MAX_CATCH_UP_FRAMES`` of
them per call; a sim further behind gives up the backlog instead of bursting. A frame ends early
at the step where a digital input changes (pawl, end stops, foot, tilt) and then carries the
board report, so however long the frames the onboard nodes see every input state, each at its
own instant of sim time. While the screw turns a frame lasts at most ``moving_frame_s``.

Takeoffs. A release stops the world (``defer_jumps``); the takeoff runs on the executor passed
in and no frame runs until it is in, so the nodes on sim time see no jump in time. The world
then resumes from the released state; the wall time the takeoff took is not made up (the anchor
moves). While the robot is locked with the screw at rest the takeoff is computed ahead
(:class:`~hopper_core.world.ahead.TakeoffAhead`), so a release usually finds it waiting.

Pacing (``pace_topic``). At 20x and more a few milliseconds of wall-time lag in an onboard
node are a second of robot time, so timeouts that model the robot would fail for a busy process
rather than a slow robot. With a pace topic the clock does not run more than ``pace_lead_s``
(at least a frame; while the screw turns, at most the short frame's lead) of sim time ahead of
the last stamp on it (a leap step of the long-horizon mode, below, is a barrier only). Each
input change is also a *barrier*: the clock waits until the paced
node has stamped that instant (it saw the change), or ``pace_event_wait_s`` of wall time. It
waits for the first stamp at start too, for at most ``pace_timeout_s``, then runs free. The
stamp the clock waits for releases the held frame at once (:meth:`Pacer.on_stamp` says so), not
at the next wall tick (a tick at 50x is half a second of robot time).

Heartbeat. While sim time stands still (a takeoff, the clock held) the last frame goes out
again every ``HOLD_HEARTBEAT_S`` of wall time: the world is paused but its sensors still answer,
so a supervisor judging freshness on a steady clock sees a live robot, and a dead simulator
(no messages at all) still looks dead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from typing import Protocol

from hopper_core.config import check, param
from hopper_core.dynamics.result import HopResult
from hopper_core.errors import ConfigError, HopperError
from hopper_core.params import HopperParams, load_params
from hopper_core.robot import (
    BoardReading,
    ServoReading,
    ServoRole,
    ServoSetpoint,
    load_servo_table,
)
from hopper_core.robot.board import DigitalOutput, WakeSettings, spring_safe
from hopper_core.world.actuators import StandInServos
from hopper_core.world.ahead import TakeoffAhead
from hopper_core.world.hibernation import BoardSleep, SleepEvent, SleepState
from hopper_core.world.hopper import HopperWorld, JumpRecord, JumpRequest, WorldParams

#: Whole frames of sim time one call may run to catch up with the wall clock (short frames
#: while the screw turns count by their length); further behind, the backlog is dropped (the
#: achieved factor says so) instead of bursting.
MAX_CATCH_UP_FRAMES = 3
#: Takeoffs the topic face keeps by their model inputs (a jump is a pure function of them).
TAKEOFFS_KEPT = 16
#: While sim time stands still the last frame is sent again at this wall-time period (see the
#: module docstring); a node restarted meanwhile also learns the time from it.
HOLD_HEARTBEAT_S = 0.1
# Sim-time comparisons: steps are summed floats, an instant must equal itself.
_EPS = 1e-9
_DO_POWER_CUT = int(DigitalOutput.POWER_CUT)
_DO_HEATER = int(DigitalOutput.HEATER)
Predict = Callable[[HopperParams, float, float, float, float], HopResult]


@dataclass(frozen=True)
class SimConfig:
    """The topic-face simulator's parameters (the sim node's); the world's are WorldParams."""

    servo_table: str = param("", "", "servo table YAML; empty = hopper_core's")
    physics_rate_hz: float = param(1000.0, "Hz", "world step rate", 1.0, 1e5)
    servo_rate_hz: float = param(50.0, "Hz", "servo/states rate (sim time)", 0.1, 1000.0)
    board_rate_hz: float = param(20.0, "Hz", "board/state rate (sim time)", 0.1, 1000.0)
    time_scale: float = param(1.0, "", "simulated seconds per wall second", 0.01, 100.0)
    clock_rate_hz: float = param(
        100.0,
        "Hz",
        "highest rate of /clock (and of servo/states) in wall time; each /clock advances "
        "whole servo periods",
        1.0,
        10000.0,
    )
    duration_s: float = param(
        0.0, "s", "stop after this much simulated time; 0 = run until stopped", 0.0, 1e7
    )
    params_file: str = param("", "", "mechanism parameter YAML; empty = packaged")
    pace_topic: str = param(
        "",
        "",
        "a hopper/state topic whose stamps the clock may not run ahead of (the cycle's); "
        "empty = free-running",
    )
    pace_lead_s: float = param(
        0.2, "s", "sim time the clock may run ahead of the paced node's last stamp", 0.0, 60.0
    )
    pace_event_wait_s: float = param(
        0.05,
        "s",
        "after an input changes, wall seconds the clock waits for the paced node to stamp "
        "that instant (it has seen the change) before going on",
        0.0,
        10.0,
    )
    moving_frame_s: float = param(
        0.1,
        "s",
        "while the screw turns, a frame (and the pace lead) lasts at most this much sim time, so "
        "the cycle sees the charge it stops at within it; 0 = whole frames",
        0.0,
        10.0,
    )
    pace_timeout_s: float = param(
        30.0,
        "s",
        "wall seconds without a paced message after which the clock runs free",
        0.1,
        3600.0,
    )
    leap_step_s: float = param(
        0.0,
        "s",
        "the long-horizon mode: while the robot rests and the power budget (or a hibernation) "
        "says nothing happens for a while, sim time leaps in steps of this much, one board "
        "report and one /clock per step; 0 = never leaps",
        0.0,
        86400.0,
    )
    leap_min_s: float = param(
        60.0,
        "s",
        "the shortest wait worth leaping (sim time); shorter waits run at full rate",
        0.0,
        86400.0,
    )
    rest_step_s: float = param(
        60.0, "s", "the world's rest step inside a leap (pack, panel, heat)", 0.1, 3600.0
    )
    sample_period_s: float = param(
        600.0,
        "s",
        "sim time between the world's ledger samples (PacedSim.samples; the sim node's "
        "world_log); at least one per leap step",
        1.0,
        86400.0,
    )

    def __post_init__(self) -> None:
        check(self)
        if 0.0 < self.leap_step_s < self.leap_min_s:
            raise ConfigError(
                f"leap_step_s ({self.leap_step_s}) must be at least leap_min_s ({self.leap_min_s})"
            )
        # The frame loop steps whole servo periods of whole physics steps.
        substeps = self.physics_rate_hz / self.servo_rate_hz
        if abs(substeps - round(substeps)) > _EPS or round(substeps) < 1:
            raise ConfigError(
                f"physics_rate_hz ({self.physics_rate_hz}) must be a whole multiple of "
                f"servo_rate_hz ({self.servo_rate_hz})"
            )


@dataclass(frozen=True)
class FrameEnd:
    """How a frame ended: the steps it took, and whether at an input change or a release."""

    steps: int
    input_changed: bool = False  # a barrier: the paced node must stamp this instant
    released: bool = False  # sim time stops until the takeoff is in


class Frames(Protocol):
    """What the pacer drives: a world stepped in frames (:class:`PacedSim`; fakes in tests)."""

    @property
    def time_s(self) -> float:
        """Simulated time now, s."""
        ...

    @property
    def screw_turning(self) -> bool:
        """The screw turns (short frames, short lead)."""
        ...

    def frame(self, steps: int) -> FrameEnd:
        """Step at most ``steps`` physics steps (fewer at an input change or a release), emit."""
        ...

    def takeoff_in(self) -> bool:
        """The released jump's takeoff is computed."""
        ...

    def land(self) -> None:
        """Play the computed takeoff from the released state."""
        ...

    def leap_target_s(self) -> float:
        """Sim time up to which nothing happens while the robot rests (the budget's next hop,
        the board's cut or wake); -inf when the world cannot leap now (moving, a takeoff)."""
        ...

    def leap(self, dt_s: float) -> FrameEnd:
        """Rest the world ``dt_s`` (whole frames) and emit one frame with the board."""
        ...


@dataclass
class Beat:
    """What one call of the pacer asks of the caller besides the frames it ran."""

    heartbeat: bool = False  # send the last frame again (sim time stands still)
    info: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


class Pacer:
    """The simulator's time policy over physics steps; wall time comes in as ``now`` (s)."""

    def __init__(self, config: SimConfig, now: float) -> None:
        c = config
        substeps = round(c.physics_rate_hz / c.servo_rate_hz)
        # Servo periods per frame: the fewest that keep /clock within clock_rate_hz of wall time.
        periods = max(1, math.ceil(c.servo_rate_hz * c.time_scale / c.clock_rate_hz - _EPS))
        self.steps_per_frame = periods * substeps
        self.dt_s = 1.0 / c.physics_rate_hz
        self.time_scale = c.time_scale
        self._steps_per_wall_s = c.time_scale * c.physics_rate_hz
        self._duration_steps = round(c.duration_s * c.physics_rate_hz) if c.duration_s else 0
        # At least a frame (a shorter lead would wait for the paced node every frame); the
        # input changes, the states that must not be missed, are held for separately.
        self._lead_s = max(c.pace_lead_s, self.frame_s)
        moving = max(1, round(c.moving_frame_s * c.servo_rate_hz))
        self._moving_steps = moving * substeps if c.moving_frame_s > 0.0 else 0
        self._moving_lead_s = min(max(c.pace_lead_s, moving / c.servo_rate_hz), self._lead_s)
        self._event_wait_s = c.pace_event_wait_s
        self._timeout_s = c.pace_timeout_s
        self.paced = bool(c.pace_topic)
        self._leap_step_s = c.leap_step_s
        self._leap_min_s = max(c.leap_min_s, self.frame_s)
        self._leaping = False  # the last thing run was a leap step
        self.leaps = 0  # leap steps taken
        self.leapt_s = 0.0  # sim time they covered
        self.steps = 0  # physics steps taken; whole frames end on multiples of steps_per_frame
        self.finished = False
        self.heartbeats = 0
        self.takeoff_wait_s = 0.0  # wall time sim time stood for takeoffs
        # Wall time the clock stood waiting for the paced node, from the instant of the call that
        # held it (one clock reading per call: the frames that call ran count as waiting).
        self.pace_wait_s = 0.0
        self.dropped_steps = 0.0  # backlog given up behind the wall clock (a busy machine)
        # Steps due = anchor steps + elapsed wall * scale * rate; None until the first frame.
        self._anchor_wall_s: float | None = None
        self._anchor_steps = 0
        self._started_wall_s: float | None = None
        self._ended_wall_s: float | None = None
        self._takeoff_since: float | None = None  # set while a released jump waits
        self._barrier_s = -math.inf  # the last input change, sim time
        self._barrier_wall_s = 0.0
        self._stamp_s = -math.inf  # the paced node's last stamp, sim time
        self._stamp_seen_s = now  # start-up counts as a wait for it
        self._blocked_since: float | None = None
        self._published_wall_s = -math.inf

    @property
    def frame_s(self) -> float:
        """Simulated time one whole frame advances (whole servo periods), s."""
        return self.steps_per_frame * self.dt_s

    @property
    def frame_wall_s(self) -> float:
        """Wall time of one whole frame at the asked scale: the caller's timer period, s."""
        return self.frame_s / self.time_scale

    def achieved_time_scale(self, now: float, sim_s: float) -> float:
        """Simulated seconds per wall second since the first frame (NaN before)."""
        if self._started_wall_s is None:
            return math.nan
        end = self._ended_wall_s if self._ended_wall_s is not None else now
        wall = end - self._started_wall_s
        return sim_s / wall if wall > 0.0 else math.nan

    def on_stamp(self, stamp_s: float, now: float) -> bool:
        """A stamp of the paced node; True when the clock stood waiting: tick now."""
        self._stamp_s = max(self._stamp_s, stamp_s)
        self._stamp_seen_s = now
        return self._blocked_since is not None and self._anchor_wall_s is not None

    def tick(self, now: float, frames: Frames) -> Beat:
        """Run the frames due at ``now`` (wall s), or hold, or wait for the takeoff."""
        beat = Beat()
        if self.finished:
            return beat
        if self._holds(now, frames, beat):
            if self._blocked_since is None:
                self._blocked_since = now
            beat.heartbeat = self._heartbeat(now)
            return beat
        if self._blocked_since is not None:
            # The paced node caught up: the wait is not made up, pacing restarts from here with
            # the frame it held back due at once (the wait before the start is not counted).
            if self._anchor_wall_s is not None:
                self.pace_wait_s += now - self._blocked_since
                self._anchor(now, self.steps + self._next_frame_steps(frames))
            self._blocked_since = None
        if self._anchor_wall_s is None:
            self._started_wall_s = now
            self._anchor(now, self.steps)
        if self._takeoff_since is not None:
            if not frames.takeoff_in():
                beat.heartbeat = self._heartbeat(now)
                return beat  # sim time waits for the takeoff; the caller's executor does not
            frames.land()
            self.takeoff_wait_s += now - self._takeoff_since
            self._takeoff_since = None
            self._anchor(now, self.steps)  # the wait is not made up
        dt = self._leap_dt(frames)
        if dt > 0.0:
            self._leap(now, frames, dt, beat)
            return beat
        anchor_wall_s = self._anchor_wall_s if self._anchor_wall_s is not None else now  # (set)
        due = self._anchor_steps + (now - anchor_wall_s) * self._steps_per_wall_s
        budget = self.steps + MAX_CATCH_UP_FRAMES * self.steps_per_frame
        while True:
            n = self._next_frame_steps(frames)
            if self.steps + n > due + 0.5 * n:
                return beat  # (due from its middle on: a timer at the frame period runs one)
            if self.steps + n > budget:
                self.dropped_steps += due - self.steps
                self._anchor(now, self.steps)
                return beat
            if self._frame(now, frames, n, beat):
                return beat  # a release or the end: nothing more this call
            if self._holds(now, frames, beat):
                self._blocked_since = now  # the stamp wakes it (on_stamp)
                return beat

    def _leap_dt(self, frames: Frames) -> float:
        """The next leap step's sim time (whole frames), 0 when the world does not leap now."""
        if self._leap_step_s <= 0.0:
            return 0.0
        target = frames.leap_target_s()
        if self._duration_steps:
            target = min(target, self._duration_steps * self.dt_s)
        wait = target - frames.time_s
        if not wait >= self._leap_min_s:
            return 0.0
        n = math.floor(min(wait, self._leap_step_s) / self.frame_s + _EPS)
        return n * self.frame_s

    def _leap(self, now: float, frames: Frames, dt_s: float, beat: Beat) -> None:
        """One leap step: a frame with the board ``dt_s`` later, and the full-rate frames
        restart there. Each step is a barrier for the paced node (the next waits for its stamp
        of this instant, at most ``pace_event_wait_s`` of wall time), not a lead: a node that
        answers slowly after a jump of its clock makes the leap wait, never stop it; the lead
        holds again from the first full-rate frame."""
        self._leaping = True
        end = frames.leap(dt_s)
        self.steps += end.steps
        self.leaps += 1
        self.leapt_s += end.steps * self.dt_s
        self._published_wall_s = now
        self._barrier_s, self._barrier_wall_s = frames.time_s, now
        self._anchor(now, self.steps)
        if self._duration_steps and self.steps >= self._duration_steps:
            beat.info.append(f"simulated {frames.time_s:.2f} s, stopping")
            self.finished = True
            self._ended_wall_s = now

    def _anchor(self, now: float, steps: int) -> None:
        self._anchor_wall_s, self._anchor_steps = now, steps

    def _frame(self, now: float, frames: Frames, n: int, beat: Beat) -> bool:
        """Run one frame of ``n`` steps (to the end at most); True if time stops after it."""
        if self._duration_steps:
            n = min(n, self._duration_steps - self.steps)
        self._leaping = False
        end = frames.frame(n)
        self.steps += end.steps
        self._published_wall_s = now
        if end.input_changed:
            self._barrier_s, self._barrier_wall_s = frames.time_s, now
        if end.released:
            self._takeoff_since = now
            return True
        if self._duration_steps and self.steps >= self._duration_steps:
            beat.info.append(f"simulated {frames.time_s:.2f} s, stopping")
            self.finished = True
            self._ended_wall_s = now
            return True
        return False

    def _next_frame_steps(self, frames: Frames) -> int:
        """Physics steps the next frame would take (short while the screw turns)."""
        n = self.steps_per_frame - self.steps % self.steps_per_frame
        return min(n, self._moving_steps) if self._turning(frames) else n

    def _turning(self, frames: Frames) -> bool:
        return self._moving_steps > 0 and frames.screw_turning

    def _holds(self, now: float, frames: Frames, beat: Beat) -> bool:
        """True while the paced node is more than the lead behind (and not timed out)."""
        if not self.paced:
            return False
        if now - self._stamp_seen_s > self._timeout_s:
            beat.warnings.append(
                f"nothing on the pace topic for {self._timeout_s:g} s of wall time: "
                "the clock runs free"
            )
            self.paced = False
            return False
        if self._stamp_s < self._barrier_s - _EPS:
            if now - self._barrier_wall_s <= self._event_wait_s:
                return True
            self._barrier_s = -math.inf  # (it published nothing for that instant: go on)
        if self._leaping:
            return False  # a leap waits for each step's stamp as a barrier only (see _leap)
        lead = self._moving_lead_s if self._turning(frames) else self._lead_s
        return frames.time_s - self._stamp_s > lead + _EPS

    def _heartbeat(self, now: float) -> bool:
        if now - self._published_wall_s < HOLD_HEARTBEAT_S:
            return False
        self._published_wall_s = now
        self.heartbeats += 1
        return True


@dataclass(frozen=True)
class Frame:
    """One frame to publish: servo readings, and the board (with the pose) when it is due."""

    time_s: float
    servos: list[ServoReading]
    board: BoardReading | None  # its period is due or an input changed
    pose: tuple[float, float, float]  # x, y (m), heading (rad) in the odom frame


@dataclass
class Output:
    """What one call of :class:`PacedSim` hands the caller to publish and log, in order."""

    landed: list[JumpRecord] = field(default_factory=list)  # before the frames
    frames: list[Frame] = field(default_factory=list)
    heartbeat: bool = False
    info: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)  # refusals of the world (diagnostics)
    samples: list[dict[str, float]] = field(default_factory=list)  # the world's ledger rows


class PacedSim:
    """A :class:`HopperWorld` on stand-in servos, stepped by a :class:`Pacer`.

    ``executor`` computes the takeoffs off the caller's thread (one at a time); ``now`` is the
    steady clock at construction (the start-up wait for the paced node counts from it).
    """

    def __init__(
        self,
        config: SimConfig,
        world_params: WorldParams,
        now: float,
        *,
        executor: Executor,
        predict: Predict | None = None,
    ) -> None:
        self.config = config
        self.table = load_servo_table(config.servo_table)
        self.servos = StandInServos(self.table)
        self._screw_id = self.table.by_role(ServoRole.SCREW).id
        self.world = HopperWorld(
            self.table,
            self.servos,
            params=world_params,
            hopper=load_params(config.params_file or None),
            predict=predict,
            defer_jumps=True,
        )
        self.pacer = Pacer(config, now)
        self._executor = executor
        # Takeoffs computed, by model inputs (written by the executor's callback, read here).
        self._computed: dict[tuple[float, float, float, float], HopResult] = {}
        self.ahead = TakeoffAhead(self.world, self._submit)  # while armed and still
        self._jump: Future[HopResult] | None = None
        self._inputs = self.world.digital_inputs()  # as last reported with a board
        self._board_period_s = 1.0 / config.board_rate_hz
        self._next_board_s = 0.0
        self._out = Output()
        #: The board's firmware for HIBERNATE (the sim node stands in for the board link).
        self.sleep = BoardSleep()
        self._hold_until_s = -math.inf  # the budget's next hop (sim s): nothing before it
        self._sample_period_s = config.sample_period_s
        self._next_sample_s = 0.0
        self.events: list[SleepEvent] = []  # the hibernations and wakes, in order

    def tick(self, now: float) -> Output:
        """The timer's call: whatever is due at ``now`` (steady s)."""
        beat = self.pacer.tick(now, self)
        out, self._out = self._out, Output()
        out.heartbeat = beat.heartbeat
        out.info += beat.info
        out.warnings += beat.warnings
        return out

    # ----- the long-horizon mode and the board's outputs -----------------------------------
    def hold(self, until_s: float | None) -> None:
        """The power budget says the next hop is not before ``until_s`` (sim s; None: a hop is
        allowed, or no time is foreseen): while the robot rests, sim time may leap up to it."""
        self._hold_until_s = -math.inf if until_s is None else until_s

    def interrupt(self) -> None:
        """A command came: the leap (if any) ends; the next budget may start another."""
        self._hold_until_s = -math.inf

    def command(self, setpoint: ServoSetpoint) -> bool:
        """A servo command: it ends a leap; applied (True), or ignored while the servos are cut
        off (False: unpowered, they hear nothing). CommandError if the table refuses it."""
        self.interrupt()
        if self.sleep.cut:
            return False
        self.servos.command(setpoint)
        return True

    def hibernate(self, settings: WakeSettings) -> None:
        """The board's HIBERNATE now: acknowledged, or BoardRefusedError as the board would."""
        self.sleep.request(settings, self.world.time_s, self.world.digital_inputs())

    @property
    def digital_outputs(self) -> int:
        """The board's own outputs: DO_POWER_CUT while asleep, DO_HEATER while it heats."""
        return (_DO_POWER_CUT if self.sleep.cut else 0) | (
            _DO_HEATER if self.world.heater_on else 0
        )

    def _judge_sleep(self) -> None:
        """The board's rules now (the cut, the wake), and the world obeying the cut."""
        w = self.world
        event = self.sleep.update(w.time_s, w.sensor_values()["solar_voltage"])
        if event is None:
            return
        self.events.append(event)
        self._out.info.append(f"board {event.state.value} at {event.time_s:.0f} s: {event.why}")
        w.power_cut = self.sleep.cut
        # Cut or powered up again, the servos lose their torque (RAM at its defaults).
        self.servos.power_off()
        self._next_board_s = self._next_sample_s = w.time_s  # out with this frame

    def on_stamp(self, stamp_s: float, now: float) -> Output:
        """A paced node's stamp (sim s); the frame it held back goes at once."""
        return self.tick(now) if self.pacer.on_stamp(stamp_s, now) else Output()

    @property
    def jump_pending(self) -> bool:
        """The world waits for a takeoff computed off the tick (sim time stopped)."""
        return self.world.pending_jump is not None

    def summary(self, now: float) -> str:
        """Where the robot went and what keeping time cost."""
        w, p = self.world, self.pacer
        return (
            f"{w.time_s:.1f} s simulated, {w.jump_count} jump(s), at ({w.x_m:.2f}, {w.y_m:.2f}) m, "
            f"{'upright' if w.upright else 'not upright'}, battery {w.soc * 100:.1f} %; "
            f"time scale {p.time_scale:g} asked, {p.achieved_time_scale(now, w.time_s):.2f} "
            f"achieved (wall time waiting: {p.takeoff_wait_s:.2f} s for takeoffs, "
            f"{self.ahead.hits} of {w.jump_count} computed ahead; "
            f"{p.pace_wait_s:.2f} s for the paced node; "
            f"{p.dropped_steps * p.dt_s:.2f} s of sim time given up behind the wall clock)"
        )

    # ----- Frames, for the pacer ------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.world.time_s

    @property
    def screw_turning(self) -> bool:
        return self.servos.velocity(self._screw_id) != 0.0

    def frame(self, steps: int) -> FrameEnd:
        world, dt = self.world, self.pacer.dt_s
        inputs = self._inputs
        taken, released = 0, False
        while taken < steps:
            try:
                world.step(dt)
            except HopperError as e:
                self._out.errors.append(f"world step failed: {e}")
            taken += 1
            if world.pending_jump is not None:
                self._jump = self._takeoff(world.pending_jump)
                released = True
                break
            if self.sleep.state is not SleepState.AWAKE:
                self._judge_sleep()
            if world.digital_inputs() != inputs:
                break  # an input changed: the frame ends here, so no state goes unreported
        changed = self._emit()
        if self._jump is None:
            self.ahead.update()
        return FrameEnd(taken, changed, released)

    def leap_target_s(self) -> float:
        if self._jump is not None or not self.world.at_rest:
            return -math.inf
        if not spring_safe(self.world.digital_inputs()):
            # A held spring is a hop under way (the board refuses HIBERNATE on the same rule):
            # its release is the cycle's next step, whatever the budget says of the next hop.
            return -math.inf
        if not self.world.upright:
            # A fallen robot is the cycle's to right, within seconds, and the budget's next hop
            # counts from the landing: a leap carried a lunar righting's settle past 1800 s, and
            # the cycle faulted a righting the mechanics had under way.
            return -math.inf
        state = self.sleep.state
        if state is SleepState.ASLEEP:
            return self.sleep.next_event_s()  # the companion is off: the board's own events
        if state is SleepState.GRACE:
            return self.sleep.cut_at_s
        return self._hold_until_s

    def leap(self, dt_s: float) -> FrameEnd:
        w = self.world
        steps = round(dt_s / self.pacer.dt_s)
        w.rest(steps * self.pacer.dt_s, self.config.rest_step_s)
        if self.sleep.state is not SleepState.AWAKE:
            self._judge_sleep()
        self._next_board_s = self._next_sample_s = w.time_s  # a report, a sample per step
        changed = self._emit()
        return FrameEnd(steps, changed)

    def takeoff_in(self) -> bool:
        return self._jump is None or self._jump.done()

    def land(self) -> None:
        future, self._jump = self._jump, None
        if future is None:
            return
        try:
            self._out.landed.append(self.world.resolve_jump(future.result()))
        except Exception as e:
            # The takeoff model failed on this release: say so and keep simulating (the spring
            # is spent, the robot stays where it is) rather than kill the stand-in.
            self.world.abandon_jump()
            self._out.errors.append(f"jump not simulated: {type(e).__name__}: {e}")

    # ----- internals ------------------------------------------------------------------------
    def _submit(self, request: JumpRequest) -> Future[HopResult]:
        """The takeoff of ``request`` off the caller's thread; one already computed for the
        same model inputs (a jump is a pure function of them) is handed back at once, so a
        mission of equal hops (a lunation's) computes its takeoff once."""
        key = request.model_inputs
        done = self._computed.get(key)
        if done is not None:
            future: Future[HopResult] = Future()
            future.set_result(done)
            return future
        future = self._executor.submit(self.world.compute_jump, request)
        future.add_done_callback(lambda f: self._keep(key, f))
        return future

    def _keep(self, key: tuple[float, float, float, float], future: Future[HopResult]) -> None:
        if future.cancelled() or future.exception() is not None:
            return
        self._computed[key] = future.result()
        while len(self._computed) > TAKEOFFS_KEPT:
            del self._computed[next(iter(self._computed))]

    def _takeoff(self, request: JumpRequest) -> Future[HopResult]:
        """The release's takeoff: the one computed ahead if its inputs match, else a new one."""
        return self.ahead.take(request.model_inputs) or self._submit(request)

    def _emit(self) -> bool:
        """Queue the frame (the board when due); True if an input changed since the last board."""
        w = self.world
        now = w.time_s
        servos = self.servos.readings(now)
        cut = self.sleep.cut
        if cut:  # unpowered: no servo answers the driver
            servos = [dataclasses.replace(r, online=False) for r in servos]
        inputs = w.digital_inputs()
        changed = inputs != self._inputs
        board: BoardReading | None = None
        if now + _EPS >= self._next_board_s or changed:
            self._inputs = inputs
            # While cut the link is down (the board link's HIBERNATING: an expected silence).
            board = dataclasses.replace(
                w.board(self.digital_outputs),
                protocol_version=1,
                firmware_version="sim",
                round_trip_time=0.0,
                link_up=not cut,
            )
            # On its grid; a frame longer than the board period reports once per frame.
            self._next_board_s = max(self._next_board_s + self._board_period_s, now + _EPS)
            if now + _EPS >= self._next_sample_s:
                self._out.samples.append(self.sample())
                self._next_sample_s = now + self._sample_period_s
        self._out.frames.append(Frame(now, servos, board, (w.x_m, w.y_m, w.heading_rad)))
        return changed

    def sample(self) -> dict[str, float]:
        """The world now for the ledger and the plots (SI units; energies since the start, J)."""
        w = self.world
        th = w.thermal.state
        return {
            "t_s": w.time_s,
            "soc": w.soc,
            "battery_v": w.battery_voltage_v,
            "solar_w": w.solar_power_w,
            "sun_elevation_deg": w.sun_elevation_deg,
            "core_c": th.core_c,
            "shell_c": th.shell_c,
            "heater_on": float(w.heater_on),
            "power_cut": float(w.power_cut),
            "jumps": float(w.jump_count),
            "x_m": w.x_m,
            "y_m": w.y_m,
            "harvest_j": w.harvest_j,
            "spilled_j": w.spilled_j,
            "stored_j": w.stored_j,
            "load_j": w.load_j,
            "heater_j": w.heater_j,
        }
