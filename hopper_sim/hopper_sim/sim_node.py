"""Simulation node: stands in for the servo driver and the board link over the same topics.

It publishes ``servo/states`` and ``board/state`` as the hardware drivers would, obeys
``servo/commands``, and publishes ``/clock`` so every other node can run on simulated time
(``use_sim_time``), faster than real time when ``time_scale`` > 1. Each jump it plays is
published on ``hopper/takeoff`` (source SIMULATED). The world itself is
:class:`hopper_core.world.hopper.HopperWorld`; this node only converts messages and keeps time.

Time keeping. A wall timer steps the world in *frames*: whole servo periods of simulated time,
as many per frame as keep ``/clock`` at or below ``clock_rate_hz`` of wall time (at 100 Hz: two
periods at 4x, ten at 20x). Every message costs each onboard process its executor's overhead,
so the stack's CPU grows with the /clock rate, not with the time scale. Each frame publishes ``/clock`` once, ``servo/states`` once (readings built
once, at the frame's end) and ``board/state`` when its period is due; the frames follow the
wall clock times ``time_scale``. A frame also ends early at the step where a digital input
changes (pawl, end stops, foot, tilt) and then publishes ``board/state``, so however long the
frames, the onboard nodes see every input state, each at its own instant of sim time. A release does not compute the jump inside the tick: the world
stops at the release (``defer_jumps``), the takeoff model runs on a worker thread, and the node
neither steps nor publishes ``/clock`` until it is in, so the nodes on sim time see no jump in
time while the executor keeps serving every callback in wall time. The world then resumes from
exactly the released state; the wall time the takeoff took is not made up afterwards. While the
robot is locked with the screw at rest the node computes that takeoff ahead, on the same thread
(a jump depends only on :attr:`~hopper_core.world.hopper.JumpRequest.model_inputs`), so a
release usually finds its result waiting and sim time does not stop at all. While sim time
stands still (a takeoff being computed, the clock held for a paced node) the last frame's
``servo/states``, ``board/state`` and ``/clock`` go out again every ``HOLD_HEARTBEAT_S`` of wall
time (the same instant: no timer fires): the world is paused but its sensors still answer, so the cycle (which judges freshness on a steady
clock) does not take a slow takeoff for a dead board, and a dead simulator still looks dead.

Pacing (``pace_topic``, the cycle's ``hopper/state`` in the sim profile). At 20x and more a
few milliseconds of wall-time lag in an onboard node are a second of robot time, so timeouts
that model the robot (the pawl must trip within 2 s) would fail for a busy process rather than
a slow robot. With a pace topic the clock does not run more than ``pace_lead_s`` of sim time
ahead of the last stamp on it (the stamp is the node's clock when it published): the clock
waits for the slowest consumer it is told of, as the takeoff pause does, and the achieved
factor says what that cost. Each input change (a frame that ends on one) is also a barrier: the
clock waits until the paced node has stamped that instant (it saw the change; a flight is
0.5 s, less than a frame at 50x), or ``pace_event_wait_s`` of wall time. It waits for the first message at start too (the cycle's
start-up is wall time), for at most ``pace_timeout_s`` of wall time, then runs free. The stamp
the clock waits for releases the held frame at once, in its own callback, not at the next wall
tick (a tick at 50x is half a second of robot time), and the short frames while the screw turns
are due by their own length, not a whole frame's. With the cycle's one prediction child per hop,
that took the sim profile at 50x asked from 22.9x to 26-31x on a quiet machine
(``benchmarks/bench_sim_speed.py``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from hopper_core.config import check, param
from hopper_core.dynamics import HopResult
from hopper_core.errors import CommandError, ConfigError, HopperError
from hopper_core.params import HopperParams, load_params
from hopper_core.robot import ServoRole, load_servo_table
from hopper_core.world import HopperWorld, JumpRequest, StandInServos, WorldParams
from hopper_core.world.ahead import TakeoffAhead
from hopper_msgs.msg import BoardState, HopperState, ServoCommands, ServoStates, TakeoffReport
from hopper_ros.convert import board_state, servo_state, setpoint, takeoff_report, time_msg
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run

#: Whole frames of sim time the timer may run in one callback to catch up with the wall clock
#: (short frames while the screw turns count by their length); a sim further behind than this
#: drops the backlog (its achieved factor says so) instead of bursting.
MAX_CATCH_UP_FRAMES = 3
#: While sim time stands still (a takeoff being computed, the clock held for a paced node) the
#: last frame's servo/states, board/state and /clock are sent again at this wall-time period:
#: the world is paused, its sensors still answer, so a supervisor that judges freshness on a
#: steady clock sees a live robot (and a dead simulator, no messages at all, as dead), and a
#: node restarted meanwhile learns the time.
HOLD_HEARTBEAT_S = 0.1
Predict = Callable[[HopperParams, float, float, float, float], HopResult]


@dataclass(frozen=True)
class SimNodeConfig:
    """The node's own parameters; the world's come from WorldParams (declared from its fields)."""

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

    def __post_init__(self) -> None:
        check(self)


class SimNode(Node):
    """Owns a :class:`HopperWorld`, steps it on a wall timer, publishes what hardware would."""

    def __init__(self, *, predict: Predict | None = None, **kwargs: Any) -> None:
        """``predict`` replaces the takeoff model (tests); ``kwargs`` go to rclpy's Node."""
        super().__init__("sim_node", **kwargs)

        p = declare_config(self, SimNodeConfig)
        world_params = declare_config(self, WorldParams)
        self._physics_rate_hz = float(p.physics_rate_hz)
        self._servo_rate_hz = float(p.servo_rate_hz)
        self._board_rate_hz = float(p.board_rate_hz)
        self._time_scale = float(p.time_scale)
        self._duration_s = float(p.duration_s)
        clock_rate_hz = float(p.clock_rate_hz)
        params_file = str(p.params_file)
        self._table = load_servo_table(str(p.servo_table))
        substeps = self._physics_rate_hz / self._servo_rate_hz
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ConfigError(
                f"physics_rate_hz ({self._physics_rate_hz}) must be a whole multiple of "
                f"servo_rate_hz ({self._servo_rate_hz})"
            )
        if not self._time_scale > 0.0:
            raise ConfigError(f"time_scale must be > 0, got {self._time_scale}")
        self._substeps = round(substeps)
        # Servo periods per frame: the fewest that keep /clock within clock_rate_hz of wall time.
        self._periods_per_frame = max(
            1, math.ceil(self._servo_rate_hz * self._time_scale / clock_rate_hz - 1e-9)
        )
        self._steps_per_frame = self._periods_per_frame * self._substeps
        self._dt_s = 1.0 / self._physics_rate_hz
        self._duration_steps = (
            round(self._duration_s * self._physics_rate_hz) if self._duration_s > 0.0 else 0
        )
        self._servos = StandInServos(self._table)
        self._screw_id = self._table.by_role(ServoRole.SCREW).id
        self._world = HopperWorld(
            self._table,
            self._servos,
            params=world_params,
            hopper=load_params(params_file or None),
            predict=predict,
            defer_jumps=True,
        )
        self._steps = 0  # physics steps taken; frames end on multiples of _steps_per_frame
        self._inputs = self._world.digital_inputs()  # as last published on board/state
        self._next_board_s = 0.0
        self._refused = 0
        self._last_refusal = ""
        self.finished = False
        # The takeoff runs here, off the executor; one jump at a time.
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-takeoff")
        self._ahead = TakeoffAhead(  # while armed and still
            self._world, lambda r: self._pool.submit(self._world.compute_jump, r)
        )
        self._jump: Future[HopResult] | None = None
        self._last_states: ServoStates | None = None
        self._last_board: BoardState | None = None
        self._last_clock: Clock | None = None
        self._published_wall_s = -math.inf
        self._heartbeats = 0
        # The takeoff computed ahead while armed, by its model inputs.
        # Wall pacing (steady clock): sim steps due = anchor steps + elapsed wall * scale * rate.
        self._anchor_wall_s: float | None = None
        self._anchor_steps = 0
        self._started_wall_s: float | None = None
        self._paused_wall_s = 0.0  # wall time spent waiting for takeoffs
        self._pause_started_s = 0.0
        self._ended_wall_s: float | None = None
        # At least a frame (a shorter lead would wait for the paced node every frame); the
        # input changes, the states that must not be missed, are held for separately.
        self._pace_lead_s = max(float(p.pace_lead_s), self.frame_s)
        # While the screw turns: short frames and a short lead (whole servo periods).
        periods = max(1, round(float(p.moving_frame_s) * self._servo_rate_hz))
        self._moving_steps = periods * self._substeps if p.moving_frame_s > 0.0 else 0
        self._moving_lead_s = max(float(p.pace_lead_s), periods / self._servo_rate_hz)
        self._pace_event_wait_s = float(p.pace_event_wait_s)
        self._barrier_s = -math.inf  # the last input change, sim time
        self._barrier_wall_s = 0.0
        self._pace_timeout_s = float(p.pace_timeout_s)
        self._paced = bool(p.pace_topic)
        self._pace_stamp_s = -math.inf  # the paced node's last stamp, sim time
        self._pace_seen_wall_s = time.monotonic()  # start-up counts as a wait for it
        self._pace_waited_s = 0.0  # wall time the clock stood waiting for the paced node
        self._pace_blocked_since: float | None = None
        self._dropped_steps = 0.0  # backlog given up behind the wall clock (a busy machine)
        if self._paced:
            self.create_subscription(HopperState, str(p.pace_topic), self._on_pace, 10)

        # Reliable: matches both rclpy's best-effort time source and reliable tools.
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._servo_pub = self.create_publisher(ServoStates, "servo/states", 10)
        self._board_pub = self.create_publisher(BoardState, "board/state", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self._takeoff_pub = self.create_publisher(TakeoffReport, "hopper/takeoff", 10)
        # Ground truth for tests and plots (never for the robot's own nodes): odom frame.
        self._truth_pub = self.create_publisher(Odometry, "sim/ground_truth", 10)
        self.create_subscription(ServoCommands, "servo/commands", self._on_commands, 10)
        frame_wall_s = self._steps_per_frame / self._physics_rate_hz / self._time_scale
        self.frame_timer = self.create_timer(frame_wall_s, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"ready: {len(self._table.servos)} servos from {self._table.source}, physics "
            f"{self._physics_rate_hz:.0f} Hz, time scale {self._time_scale:g}, /clock every "
            f"{self._steps_per_frame * self._dt_s * 1000:.0f} ms of sim time "
            f"({1.0 / frame_wall_s:.0f} Hz of wall time)"
        )

    @property
    def sim_time_s(self) -> float:
        return self._world.time_s

    @property
    def world(self) -> HopperWorld:
        return self._world

    @property
    def frame_s(self) -> float:
        """Simulated time one /clock advances (whole servo periods), s."""
        return self._steps_per_frame * self._dt_s

    @property
    def jumps_computed_ahead(self) -> int:
        """Releases that found their takeoff computed ahead (sim time did not stop for them)."""
        return self._ahead.hits

    @property
    def jump_pending(self) -> bool:
        """True while the world waits for a takeoff computed off the tick (sim time stopped)."""
        return self._world.pending_jump is not None

    @property
    def achieved_time_scale(self) -> float:
        """Simulated seconds per wall second since the first tick (NaN before)."""
        if self._started_wall_s is None:
            return math.nan
        end = self._ended_wall_s if self._ended_wall_s is not None else time.monotonic()
        wall = end - self._started_wall_s
        return self._world.time_s / wall if wall > 0.0 else math.nan

    def summary(self) -> str:
        """Where the robot went, printed when the node stops."""
        w = self._world
        return (
            f"{w.time_s:.1f} s simulated, {w.jump_count} jump(s), at ({w.x_m:.2f}, {w.y_m:.2f}) m, "
            f"{'upright' if w.upright else 'not upright'}, battery {w.soc * 100:.1f} %; "
            f"time scale {self._time_scale:g} asked, {self.achieved_time_scale:.2f} achieved "
            f"(wall time waiting: {self._paused_wall_s:.2f} s for takeoffs, "
            f"{self._ahead.hits} of {w.jump_count} computed ahead; "
            f"{self._pace_waited_s:.2f} s for the paced node; "
            f"{self._dropped_steps * self._dt_s:.2f} s of sim time given up behind the wall "
            "clock)"
        )

    def destroy_node(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()

    def _on_commands(self, msg: ServoCommands) -> None:
        for command in msg.commands:
            try:
                self._servos.command(setpoint(command))
            except CommandError as e:
                self._refused += 1
                self._last_refusal = str(e)
                self.get_logger().warning(f"refused servo command: {e}")

    def _on_pace(self, msg: HopperState) -> None:
        self._pace_stamp_s = max(
            self._pace_stamp_s, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        )
        self._pace_seen_wall_s = time.monotonic()
        if self._pace_blocked_since is not None and self._anchor_wall_s is not None:
            # The clock stood waiting for this stamp: go on now, not at the next timer tick
            # (at 50x a tick of 10 ms is half a second of robot time).
            self._tick()

    def _pace_holds(self, now_wall: float) -> bool:
        """True while the paced node is more than pace_lead_s behind (and not timed out)."""
        if not self._paced:
            return False
        if now_wall - self._pace_seen_wall_s > self._pace_timeout_s:
            self.get_logger().warning(
                f"nothing on the pace topic for {self._pace_timeout_s:g} s of wall time: "
                "the clock runs free"
            )
            self._paced = False
            return False
        if self._pace_stamp_s < self._barrier_s - 1e-9:
            if now_wall - self._barrier_wall_s <= self._pace_event_wait_s:
                return True
            self._barrier_s = -math.inf  # (it published nothing for that instant: go on)
        lead = self._moving_lead_s if self._screw_turning() else self._pace_lead_s
        return self._world.time_s - self._pace_stamp_s > min(lead, self._pace_lead_s) + 1e-9

    def _screw_turning(self) -> bool:
        return self._moving_steps > 0 and self._servos.velocity(self._screw_id) != 0.0

    def _tick(self) -> None:
        if self.finished:
            return
        now_wall = time.monotonic()
        if self._pace_holds(now_wall):
            if self._pace_blocked_since is None:
                self._pace_blocked_since = now_wall
            self._heartbeat(now_wall)
            return
        if self._pace_blocked_since is not None:
            # The paced node caught up: the wait is not made up, pacing restarts from here with
            # the frame it held back due at once.
            if self._anchor_wall_s is not None:  # (the wait before the start is not counted)
                self._pace_waited_s += now_wall - self._pace_blocked_since
                self._anchor_wall_s = now_wall
                self._anchor_steps = self._steps + self._next_frame_steps()
            self._pace_blocked_since = None
        if self._anchor_wall_s is None:
            self._anchor_wall_s = self._started_wall_s = now_wall
            self._anchor_steps = self._steps
        if self._jump is not None:
            if not self._jump.done():
                self._heartbeat(now_wall)
                return  # sim time waits for the takeoff; the executor does not
            self._land_takeoff(self._jump)
            self._jump = None
            self._paused_wall_s += now_wall - self._pause_started_s
            # The wait is not made up: pacing restarts from here.
            self._anchor_wall_s, self._anchor_steps = now_wall, self._steps
        due = self._anchor_steps + (now_wall - self._anchor_wall_s) * (
            self._time_scale * self._physics_rate_hz
        )
        budget = self._steps + MAX_CATCH_UP_FRAMES * self._steps_per_frame
        while True:
            n = self._next_frame_steps()
            if self._steps + n > due + 0.5 * n:
                return
            if self._steps + n > budget:
                # Behind by more than the catch-up allowance: drop the backlog.
                self._dropped_steps += due - self._steps
                self._anchor_wall_s, self._anchor_steps = now_wall, self._steps
                return
            self._frame()
            if self._jump is not None or self.finished:
                return
            if self._pace_holds(now_wall):
                self._pace_blocked_since = time.monotonic()  # the stamp wakes it (_on_pace)
                return

    def _next_frame_steps(self) -> int:
        """Physics steps the next frame would take (short while the screw turns)."""
        n = self._steps_per_frame - self._steps % self._steps_per_frame
        return min(n, self._moving_steps) if self._screw_turning() else n

    def _frame(self) -> None:
        """Step to the next frame boundary (or the release, or the end) and publish the frame."""
        world, dt = self._world, self._dt_s
        end = self._steps + self._next_frame_steps()
        if self._duration_steps:
            end = min(end, self._duration_steps)
        inputs = self._inputs
        while self._steps < end:
            try:
                world.step(dt)
            except HopperError as e:
                self._refuse(f"world step failed: {e}")
            self._steps += 1
            if world.pending_jump is not None:
                self._jump = self._takeoff(world.pending_jump)
                self._pause_started_s = time.monotonic()
                break
            if world.digital_inputs() != inputs:
                break  # an input changed: the frame ends here, so no state goes unpublished
        self._publish_frame()
        self._compute_ahead()
        if self._duration_steps and self._steps >= self._duration_steps and self._jump is None:
            self.get_logger().info(f"simulated {world.time_s:.2f} s, stopping")
            self.finished = True
            self._ended_wall_s = time.monotonic()

    def _takeoff(self, request: JumpRequest) -> Future[HopResult]:
        """The release's takeoff: the one computed ahead if its inputs match, else a new one."""
        ahead = self._ahead.take(request.model_inputs)
        return ahead or self._pool.submit(self._world.compute_jump, request)

    def _compute_ahead(self) -> None:
        """Armed with the screw at rest: start the takeoff this charge would make."""
        if self._jump is None:
            self._ahead.update()

    def _land_takeoff(self, future: Future[HopResult]) -> None:
        """The takeoff is in: the world plays it from the released state."""
        try:
            jump = self._world.resolve_jump(future.result())
        except Exception as e:
            # The takeoff model failed on this release: say so and keep simulating (the spring
            # is spent, the robot stays where it is) rather than kill the stand-in.
            self._world.abandon_jump()
            self._refuse(f"jump not simulated: {type(e).__name__}: {e}")
            return
        r = jump.result
        self.get_logger().info(
            f"jump {jump.number}: charge {jump.charge:.2f}, {r.takeoff_speed_mps:.2f} m/s at "
            f"{math.degrees(r.takeoff_angle_rad):.1f} deg, lands {r.landing_x_m:.2f} m ahead "
            f"{'upright' if r.landed_upright else 'on its side'}"
        )
        self._takeoff_pub.publish(
            takeoff_report(
                r, TakeoffReport.SOURCE_SIMULATED, jump.number, time_msg(jump.release_time_s)
            )
        )

    def _heartbeat(self, now_wall: float) -> None:
        """Sim time stands still: send the last frame's inputs again (see HOLD_HEARTBEAT_S)."""
        if now_wall - self._published_wall_s < HOLD_HEARTBEAT_S:
            return
        self._published_wall_s = now_wall
        if self._last_states is not None:
            self._servo_pub.publish(self._last_states)
        if self._last_board is not None:
            self._board_pub.publish(self._last_board)
        if self._last_clock is not None:
            # The same instant again: no timer fires, but a node (re)started while time stands
            # still learns the time, stamps its messages with it, and the pacing can go on.
            self._clock_pub.publish(self._last_clock)
        self._heartbeats += 1

    @property
    def heartbeats(self) -> int:
        """How often the last frame's inputs were sent again while sim time stood still."""
        return self._heartbeats

    def _publish_frame(self) -> None:
        """Inputs first, then /clock: a node whose clock reaches a frame has its inputs."""
        now = self._world.time_s
        stamp = time_msg(now)
        states = ServoStates()
        states.header.stamp = stamp
        states.header.frame_id = "servo_bus"
        states.servos = [servo_state(r, stamp) for r in self._servos.readings(now)]
        self._servo_pub.publish(states)
        self._last_states = states
        self._published_wall_s = time.monotonic()
        inputs = self._world.digital_inputs()
        if now + 1e-9 >= self._next_board_s or inputs != self._inputs:
            if inputs != self._inputs:
                self._barrier_s, self._barrier_wall_s = now, time.monotonic()
            self._inputs = inputs
            reading = self._world.board()
            reading.protocol_version, reading.firmware_version = 1, "sim"
            reading.round_trip_time = 0.0
            self._last_board = board_state(reading, stamp)
            self._board_pub.publish(self._last_board)
            self._publish_ground_truth(stamp)
            period = 1.0 / self._board_rate_hz
            # On its grid; a frame longer than the board period publishes once per frame.
            self._next_board_s = max(self._next_board_s + period, now + 1e-9)
        self._last_clock = Clock(clock=stamp)
        self._clock_pub.publish(self._last_clock)

    def _refuse(self, text: str) -> None:
        self._refused += 1
        self._last_refusal = text
        self.get_logger().error(text)

    def _publish_ground_truth(self, stamp: Any) -> None:
        """sim/ground_truth: the world's pose of the robot (odom frame, as the cycle's ``odom``)."""
        w = self._world
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x = w.x_m
        msg.pose.pose.position.y = w.y_m
        msg.pose.pose.orientation.z = math.sin(w.heading_rad / 2.0)
        msg.pose.pose.orientation.w = math.cos(w.heading_rad / 2.0)
        self._truth_pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if self._refused else DiagnosticStatus.OK,
            name=f"{self.get_name()}: world",
            hardware_id="sim",
            message=self._last_refusal or "running",
            values=[
                KeyValue(key="sim_time_s", value=f"{self._world.time_s:.3f}"),
                KeyValue(key="refused_commands", value=str(self._refused)),
                KeyValue(key="jumps", value=str(self._world.jump_count)),
                KeyValue(key="position_m", value=f"{self._world.x_m:.3f},{self._world.y_m:.3f}"),
                KeyValue(key="battery_soc", value=f"{self._world.soc:.4f}"),
                KeyValue(key="time_scale", value=str(self._time_scale)),
            ],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = time_msg(self._world.time_s)
        self._diag_pub.publish(array)


def main(args: list[str] | None = None) -> None:
    run(SimNode, args, summary=True)
