"""The cycle supervisor: everything the cycle node decides, without ROS and without a clock.

The node converts its messages to core types and calls in; every call takes the times the node
read (:class:`Clocks`: its own clock, sim time on the simulator, and the steady clock). The
supervisor answers with what to do, collected in :class:`Effects` and taken by the node after
each call: servo setpoints to publish, log lines, event-log lines, outcomes of operations,
takeoffs to publish, whether hopper/state, odom and hopper/path are due, what the prediction
worker should do, and the durable record to write. The takeoff model sits behind
:class:`Predictor` (the node's child process; a fake in tests).

What it owns, each rule written once:

* **inputs**: every board and servo sample is checked against the tables before it is used
  (garbage is dropped, counted and reads as silence); freshness on the steady clock; the
  start-up wait (UNKNOWN, saying what it waits for, until every input is in or the grace runs
  out); the energy budget and its staleness; the teleop arbiter and the deadman abort;
* **the control tick**: restore from the durable record, advance the controller, predict the
  takeoff before the release (and time the prediction out), count hops (and the release a fault
  hid), the odometry at each landing, what the durable record holds and when it changes; no
  exception escapes a tick (FAULT_INTERNAL, safe hold);
* **requests**: every service and the hop goal are begun here, and refused here with their
  ErrorCode and words (texts from :mod:`hopper_core.cycle.requests`); the hop goal is a
  :class:`HopGoalRun`, a sequence of steps the node advances (plan the charge for a range,
  bring a held charge to the goal's, hop), so a cancel, an abort or a fault in any step is a
  plain test;
* **what a hop did**: the observed edges (:mod:`hopper_core.cycle.observe`), the result's
  contents, the prediction beside them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field, fields, replace
from enum import Enum
from typing import Any, Protocol

from hopper_core import names
from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.config import check, param, param_fields
from hopper_core.cycle import requests
from hopper_core.cycle.controller import (
    CycleConfig,
    CycleController,
    Operation,
    Outcome,
    ScrewTurn,
    Sensors,
)
from hopper_core.cycle.hibernation import Hibernation, SleepAction
from hopper_core.cycle.machine import ErrorCode, Event, FaultCode, Phase, TransitionRefusedError
from hopper_core.cycle.observe import HopObserver, LandedPose, Observed
from hopper_core.cycle.odometry import HopOdometry, Pose2D
from hopper_core.cycle.persist import (
    CycleRecord,
    UnseenRelease,
    hops_after_restart,
    position_after_restart,
)
from hopper_core.cycle.persist import (
    load as load_record,
)
from hopper_core.cycle.startup import StartupGate, StartupState, waiting_for
from hopper_core.dynamics import rest_plan
from hopper_core.dynamics.result import HopResult, ballistic
from hopper_core.errors import CommandError, ConfigError
from hopper_core.params import HopperParams, load_params, nut_stroke_m
from hopper_core.robot import (
    MODE_WHEEL,
    BoardReading,
    DigitalInput,
    ServoReading,
    ServoTable,
    load_servo_table,
)
from hopper_core.robot.board import WakeSettings
from hopper_core.robot.plausibility import check_board, check_servo_readings
from hopper_core.robot.servo import ServoSetpoint
from hopper_core.teleop.arbiter import TeleopArbiter, TeleopInput

#: The longest timed wake the board counts (hopper-link HIBERNATE: ms in 32 bits), s.
MAX_WAKE_AFTER_S = 0xFFFFFFFF / 1000.0
#: Progress of a hop goal by phase (the feedback's 0..1).
PHASE_PROGRESS = {
    Phase.STEERING: 0.05,
    Phase.RETRACT: 0.15,
    Phase.CHARGE: 0.35,
    Phase.LOCKED: 0.7,
    Phase.RELEASE: 0.75,
    Phase.TAKEOFF: 0.8,
    Phase.FLIGHT: 0.85,
    Phase.LANDING: 0.9,
    Phase.SELF_RIGHTING: 0.95,
}
# Phases an operator letting go of the deadman stops (LOCKED waits: its release guard refuses).
_ABORTABLE = (Phase.RETRACT, Phase.CHARGE, Phase.STEERING, Phase.SELF_RIGHTING, Phase.DISCHARGE)
# Phases in which the pawl holds the charged spring.
_HELD = (Phase.CHARGE, Phase.LOCKED, Phase.RELEASE, Phase.DISCHARGE)
#: Phases in which, with no operation running, the control loop ticks at rest_rate_hz.
_AT_REST = (Phase.IDLE, Phase.LOCKED, Phase.FAULT)
#: hopper/state goes out at least this often (node clock), and at once on a change.
STATE_PERIOD_S = 0.05
#: The watchdog runs the tick when the node clock has not ticked for this many periods.
WATCHDOG_PERIODS = 3.0


@dataclass(frozen=True)
class SupervisorConfig:
    """The cycle's own parameters; its timeouts come from CycleConfig (declared from its fields)
    and its servos, ids, poses and limits from the servo table."""

    servo_table: str = param("", "", "servo table YAML; empty = hopper_core's")
    control_rate_hz: float = param(50.0, "Hz", "control loop rate", 1.0, 1000.0)
    rest_rate_hz: float = param(
        10.0,
        "Hz",
        "control loop rate at rest (IDLE, LOCKED or FAULT with nothing running); a request "
        "still starts at once and brings control_rate_hz back",
        1.0,
        1000.0,
    )
    teleop_timeout_s: float = param(
        0.5, "s", "teleop deadman times out after this (steady clock)", 0.05, 10.0
    )
    sensor_timeout_s: float = param(
        0.4,
        "s",
        "board/state or servo/states older than this = offline (steady clock)",
        0.05,
        10.0,
    )
    startup_grace_s: float = param(
        30.0,
        "s",
        "at start, wait this long for good first samples of every input before FAULT "
        "(steady clock)",
        0.1,
        3600.0,
    )
    prediction_timeout_s: float = param(
        60.0,
        "s",
        "a takeoff prediction (the model in a child process) not in after this (steady clock) "
        "ends the hop with TIMEOUT, the spring still locked",
        1.0,
        3600.0,
    )
    teleop_skew_s: float = param(
        2.0,
        "s",
        "teleop stamps further than this from this computer's wall clock are refused",
        0.01,
        3600.0,
    )
    gravity_mps2: float = param(
        EARTH_GRAVITY_MPS2, "m/s^2", "gravity for the takeoff prediction", 0.01, 100.0
    )
    mu_s: float = param(DEFAULT_MU_S, "", "static friction assumed for the prediction", 0.0, 10.0)
    mu_d: float = param(DEFAULT_MU_D, "", "dynamic friction assumed for the prediction", 0.0, 10.0)
    params_file: str = param("", "", "mechanism parameter YAML; empty = packaged")
    state_file: str = param(
        "", "", "where the cycle keeps its durable state (atomic JSON); empty = not kept"
    )
    event_log: str = param(
        "",
        "",
        "append-only fsync'd event log (JSON lines: phases, refusals, faults, hops); empty = none",
    )
    budget_timeout_s: float = param(
        5.0,
        "s",
        "power/budget older than this (steady clock) is unknown, and a charge is refused until "
        "a new one arrives; a graph without a power monitor never sends one and is not limited",
        0.5,
        3600.0,
    )
    odometry_from_rest: bool = param(
        True,
        "",
        "the landing model moves the robot: the odometry steps to where it predicts the robot "
        "rests (and by its righting's roll), and a range hop goal asks for that stand point "
        "(dynamics.rest_plan); off: both by the predicted COM range. Must agree with the "
        "world's tumble_to_rest in a simulator",
    )
    rest_table_dir: str = param(
        "~/.cache/hopper/rest-tables",
        "",
        "where the landing model's table of rest points over the charges (what a range hop "
        "is planned by with odometry_from_rest) is kept between runs, one file per parameter "
        "file, gravity, friction and model version; empty: not kept (each plan builds it, "
        "5-10 s in the planning child)",
    )
    refuse_unrightable: bool = param(
        True,
        "",
        "with odometry_from_rest (the landing model in use): refuse to trip the pawl when the "
        "takeoff prediction says the robot would come to rest in a pose its righting arm "
        "cannot right (the model's reason in the refusal; the spring stays locked: discharge "
        "it, or hop another charge); off: release it, and the righting's failure is a fault "
        "after the landing",
    )
    observed_resolution_s: float = param(
        0.1,
        "s",
        "an observed figure (a hop's flight time, its takeoff duration) whose board samples "
        "resolve it worse than this (the gaps before the samples that showed its two switch "
        "edges, node clock) is reported NaN, with the reason",
        0.001,
        10.0,
    )

    hibernate_after_s: float = param(
        60.0,
        "s",
        "the power monitor's planner says hibernate this long (node clock) without a break: "
        "the cycle discharges a held spring and asks the board to hibernate (0: never asks)",
        0.0,
        86400.0,
    )
    hibernate_retry_s: float = param(
        300.0,
        "s",
        "a hibernation the board refused, or a discharge before it that failed, is tried again "
        "after this (node clock)",
        1.0,
        86400.0,
    )

    def __post_init__(self) -> None:
        check(self)


class HopGoalFields(Protocol):
    """What a hop goal carries (hopper_msgs/Hop's goal; see Hop.action for each field)."""

    heading: float
    target: int
    charge_level: float
    range: float
    override_energy: bool


@dataclass(frozen=True, slots=True)
class Clocks:
    """The times of one call as the node read them, s."""

    node_s: float  # the node's clock (sim time on the simulator)
    steady_s: float  # the steady clock: freshness, timeouts, persistence
    wall_s: float = math.nan  # the wall clock (the teleop skew window), where it matters


class Predictor(Protocol):
    """The takeoff model behind the node (a child process on the robot)."""

    @property
    def alive(self) -> bool: ...

    def warm(self) -> None: ...

    def submit(
        self, params: HopperParams, charge: float, gravity: float, mu_s: float, mu_d: float
    ) -> Future[HopResult]: ...

    def stop(self, kill: bool = False) -> None: ...


@dataclass(frozen=True)
class Prediction:
    """A takeoff predicted before a release (published as SOURCE_PREDICTED)."""

    result: HopResult
    hop_number: int
    node_s: float  # when it was in


@dataclass(frozen=True)
class MeasuredHop:
    """A hop as the robot's sensors saw it (published in the result as SOURCE_MEASURED)."""

    hop_number: int
    charge_level: float
    spring_energy_j: float
    gravity_mps2: float
    takeoff_duration: Observed
    landed_upright: bool = False
    node_s: float = math.nan


@dataclass(frozen=True)
class EventLine:
    """One line for the durable event log (hopper_core.eventlog.EventLog's method ``kind``)."""

    kind: str
    args: tuple[Any, ...]
    fields: dict[str, Any]
    steady_s: float


@dataclass
class Effects:
    """What the node does after a call, in this order: publish ``commands``; log ``logs``;
    write ``events``; resolve ``outcomes``; publish ``takeoffs``; publish state, odometry and
    path when due; tell the worker; save ``record``."""

    commands: list[ServoSetpoint] = field(default_factory=list)
    logs: list[tuple[str, str]] = field(default_factory=list)  # (info|warning|error, text)
    events: list[EventLine] = field(default_factory=list)
    outcomes: list[Outcome] = field(default_factory=list)
    takeoffs: list[Prediction] = field(default_factory=list)
    phase_changed: bool = False
    state: bool = False
    odometry: bool = False
    path: bool = False
    record: CycleRecord | None = None
    #: Ask the board to hibernate with these settings (the node calls board/hibernate and
    #: hands the answer to :meth:`CycleSupervisor.on_hibernate_answer`).
    hibernate: WakeSettings | None = None


@dataclass(frozen=True)
class Begun:
    """The answer to a request: ErrorCode NONE and its run id, or a refusal."""

    code: int
    message: str
    run_id: int = 0

    @property
    def ok(self) -> bool:
        return self.code == ErrorCode.NONE and self.run_id != 0


@dataclass(frozen=True)
class StateView:
    """hopper/state's contents."""

    phase: Phase
    topology: int
    topology_name: str
    dof: int
    charge_level: float
    spring_energy_j: float
    bar5_length_m: float
    pawl_engaged: bool
    upright: bool
    foot_contact: bool
    heading_rad: float
    hop_count: int
    reach: tuple[float, float]
    range_reach: tuple[float, float]
    fault_code: int
    status: str


@dataclass
class HopResultView:
    """The Hop action's result (hopper_msgs/action/Hop) in core types."""

    error_code: int = 0
    error_msg: str = ""
    hop_number: int = 0
    measured: MeasuredHop | None = None
    prediction: Prediction | None = None
    charge_level: float = math.nan
    com_range_m: float = math.nan
    landing_distance_m: float = math.nan
    flight_time: Observed = field(default_factory=lambda: Observed(math.nan, math.nan))
    observed_note: str = ""
    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = math.nan
    landed_pose: LandedPose = LandedPose.UNKNOWN
    righted: bool = False
    spring_held: bool = False
    held_charge_level: float = 0.0


def ballistic_flight_time_s(result: HopResult) -> float:
    """Time of flight of the predicted takeoff back to the launch height, s."""
    vx = result.takeoff_speed_mps * math.cos(result.takeoff_angle_rad)
    vz = result.takeoff_speed_mps * math.sin(result.takeoff_angle_rad)
    return ballistic(vx, vz, result.gravity_mps2)[2]


def _rounded(value: float, digits: int) -> float | None:
    """A value for the durable-state change key (NaN as None: NaN never equals itself)."""
    return None if math.isnan(value) else round(value, digits)


class CycleSupervisor:
    """See the module docstring. ``spring_energy(charge)`` gives J, ``bar5_length(charge)`` m."""

    def __init__(
        self,
        config: SupervisorConfig,
        controller: CycleConfig,
        table: ServoTable,
        hopper: HopperParams,
        predictor: Predictor,
        *,
        spring_energy: Callable[[float], float],
        record: CycleRecord | None = None,
        sim_time: bool = False,
        durable: bool = False,
    ) -> None:
        self.config = config
        self.table = table
        self.hopper = hopper
        self.ctl = CycleController(controller)
        self.predictor = predictor
        self.spring_energy_of = spring_energy
        self.record = record
        self.sim_time = sim_time
        self.durable = durable  # a state file is kept: the record is written on a change
        self.control_period_s = 1.0 / config.control_rate_hz
        self.rest_period_s = max(self.control_period_s, 1.0 / config.rest_rate_hz)
        self.tick_period_s = self.control_period_s
        self.teleop = TeleopArbiter(config.teleop_timeout_s, config.teleop_skew_s)
        self.startup = StartupGate(config.startup_grace_s)
        self.fx = Effects()
        # Inputs.
        self.board: BoardReading | None = None
        self.servos: list[ServoReading] | None = None
        self._board_seen_s = self._servos_seen_s = -math.inf
        self._board_seen_steady = self._servos_seen_steady = -math.inf
        self._screw_turn = ScrewTurn()
        self.wake = WakeSettings()  # how the board is asked to wake (hopper_msgs/Hibernate's)
        self.hibernation = Hibernation(
            config.hibernate_after_s, config.hibernate_retry_s, self.wake.shutdown_s
        )
        self._sleep_run_id = 0  # the discharge the night asked for
        self._asked_wake_s = 0.0  # the timed wake of the last HIBERNATE asked (0: by light)
        self.dropped: dict[str, int] = {}
        self.last_drop = ""
        self._energy_ok = True
        self._budget_reason = ""  # the power monitor's words for its last no
        self._budget_until_node_s = math.nan  # node time a hop becomes possible (inf: never)
        self._budget_seen_steady: float | None = None  # None: no power monitor has spoken
        self._budget_stale_said = False
        # The loop.
        self.waiting_text = ""
        self._restored = False
        self._fault_logged = False
        self._logged_phase = Phase.UNKNOWN
        self._last_phase = Phase.UNKNOWN
        self._last_tick_steady_s = -math.inf
        self._state_sent_s = -math.inf
        self._last_published: tuple[Any, ...] = ()
        self.sent: dict[int, ServoSetpoint] = {}  # the commands in force, per servo id
        self.refusals = 0
        self.last_refusal = ""
        self._refusals_logged: set[str] = set()
        self._durable_error = ""
        self._saved_key: tuple[Any, ...] = ()
        # Hops, predictions, odometry.
        self.hop_count = record.hop_count if record is not None else 0
        self._unseen_release = UnseenRelease()
        self._prediction: Future[HopResult] | None = None
        self._prediction_run = 0
        self._prediction_since_steady = math.nan
        self._predicted: HopResult | None = None
        self.last_prediction: Prediction | None = None
        self.measured: MeasuredHop | None = None
        self.observer = HopObserver(config.observed_resolution_s)
        self._went_righting = False
        self._hop_heading = self._released_charge = math.nan
        self._righting_shift_m = 0.0  # the COM shift of the coming righting (the model's), m
        self.odometry = HopOdometry()
        self._odometry_hop = 0  # the hop the odometry's position was last moved for
        self.goal_active = False  # a hop goal drives the cycle (the node's action)
        # The distances a range hop can ask for (m): the COM ranges, or with odometry_from_rest
        # the stand points of the rest table (known at start when a table is kept on disk).
        self.reachable_range: tuple[float, float] | None = None
        self.rest_table_dir = os.path.expanduser(config.rest_table_dir) or None
        if config.odometry_from_rest and self.rest_table_dir is not None:
            kept = rest_plan.cached_rest_table(
                self.hopper, config.gravity_mps2, config.mu_s, config.mu_d, self.rest_table_dir
            )
            if kept is not None and not math.isnan(kept.reachable()[0]):
                self.reachable_range = kept.reachable()

    def reach_call(self) -> tuple[Any, ...] | None:
        """The range planner's reach to learn at start, ``fn(*args)`` for a child process (its
        answer to :meth:`reach_known`): the rest table's stand points with odometry_from_rest,
        the takeoff's COM ranges without; None when it is known already (a kept table)."""
        c = self.config
        if self.reachable_range is not None:
            return None
        if not c.odometry_from_rest:
            return (requests.com_reach, self.hopper, c.gravity_mps2, c.mu_s, c.mu_d)
        return (
            rest_plan.rest_reach,
            self.hopper,
            c.gravity_mps2,
            c.mu_s,
            c.mu_d,
            self.rest_table_dir,
        )

    def reach_known(self, answer: object) -> None:
        """The child's answer to :meth:`reach_call`: an interval, or the exception it raised
        (logged; the first range plan learns it instead)."""
        if isinstance(answer, BaseException):
            self._log(
                "warning", f"range planner's reach not learnt: {type(answer).__name__}: {answer}"
            )
            return
        if not isinstance(answer, tuple) or len(answer) != 2:
            return
        lo, hi = float(answer[0]), float(answer[1])
        if self.reachable_range is None and math.isfinite(lo) and math.isfinite(hi):
            self.reachable_range = (lo, hi)

    # ----- effects --------------------------------------------------------------------------
    def take_effects(self) -> Effects:
        """What the node must do now (see :class:`Effects`); the queue starts empty again."""
        fx, self.fx = self.fx, Effects()
        return fx

    def _log(self, level: str, text: str) -> None:
        self.fx.logs.append((level, text))

    def _event(self, t: Clocks, kind: str, *args: Any, **fields: Any) -> None:
        self.fx.events.append(EventLine(kind, args, fields, t.steady_s))

    def _commands(self, setpoints: list[ServoSetpoint], t: Clocks) -> None:
        screw = self.ctl.config.screw_id
        for sp in setpoints:
            self.sent[sp.id] = sp
            if sp.id == screw:  # the charge's bridge over lost readings steps here
                speed = sp.goal if sp.torque_enable and sp.mode == MODE_WHEEL else 0.0
                self._screw_turn.commanded(t.node_s, speed)
        self.fx.commands.extend(setpoints)

    def commands_in_force(self) -> list[ServoSetpoint]:
        """Every setpoint in force (for a new reader of servo/commands: a respawned driver)."""
        return sorted(self.sent.values(), key=lambda sp: sp.id)

    def refuse(self, t: Clocks, text: str, code: int = ErrorCode.NONE) -> None:
        """Count every refusal; log each distinct cause once per phase (not per key press);
        each goes to the event log with its ErrorCode (NONE when the caller has none)."""
        self.refusals += 1
        self.last_refusal = text
        self._event(t, "refusal", int(code), text)
        if text not in self._refusals_logged:
            self._refusals_logged.add(text)
            self._log("warning", text)

    def _refused(self, t: Clocks, code: int, message: str) -> Begun:
        self.refuse(t, message, code)
        return Begun(code, message)

    # ----- inputs ---------------------------------------------------------------------------
    def on_board(self, reading: BoardReading | str, t: Clocks) -> None:
        """A board report, or the reason it could not even be read (arrays that disagree).
        Distrust the boundary: an implausible report is dropped and counted, never acted on
        (it does not refresh the input either, so persistent garbage reads as silence). A
        report that says the link is down is honest news, not garbage."""
        if isinstance(reading, str):
            self._drop(t, names.BOARD_STATE, reading)
            return
        if reading.link_up:
            verdict = check_board(reading)
            if not verdict:
                self._drop(t, names.BOARD_STATE, verdict.reason)
                return
            # Inputs say something only while the link is up (BoardState.msg).
            self.observer.sample(reading.stamp, int(reading.digital_inputs))
        woke = self.hibernation.on_board(
            reading.link_up, t.steady_s - self._board_seen_steady, t.node_s
        )
        if woke:
            self._log("info", f"hibernation over: {woke}")
            self._event(t, "hibernation", "awake", woke)
        self.board = reading
        self._board_seen_s = t.node_s
        self._board_seen_steady = t.steady_s

    def on_servos(self, readings: list[ServoReading], t: Clocks) -> None:
        verdict = check_servo_readings(self.table, readings)
        if not verdict:
            self._drop(t, names.SERVO_STATES, verdict.reason)
            return
        for r in readings:  # the charge follows the screw over its readings' own stamps
            if r.id == self.ctl.config.screw_id and r.online:
                self._screw_turn.add(r.stamp, r.velocity)
        self.servos = readings
        self._servos_seen_s = t.node_s
        self._servos_seen_steady = t.steady_s

    def _drop(self, t: Clocks, stream: str, reason: str) -> None:
        """Count an implausible sample; log and event-log the first of each burst."""
        count = self.dropped.get(stream, 0) + 1
        self.dropped[stream] = count
        self.last_drop = f"{stream}: {reason}"
        if count == 1 or count % 100 == 0:
            self._log("warning", f"dropped implausible {stream} ({count} so far): {reason}")
            self._event(t, "dropped", stream, reason, count)

    def on_budget(
        self,
        hop_allowed: bool,
        t: Clocks,
        reason: str = "",
        time_to_next_hop_s: float = math.nan,
        hibernate: bool = False,
    ) -> None:
        """The power monitor's verdict: may the robot pay for a hop now; if not, the planner's
        words and how long (s of the node clock) until it may (inf: not foreseen, NaN: not
        said). An ENERGY_LOW refusal carries both, and the node time it becomes possible.
        ``hibernate``: the planner's decision is HIBERNATE (:mod:`~hopper_core.cycle.hibernation`)."""
        self.hibernation.on_decision(hibernate, reason.strip(), t.node_s)
        self._energy_ok = hop_allowed
        self._budget_seen_steady = t.steady_s
        self._budget_reason = reason.strip()
        wait = float(time_to_next_hop_s)
        self._budget_until_node_s = t.node_s + wait if math.isfinite(wait) and wait >= 0 else wait

    def energy_refusal(self, t: Clocks) -> str:
        """Why a charge is refused for energy: the budget's silence, else the planner's words
        and when a hop becomes possible ("" when the budget said nothing more)."""
        silent = self.budget_silent_s(t)
        if silent is not None:
            return f"the energy is unknown: power/budget silent for {silent:.1f} s"
        words = self._budget_reason
        until = self._budget_until_node_s
        if math.isinf(until):
            when = "no hop foreseen"
        elif math.isnan(until):
            when = ""
        else:
            when = f"a hop becomes possible in {max(0.0, until - t.node_s):.0f} s"
            when += f" (node time {until:.0f} s)"
        return "; ".join(part for part in (words, when) if part)

    def budget_silent_s(self, t: Clocks) -> float | None:
        """How long a power monitor that spoke has been silent beyond budget_timeout_s; None
        while its budget is fresh (or none ever came)."""
        seen = self._budget_seen_steady
        if seen is None:
            return None
        silent = t.steady_s - seen
        return silent if silent > self.config.budget_timeout_s else None

    def _energy_allows(self, steady: float) -> bool:
        """The last budget's verdict while it is fresh; False once a power monitor went silent
        (its last word may be stale: unknown is not a yes)."""
        seen = self._budget_seen_steady
        if seen is None:
            return True
        fresh = steady - seen <= self.config.budget_timeout_s
        if not fresh and not self._budget_stale_said:
            # Not a refusal (no one asked for anything yet): said once, in the log.
            self._log(
                "warning",
                f"power/budget silent for {steady - seen:.1f} s: the energy is unknown, charges "
                "are refused until a budget arrives",
            )
        self._budget_stale_said = not fresh
        return self._energy_ok and fresh

    def on_teleop(self, command: TeleopInput, t: Clocks) -> None:
        running = self.ctl.operation.value if self.ctl.operation else None
        decision = self.teleop.receive(command, t.steady_s, running, t.wall_s)
        if decision.kind == "refuse":
            self.refuse(t, decision.reason)
        elif decision.kind == "abort":
            sensors = self.sensors(t)
            if sensors is not None:
                try:
                    self.ctl.abort(sensors, decision.reason)
                except TransitionRefusedError as e:
                    self.refuse(t, str(e))
                self._resolve(t)
        elif decision.kind == "start":
            begun = self.begin(
                Operation(decision.operation),
                t,
                charge_level=decision.charge_level,
                heading_rad=decision.heading_rad,
            )
            if begun.ok:
                self.teleop.started()  # a refused key never touches a running supervision

    def sensors(self, t: Clocks) -> Sensors | None:
        """The controller's snapshot from the latest samples; None until both have arrived."""
        board, servos = self.board, self.servos
        if board is None or servos is None:
            return None
        c = self.ctl.config
        by_id = {s.id: s for s in servos}
        needed = (c.screw_id, c.pawl_id, c.righting_id, c.steering_id)
        # A driver that stopped publishing must not leave a stale "online" behind. Judged on the
        # steady clock in every profile: a dead simulator takes /clock with it, and the
        # supervisor must still see its inputs go silent.
        steady = t.steady_s
        stale = self.config.sensor_timeout_s
        servos_fresh = steady - self._servos_seen_steady <= stale
        board_fresh = steady - self._board_seen_steady <= stale
        online = servos_fresh and all(i in by_id and by_id[i].online for i in needed)
        di = board.digital_inputs
        screw = by_id.get(c.screw_id)
        steering = by_id.get(c.steering_id)
        righting = by_id.get(c.righting_id)
        return Sensors(
            time_s=t.node_s,
            pawl_engaged=bool(di & DigitalInput.PAWL_ENGAGED),
            nut_retracted=bool(di & DigitalInput.NUT_RETRACTED),
            nut_extended=bool(di & DigitalInput.NUT_EXTENDED),
            foot_contact=bool(di & DigitalInput.FOOT_CONTACT),
            upright=bool(di & DigitalInput.UPRIGHT),
            screw_velocity_rad_s=screw.velocity if screw and math.isfinite(screw.velocity) else 0.0,
            # Unknown (the servo offline, or not in the message) is NaN, never a number: the
            # controller then keeps the last known angle and holds there.
            steering_rad=steering.position
            if steering and math.isfinite(steering.position)
            else math.nan,
            # Asleep, the board cut the servos and its link goes quiet: not a fault.
            servos_online=online or self.hibernation.asleep,
            board_link_up=(board_fresh and board.link_up) or self.hibernation.asleep,
            deadman=self.teleop.deadman(steady),
            energy_ok=self._energy_allows(steady),
            steady_s=steady,
            screw_turned_rad=self._screw_turn.total_rad,
            righting_rad=righting.position
            if righting and righting.online and math.isfinite(righting.position)
            else math.nan,
            righting_load=righting.load if righting and righting.online else math.nan,
            righting_error=righting.error if righting and righting.online else 0,
        )

    # ----- start-up -------------------------------------------------------------------------
    def _waiting_for(self, t: Clocks, clock_running: bool) -> dict[str, str]:
        board, servos = self.board, self.servos
        c = self.ctl.config
        return waiting_for(
            t.node_s,
            self.config.sensor_timeout_s,
            None if board is None else self._board_seen_s,
            board is not None and board.link_up,
            None if servos is None else self._servos_seen_s,
            {} if servos is None else {s.id: s.online for s in servos},
            (c.screw_id, c.pawl_id, c.righting_id, c.steering_id),
            clock_running=clock_running,
        )

    def start_up(self, t: Clocks) -> bool:
        """True once start-up is over; until then the cycle stays UNKNOWN and says why. On sim
        time the node clock stands still (0) until the simulator's first /clock."""
        if self.startup.done:
            return True
        clock_running = not self.sim_time or t.node_s > 0.0
        verdict = self.startup.judge(t.steady_s, self._waiting_for(t, clock_running))
        if verdict.state is StartupState.WAITING:
            if verdict.text != self.waiting_text:
                self._log("info", f"start-up: {verdict.text}")
            self.waiting_text = verdict.text
            return False
        self.waiting_text = ""
        if verdict.state is StartupState.EXPIRED:
            self.ctl.start_up_failed(verdict.text, verdict.fault)
            # The safe hold goes out now: the control step waits for sensors that may never
            # come (a screw a dead predecessor left turning must stop all the same).
            self._commands(self.ctl.take_commands(), t)
            self._note_phase(t)
        else:
            self._log("info", "start-up: every input is in")
        return True

    def start_up_status(self, t: Clocks) -> bool:
        """The steady start-up timer: True once start-up is over (the timer can stop)."""
        done = self.start_up(t)
        self.fx.state = True
        return done

    # ----- the loop -------------------------------------------------------------------------
    def watchdog(self, t: Clocks) -> None:
        """(steady timer, sim time only) Run the tick when the node clock has stopped."""
        stalled = t.steady_s - self._last_tick_steady_s > WATCHDOG_PERIODS * self.tick_period_s
        if stalled and self.start_up(t):
            self.tick(t)

    def tick(self, t: Clocks) -> None:
        """The control tick. No exception escapes it: an error holds safe and latches
        FAULT_INTERNAL with its text; abort and discharge stay served."""
        self._last_tick_steady_s = t.steady_s
        try:
            self._step(t)
            # hopper/state at least every STATE_PERIOD_S (half a tick early: at the full rate
            # every second tick, at rest every tick); a change went out in the step already.
            since = t.node_s - self._state_sent_s  # < 0: the clock went back (a new sim)
            if since < 0.0 or since >= STATE_PERIOD_S - 0.5 * self.tick_period_s:
                self.fx.state = True
            self.pace_ticks()
        except Exception as e:
            text = f"{type(e).__name__}: {e}"
            steering = math.nan
            try:
                snapshot = self.sensors(t)
                steering = snapshot.steering_rad if snapshot is not None else math.nan
            except Exception:
                pass
            self._commands(self.ctl.internal_fault(text, steering), t)
            self._note_phase(t)
            self._resolve(t)
            self.fx.state = True

    def _night(self, t: Clocks, sensors: Sensors) -> None:
        """The planner's HIBERNATE, acted on at rest: a held spring discharged, then the board
        asked (:mod:`~hopper_core.cycle.hibernation`)."""
        ctl = self.ctl
        idle = not ctl.busy and not self.goal_active and ctl.phase in (Phase.IDLE, Phase.LOCKED)
        action = self.hibernation.step(t.node_s, idle, ctl.phase is Phase.LOCKED)
        words = self.hibernation.words or "the planner says hibernate"
        if action is SleepAction.DISCHARGE:
            self._log("info", f"discharging the spring for the night ({words})")
            begun = self.begin(Operation.DISCHARGE, t)
            if begun.ok:
                self._sleep_run_id = begun.run_id
            else:
                self.hibernation.discharge_failed(t.node_s)
        elif action is SleepAction.ASK:
            self._log("info", f"asking the board to hibernate ({words})")
            self._event(t, "hibernation", "asked", words)
            self.fx.hibernate = self.wake_settings(t)
            self._asked_wake_s = self.fx.hibernate.wake_after_s

    def asleep_refusal(self, word: str, t: Clocks) -> tuple[int, str] | None:
        """While the robot hibernates, the refusal of any request (an energy decision: a
        mission asks again when the planner says); None when it is awake."""
        if not self.hibernation.asleep:
            return None
        words = "the robot hibernates (the board cuts the servos)"
        said = self.energy_refusal(t)
        return requests.refusal(
            word, self.ctl.phase, ErrorCode.ENERGY_LOW, f"{words}; {said}" if said else words
        )

    def wake_settings(self, t: Clocks) -> WakeSettings:
        """How the board is asked to wake: by light, and by time when the planner says when the
        next hop is (its time to the next hop; a board cut in daylight waits for dark before
        light can wake it, and a robot put to sleep to charge must wake for its hop)."""
        until = self._budget_until_node_s
        if not (math.isfinite(until) and until > t.node_s):
            return self.wake
        return replace(self.wake, wake_after_s=min(until - t.node_s, MAX_WAKE_AFTER_S))

    def on_hibernate_answer(self, code: int, message: str, t: Clocks) -> None:
        """The board's answer to the night's HIBERNATE (board/hibernate's code and words)."""
        ok = code == ErrorCode.NONE
        self.hibernation.answered(ok, t.node_s)
        if ok:
            text = (
                f"the board acknowledged HIBERNATE: the servos and this computer are cut in "
                f"{self.wake.shutdown_s:.0f} s, they wake by light"
                + (f" or in {self._asked_wake_s:.0f} s" if self._asked_wake_s > 0.0 else "")
            )
            self._log("info", text)
            self._event(t, "hibernation", "asleep", text)
        else:
            retry = self.config.hibernate_retry_s
            self.refuse(
                t, f"hibernate refused by the board ({message}); asked again in {retry:.0f} s"
            )

    def pace_ticks(self) -> bool:
        """The tick's period: rest_rate_hz while nothing runs in IDLE, LOCKED or FAULT (the
        robot recharging between hops), control_rate_hz otherwise. True if it changed."""
        ctl = self.ctl
        resting = not ctl.busy and ctl.phase in _AT_REST and not self.goal_active
        period = self.rest_period_s if resting else self.control_period_s
        changed = period != self.tick_period_s
        self.tick_period_s = period
        return changed

    def _step(self, t: Clocks) -> None:
        if not self.start_up(t):
            self._state_if_changed(t)
            return
        sensors = self.sensors(t)
        if sensors is None:
            return
        if not self._restored and self.ctl.phase is Phase.UNKNOWN:
            self._restored = True
            self._restore(sensors)
        if not self.ctl.busy:
            self.teleop.idle()
        elif not sensors.deadman and self.ctl.phase in _ABORTABLE:
            self.ctl.abort(sensors, "teleop deadman released")
            self.teleop.idle()
        setpoints = self.ctl.update(sensors)
        self._predict_if_needed(t)
        self._commands(setpoints, t)
        self._night(t, sensors)
        if self.ctl.phase is Phase.TAKEOFF and self._predicted is not None:
            self.hop_count += 1
            self._predicted = None
        self._count_unseen_release(sensors)
        self._note_phase(t)
        self._resolve(t)
        self._state_if_changed(t)
        self._persist(t)

    def _restore(self, sensors: Sensors) -> None:
        rec = self.record
        if rec is None:
            return
        self.ctl.restore(
            rec.charge_level,
            rec.heading_rad,
            sensors.pawl_engaged,
            sensors.nut_retracted,
            steering_rad=rec.steering_rad,
        )
        self.hop_count = hops_after_restart(rec, sensors.pawl_engaged)
        x, y = position_after_restart(rec, self.hop_count)
        yaw = rec.heading_rad if math.isfinite(rec.heading_rad) else 0.0
        travelled = rec.travelled_m if math.isfinite(rec.travelled_m) else math.nan
        self.odometry = HopOdometry(start=Pose2D(x, y, yaw), travelled_m=travelled)
        self._odometry_hop = self.hop_count
        self._log(
            "info",
            f"restored: hop {self.hop_count}, heading {rec.heading_rad:.3f} rad, "
            f"charge {rec.charge_level:.2f} ({rec.charge_confidence}), was {rec.phase}",
        )

    def _count_unseen_release(self, sensors: Sensors) -> None:
        """A release ordered before a fault hid its TAKEOFF is a hop once the pawl shows free."""
        if self._unseen_release.update(
            self.ctl.phase.name, sensors.pawl_engaged, sensors.board_link_up
        ):
            self.hop_count += 1
            self._odometry_lost()
            self._log(
                "warning",
                f"hop {self.hop_count}: the release ordered before the fault happened "
                "(its distance is not known: position unknown)",
            )

    def _odometry_lost(self) -> None:
        self.odometry.lost()
        self._odometry_hop = self.hop_count

    def _note_phase(self, t: Clocks) -> None:
        """Log each entry to FAULT once, at ERROR, with its code and text; every phase change
        and fault also goes to the event log."""
        ctl = self.ctl
        if ctl.phase is Phase.FAULT and not self._fault_logged:
            code = ctl.fault_code
            name = code.name if isinstance(code, FaultCode) else str(code)
            self._log("error", f"FAULT {name} (fault_code {int(code)}): {ctl.fault_text}")
            self._event(t, "fault", int(code), ctl.fault_text, name=name)
        self._fault_logged = ctl.phase is Phase.FAULT
        if ctl.phase is not self._logged_phase:
            self._event(t, "phase", self._logged_phase.name, ctl.phase.name, hop=self.hop_count)
            self._logged_phase = ctl.phase

    def _resolve(self, t: Clocks) -> None:
        """A phase change is observed and wakes the feedback; an outcome goes to its waiter."""
        if self.ctl.phase is not self._last_phase or self.ctl.outcome is not None:
            if self.ctl.phase is not self._last_phase:
                self._refusals_logged.clear()  # a cause refused again in a new phase is news
                self._observe_phase(t, self._last_phase, self.ctl.phase)
            self._last_phase = self.ctl.phase
            self.fx.phase_changed = True
        if self.ctl.outcome is not None:
            self.fx.outcomes.append(self.ctl.outcome)
            outcome = self.ctl.outcome
            if outcome.run_id == self._sleep_run_id and outcome.code is not ErrorCode.NONE:
                self.hibernation.discharge_failed(t.node_s)

    # ----- durable state --------------------------------------------------------------------
    def _persist(self, t: Clocks) -> None:
        """The durable record when something in it changed (the node writes it at once, before
        the next command goes out: a kill -9 in RELEASE must not lose the hop)."""
        if not self.durable:
            return
        if self._durable_error:
            error, self._durable_error = self._durable_error, ""
            self.refuse(t, error)
        ctl = self.ctl
        charge = ctl.charge_level if ctl.phase in _HELD else 0.0
        pose = self.odometry.pose
        key = (
            ctl.phase,
            self.hop_count,
            _rounded(charge, 2),
            _rounded(ctl.heading_rad, 3),
            _rounded(ctl.steering_seen_rad, 3),
            _rounded(pose.x_m, 3),
            _rounded(pose.y_m, 3),
            self._odometry_hop,
            int(ctl.fault_code),
        )
        if key == self._saved_key:
            return
        self.fx.record = CycleRecord(
            phase=ctl.phase.name,
            charge_level=charge,
            charge_confidence="unknown" if math.isnan(charge) else "integrated",
            hop_count=self.hop_count,
            heading_rad=ctl.heading_rad,
            steering_rad=ctl.steering_seen_rad,
            x_m=pose.x_m,
            y_m=pose.y_m,
            travelled_m=self.odometry.travelled_m,
            odometry_hop=self._odometry_hop,
            fault_code=int(ctl.fault_code),
            fault_text=ctl.fault_text,
            saved_at_s=t.node_s,
        )
        self._saved_key = key

    def record_not_written(self, text: str) -> None:
        """The node could not write the record: the next tick says so and writes again."""
        self._durable_error = text
        self._saved_key = ()

    # ----- the takeoff prediction -------------------------------------------------------------
    def _predict_if_needed(self, t: Clocks) -> None:
        ctl = self.ctl
        # One prediction per run: once it is in, the child is let go even though the run
        # goes on (a new one would load the kernel again for nothing: 60 MB, 1.2 s of CPU).
        needs_prediction = (
            ctl.operation in (Operation.HOP, Operation.RELEASE)
            and self._prediction_run != ctl.run_id
        )
        if needs_prediction and self._prediction is None:
            self.predictor.warm()  # the child loads the kernel while the spring charges
        if ctl.awaiting_prediction and self._prediction is None:
            self._prediction_run = ctl.run_id
            self._prediction_since_steady = t.steady_s
            self._prediction = self.predictor.submit(
                self.hopper,
                ctl.charge_level,
                self.config.gravity_mps2,
                self.config.mu_s,
                self.config.mu_d,
            )
        if self._prediction is None:
            if not needs_prediction and self.predictor.alive:
                self.predictor.stop()  # the hop is over (or was aborted): let the child go
            return
        if not self._prediction.done():
            waited = t.steady_s - self._prediction_since_steady
            if waited > self.config.prediction_timeout_s:
                self._prediction_timed_out(t, waited)
            return
        future, self._prediction = self._prediction, None
        self.predictor.stop()
        if self._prediction_run != ctl.run_id:
            return  # its run was aborted meanwhile: a stale prediction is not published
        sensors = self.sensors(t)
        try:
            result = future.result()
            if ctl.awaiting_prediction:
                unrightable = self._unrightable(result)
                if unrightable:
                    self.refuse(t, unrightable, ErrorCode.INVALID_ARGUMENT)
                    if sensors is not None:
                        ctl.abort(sensors, unrightable, ErrorCode.INVALID_ARGUMENT)
                rest = result.rest
                roll = math.nan  # no landing model: only the timeout judges a righting
                why = ""
                if rest is not None and rest.righting is not None:
                    # A pose the model says the arm cannot right: 0, fault once it is out.
                    roll = rest.righting.duration_s if rest.righting.success else 0.0
                    why = rest.righting.reason
                if not unrightable:
                    ctl.set_prediction(ballistic_flight_time_s(result), roll, why)
        except Exception as e:
            self.refuse(t, f"takeoff prediction failed: {type(e).__name__}: {e}")
            if sensors is not None:
                ctl.abort(sensors, f"no takeoff prediction: {e}")
            return
        self._predicted = result
        prediction = Prediction(result, self.hop_count + 1, t.node_s)
        self.last_prediction = prediction
        self.fx.takeoffs.append(prediction)
        self._event(
            t,
            "takeoff",
            self.hop_count + 1,
            "predicted",
            charge=result.charge,
            speed_mps=result.takeoff_speed_mps,
            angle_rad=result.takeoff_angle_rad,
            range_m=result.range_m,
            apex_m=result.apex_m,
        )
        self._event(t, "energy", self.hop_count + 1, spring_j=result.spring_energy_j)

    def _unrightable(self, result: HopResult) -> str:
        """The refusal of a release whose predicted rest the arm cannot right ('' = release);
        only with ``refuse_unrightable``, the landing model in use (``odometry_from_rest``)
        and a rest it found."""
        rest, c = result.rest, self.config
        if not (c.refuse_unrightable and c.odometry_from_rest) or rest is None or not rest.at_rest:
            return ""
        r = rest.righting
        if rest.upright or (r is not None and r.success):
            return ""
        why = r.reason if r is not None and r.reason else "the model has no righting for it"
        return (
            f"hop at charge {result.charge:.3f} not released: the landing model says the robot "
            f"would rest {rest.pose.value.replace('_', ' ')} {rest.rest_x_m:.2f} m ahead, and "
            f"its righting arm cannot right it ({why}); the spring stays locked: discharge it "
            "or hop another charge"
        )

    def _prediction_timed_out(self, t: Clocks, waited_s: float) -> None:
        """The model's child did not answer in time (a hung or starved process): it is killed
        and the hop ends with TIMEOUT before the pawl trips; the spring stays locked."""
        self._prediction = None
        self.predictor.stop(kill=True)
        text = (
            f"no takeoff prediction after {waited_s:.1f} s (prediction_timeout_s "
            f"{self.config.prediction_timeout_s:g}): the pawl was not tripped"
        )
        self.refuse(t, text, ErrorCode.TIMEOUT)
        sensors = self.sensors(t)
        if sensors is not None and self.ctl.awaiting_prediction:
            self.ctl.abort(sensors, text, ErrorCode.TIMEOUT)

    # ----- what a hop did (observed) and where it went (odometry) ----------------------------
    def _observe_phase(self, t: Clocks, before: Phase, phase: Phase) -> None:
        """A hop's phases as the robot saw them; a touchdown moves the odometry."""
        if before is Phase.LANDING:
            self.observer.at_rest()  # the pose the robot came to rest in, by its tilt switch
        if phase is Phase.RELEASE:
            self.observer.start()
            self._went_righting = False
        elif phase is Phase.TAKEOFF:
            self._hop_heading = self.ctl.heading_rad
            lp = self.last_prediction
            self._released_charge = lp.result.charge if lp is not None else math.nan
        elif phase is Phase.LANDING and before is Phase.FLIGHT:
            self._record_landing(t)
        elif phase is Phase.SELF_RIGHTING:
            self._went_righting = True
        if before is Phase.SELF_RIGHTING and phase is Phase.IDLE and self.upright(t):
            self.odometry.shift(self._hop_heading, self._righting_shift_m)
            self._righting_shift_m = 0.0
            self.fx.odometry = self.fx.path = True
        if phase in (Phase.IDLE, Phase.STEERING, Phase.LOCKED):
            self.odometry.turned(self.ctl.heading_rad)

    def _record_landing(self, t: Clocks) -> None:
        charge = self._released_charge
        self.measured = MeasuredHop(
            hop_number=self.hop_count,
            charge_level=charge,
            spring_energy_j=self.spring_energy_of(charge) if math.isfinite(charge) else math.nan,
            gravity_mps2=self.config.gravity_mps2,
            takeoff_duration=self.observer.takeoff_duration(),
            node_s=t.node_s,
        )
        prediction = self.last_prediction
        if prediction is None or prediction.hop_number != self.hop_count:
            self.refuse(t, f"hop {self.hop_count}: no prediction of its own; position unknown")
            self._odometry_lost()
            return
        rest = prediction.result.rest
        distance = prediction.result.range_m
        self._righting_shift_m = 0.0
        if self.config.odometry_from_rest and rest is not None and rest.at_rest:
            # Where the landing model says it comes to rest (the tumble), and the COM shift a
            # righting that succeeds adds (see hopper_core.cycle.odometry).
            distance = rest.rest_x_m
            if rest.righting is not None and rest.righting.success:
                self._righting_shift_m = rest.righting.com_shift_m
        try:
            self.odometry.hop(self._hop_heading, distance, self.hop_count)
        except CommandError as e:
            self.refuse(t, f"odometry: {e}; position unknown")
            self._odometry_lost()
            return
        self._odometry_hop = self.hop_count
        self.fx.odometry = self.fx.path = True

    def path_poses(self) -> list[Pose2D]:
        return [self.odometry.start, *(landing.pose for landing in self.odometry.landings)]

    # ----- requests -------------------------------------------------------------------------
    def begin(
        self, operation: Operation, t: Clocks, override_energy: bool = False, **kwargs: float
    ) -> Begun:
        """Start ``operation``, or refuse it with its code and words. ``override_energy``: the
        operator's override of the energy planner (a charge, a hop); when it overrides a no, the
        event log records it with the planner's words."""
        word = requests.WORDS[operation]
        ctl = self.ctl
        sensors = self.sensors(t)
        if sensors is None:
            return self._refused(
                t,
                *requests.refusal(
                    word, ctl.phase, ErrorCode.HARDWARE_FAULT, "no board/state or servo/states yet"
                ),
            )
        asleep = self.asleep_refusal(word, t)
        if asleep is not None:
            return self._refused(t, *asleep)
        phase_refusal = requests.wrong_phase(operation, ctl.phase, ctl.busy)
        if phase_refusal is not None:
            return self._refused(t, *phase_refusal)
        overrides = override_energy and not sensors.energy_ok
        try:
            ctl.start(operation, sensors, override_energy=override_energy, **kwargs)
        except TransitionRefusedError as e:
            reason = e.reason
            if e.code is ErrorCode.ENERGY_LOW:
                reason = self.energy_refusal(t) or reason
            return self._refused(t, *requests.refusal(word, ctl.phase, e.code, reason))
        except CommandError as e:
            code = ErrorCode.BUSY if ctl.busy else ErrorCode.INVALID_ARGUMENT
            return self._refused(t, *requests.refusal(word, ctl.phase, code, str(e), ctl.busy))
        if overrides:
            said = self.energy_refusal(t) or "the energy budget said no"
            text = f"{word}: energy overridden by the operator ({said})"
            self._log("warning", text)
            self._event(t, "override", word, said)
        self.last_prediction = None  # a result never carries an earlier hop's prediction
        # The operation's first commands go out now, not at the next control tick.
        self._commands(ctl.take_commands(), t)
        self._note_phase(t)
        self.pace_ticks()
        return Begun(ErrorCode.NONE, "", ctl.run_id)

    def check_charge(self, level: float, t: Clocks) -> Begun | float:
        """A charge service's level, checked; a refusal (with its code) otherwise."""
        try:
            return requests.check_charge(level)
        except requests.RequestRefusedError as e:
            return self._refused(t, *requests.refusal("charge", self.ctl.phase, e.code, e.message))

    def check_steer(self, heading_rad: float, t: Clocks) -> Begun | float:
        """A steer service's heading, checked against the reach now; a refusal otherwise."""
        sensors = self.sensors(t)
        try:
            reach = self.ctl.reachable_headings(sensors) if sensors else (-math.inf, math.inf)
            return requests.check_heading(heading_rad, reach)
        except requests.RequestRefusedError as e:
            return self._refused(t, *requests.refusal("steer", self.ctl.phase, e.code, e.message))

    def charge_steps(self, requested: float) -> list[requests.Step]:
        """What brings the held spring to ``requested`` first (top up or discharge)."""
        return requests.charge_steps(self.ctl.phase, self.ctl.charge_level, requested)

    def abort(self, reason: str, t: Clocks) -> Begun:
        """The abort service: stop and hold (refused during a jump); Begun carries no run."""
        sensors = self.sensors(t)
        if sensors is None:
            code, text = requests.refusal(
                "abort", self.ctl.phase, ErrorCode.HARDWARE_FAULT, "no sensor data yet"
            )
            return Begun(code, text)
        phase = self.ctl.phase
        result = Begun(ErrorCode.NONE, "")
        try:
            self.ctl.abort(sensors, reason or "abort service")
        except TransitionRefusedError as e:
            result = self._refused(t, *requests.refusal("abort", phase, e.code, e.reason))
        self._resolve(t)
        return result

    def reset(self, t: Clocks) -> Begun:
        sensors = self.sensors(t)
        phase = self.ctl.phase
        try:
            if sensors is None:
                raise CommandError("no sensor data yet")
            if phase is not Phase.FAULT:
                raise TransitionRefusedError(
                    phase, Event.RESET, ErrorCode.WRONG_PHASE, "there is no fault to reset"
                )
            self.ctl.reset(sensors)
        except TransitionRefusedError as e:
            return self._refused(t, *requests.refusal("reset", phase, e.code, e.reason))
        except CommandError as e:
            return self._refused(
                t, *requests.refusal("reset", phase, ErrorCode.HARDWARE_FAULT, str(e))
            )
        return Begun(ErrorCode.NONE, "")

    def cancel_goal(self, t: Clocks) -> bool:
        """A hop goal's cancel: an abort, except while the jump is under way (refused then).
        True = accept the cancel."""
        if not self.ctl.busy:
            return True  # not driving the cycle now: the goal ends itself
        sensors = self.sensors(t)
        if sensors is None:
            return False
        try:
            self.ctl.abort(sensors, "hop goal cancelled")
        except TransitionRefusedError as e:
            self.refuse(t, f"cancel refused: {e}")
            return False
        self._resolve(t)
        return True

    def charge_run(self, level: float, t: Clocks, override_energy: bool = False) -> ChargeRun:
        """The charge service: the level checked, a held charge brought to it, then charged
        (``override_energy``: the operator's override of the energy planner)."""
        return ChargeRun(self, level, t, override_energy)

    def hop_goal(
        self,
        heading_rad: float,
        target: int,
        charge_level: float,
        range_m: float,
        t: Clocks,
        *,
        override_energy: bool = False,
    ) -> HopGoalRun:
        """A hop goal, checked: the steps to run (or a refusal as its first and last step)."""
        return HopGoalRun(
            self,
            heading_rad=heading_rad,
            target=target,
            charge_level=charge_level,
            range_m=range_m,
            t=t,
            override_energy=override_energy,
        )

    def hop_goal_of(self, goal: HopGoalFields, t: Clocks) -> HopGoalRun:
        """:meth:`hop_goal` of a goal message's fields (hopper_msgs/Hop's goal has them)."""
        return self.hop_goal(
            float(goal.heading),
            int(goal.target),
            float(goal.charge_level),
            float(goal.range),
            t,
            override_energy=bool(goal.override_energy),
        )

    # ----- outputs --------------------------------------------------------------------------
    def spring_energy_j(self) -> float:
        """Energy in the springs by the charge estimate, J (0 once released; NaN = unknown)."""
        if self.ctl.phase not in _HELD:
            return 0.0
        charge = self.ctl.charge_level
        return math.nan if math.isnan(charge) else float(self.spring_energy_of(charge))

    def _state_key(self, sensors: Sensors | None) -> tuple[Any, ...]:
        status = self.status_text()
        return (
            self.ctl.phase,
            status,
            sensors and (sensors.pawl_engaged, sensors.upright, sensors.foot_contact),
        )

    def _state_if_changed(self, t: Clocks) -> None:
        """hopper/state whenever phase, status, pawl or the other switches change."""
        if self._state_key(self.sensors(t)) != self._last_published:
            self.fx.state = True

    def status_text(self) -> str:
        """The fault's text; in UNKNOWN (no fault), what start-up waits for."""
        ctl = self.ctl
        return ctl.fault_text or (self.waiting_text if ctl.phase is Phase.UNKNOWN else "")

    def state(self, t: Clocks) -> StateView:
        """hopper/state's contents now (the node publishes it and tells :meth:`state_sent`)."""
        ctl = self.ctl
        sensors = self.sensors(t)
        reach = ctl.reachable_headings(sensors) if sensors else (math.nan, math.nan)
        charge = ctl.charge_level
        return StateView(
            phase=ctl.phase,
            topology=int(ctl.machine.topology),
            topology_name=ctl.machine.topology_name,
            dof=ctl.machine.dof,
            charge_level=charge,
            spring_energy_j=self.spring_energy_j(),
            bar5_length_m=math.nan if math.isnan(charge) else self.hopper.l5_for_charge(charge),
            pawl_engaged=bool(sensors and sensors.pawl_engaged),
            upright=bool(sensors and sensors.upright),
            foot_contact=bool(sensors and sensors.foot_contact),
            heading_rad=ctl.heading_rad,
            hop_count=self.hop_count,
            reach=reach,
            range_reach=self.reachable_range or (math.nan, math.nan),
            fault_code=int(ctl.fault_code),
            status=self.status_text(),
        )

    def state_sent(self, t: Clocks) -> None:
        self._last_published = self._state_key(self.sensors(t))
        self._state_sent_s = t.node_s

    def upright(self, t: Clocks) -> bool:
        sensors = self.sensors(t)
        return bool(sensors and sensors.upright)

    def diagnostics(self) -> tuple[str, str, list[tuple[str, str]]]:
        """(level ok|warn|error, message, key-values) for the node's diagnostics."""
        ctl = self.ctl
        level = "error" if ctl.phase is Phase.FAULT else "ok"
        if self.waiting_text and ctl.phase is Phase.UNKNOWN:
            level = "warn"
        counts = self.teleop.counts
        values = [
            ("phase", ctl.phase.name),
            ("hops", str(self.hop_count)),
            ("refusals", str(self.refusals)),
            ("last_refusal", self.last_refusal),
            ("dropped_servo_states", str(self.dropped.get(names.SERVO_STATES, 0))),
            ("dropped_board_state", str(self.dropped.get(names.BOARD_STATE, 0))),
            ("last_drop", self.last_drop),
            ("teleop_duplicates", str(counts.duplicates)),
            ("teleop_skewed", str(counts.skewed)),
            ("teleop_restarts", str(counts.restarts)),
        ]
        return level, ctl.fault_text or self.waiting_text or ctl.phase.name.lower(), values

    def feedback(self, status: str = "") -> tuple[Phase, float, float, str]:
        """A hop goal's feedback now: (phase, progress 0..1, charge reached, status text)."""
        ctl = self.ctl
        text = status or f"{ctl.phase.name.lower()}, charge {ctl.charge_level * 100:.0f} %"
        return ctl.phase, PHASE_PROGRESS.get(ctl.phase, 0.0), ctl.charge_level, text

    def result(self, code: int, message: str, t: Clocks) -> HopResultView:
        """The hop that happened (observed), its prediction beside it, the held charge, the pose."""
        ctl = self.ctl
        sensors = self.sensors(t)
        out = HopResultView(error_code=code, error_msg=message)
        measured, prediction = self.measured, self.last_prediction
        out.prediction = prediction
        if (
            measured is not None
            and prediction is not None
            and measured.hop_number == prediction.hop_number
        ):
            obs = self.observer
            flight = obs.flight_time()
            out.hop_number = measured.hop_number
            out.charge_level = measured.charge_level
            out.com_range_m = prediction.result.range_m
            out.landing_distance_m = prediction.result.landing_x_m
            out.flight_time = flight
            out.observed_note = "; ".join(
                o.why for o in (flight, measured.takeoff_duration) if o.why
            )
            out.heading_rad = self._hop_heading
            out.landed_pose = obs.landed
            out.righted = bool(
                self._went_righting
                and obs.landed is LandedPose.FALLEN
                and sensors is not None
                and sensors.upright
            )
            out.measured = MeasuredHop(
                **{**measured.__dict__, "landed_upright": obs.landed is LandedPose.UPRIGHT}
            )
        held = ctl.phase in (Phase.LOCKED, Phase.CHARGE, Phase.DISCHARGE)
        out.spring_held = bool(held and sensors and sensors.pawl_engaged)
        out.held_charge_level = ctl.charge_level if out.spring_held else 0.0
        pose = self.odometry.pose
        out.x_m, out.y_m = pose.x_m, pose.y_m
        return out


# ----- the hop goal as steps ---------------------------------------------------------------------


def supervisor_inputs(config: SupervisorConfig) -> tuple[HopperParams, ServoTable, dict[str, Any]]:
    """What a supervisor is built from besides its parameters: the hopper's parameters, the servo
    table, and the CycleConfig values the table sets (the servos' ids, speeds and poses; a node
    declares the other CycleConfig fields as parameters, from these defaults)."""
    hopper = load_params(config.params_file or None)
    table = load_servo_table(str(config.servo_table))
    probe = CycleConfig.from_table(table, nut_stroke_m(hopper))
    declared = {f.name for f in param_fields(CycleConfig)}
    from_table = {
        f.name: getattr(probe, f.name) for f in fields(CycleConfig) if f.name not in declared
    }
    return hopper, table, from_table


def restored_record(path: str, report: Callable[[str], None]) -> CycleRecord | None:
    """The durable record at ``path`` ("" = none kept), None if there is none; a bad record is
    reported (why it was not restored) and the cycle starts as from nothing."""
    if not path:
        return None
    try:
        return load_record(path)
    except ConfigError as e:
        report(f"durable state not restored: {e}")
        return None


class GoalEnd(Enum):
    """How a hop goal ends, for the action server (its three terminal states)."""

    SUCCEEDED = "succeeded"
    CANCELED = "canceled"
    ABORTED = "aborted"


def goal_end(view: HopResultView, cancel_requested: bool) -> GoalEnd:
    """Succeeded with no error; canceled when it ended ABORTED after its client cancelled it;
    otherwise aborted (a refusal, a fault, an abort by someone else), with the result's code."""
    if view.error_code == ErrorCode.NONE:
        return GoalEnd.SUCCEEDED
    if view.error_code == ErrorCode.ABORTED and cancel_requested:
        return GoalEnd.CANCELED
    return GoalEnd.ABORTED


class StepKind(Enum):
    PLAN = "plan"  # turn the goal's range into a charge (the node runs the planner, answers)
    OPERATE = "operate"  # run an operation to its outcome (the node awaits it, answers)
    DONE = "done"  # the goal is over: its result


@dataclass(frozen=True)
class GoalStep:
    kind: StepKind
    operation: Operation | None = None
    kwargs: dict[str, float] = field(default_factory=dict)
    range_m: float = math.nan
    status: str = ""  # feedback to send as the step begins ("" = none)
    result: HopResultView | None = None


def charging(level: float, override_energy: bool) -> dict[str, float]:
    """The arguments of a charge step (the operator's energy override only when given)."""
    return {"charge_level": level, **({"override_energy": True} if override_energy else {})}


def held_charge_steps(
    sup: CycleSupervisor, level: float, override_energy: bool = False
) -> list[GoalStep]:
    """The operations that bring a held spring to ``level`` (top up, or discharge and charge;
    none from IDLE or within the tolerance), as steps."""
    steps = []
    for step in sup.charge_steps(level):
        if step is requests.Step.DISCHARGE:
            steps.append(GoalStep(StepKind.OPERATE, Operation.DISCHARGE))
        else:
            steps.append(
                GoalStep(StepKind.OPERATE, Operation.CHARGE, charging(level, override_energy))
            )
    return steps


class HopGoalRun:
    """One hop goal: check it, plan the charge for a range, bring a held charge to the goal's
    (top up, or discharge and charge), hop; each step's answer comes back through
    :meth:`advance`, and a cancel between steps ends it ABORTED. Refusals carry their codes."""

    def __init__(
        self,
        sup: CycleSupervisor,
        *,
        heading_rad: float,
        target: int,
        charge_level: float,
        range_m: float,
        t: Clocks,
        override_energy: bool = False,
    ) -> None:
        self.sup = sup
        self._override = override_energy
        self._owner = False  # this goal drives the cycle (not a refused second one)
        self._steps: list[GoalStep] = []
        self._done: GoalStep | None = None
        self._charge = math.nan
        self._heading = math.nan
        self._hopped = False
        ctl = sup.ctl
        if sup.goal_active or ctl.busy:
            code, text = requests.refusal(
                "hop", ctl.phase, ErrorCode.BUSY, "another request is running", True
            )
            self._refuse(code, text, t)
            return
        asleep = sup.asleep_refusal("hop", t)  # before the checks of servos that have no power
        if asleep is not None:
            self._refuse(*asleep, t)
            return
        sup.goal_active = self._owner = True
        sup.measured = None
        sensors = sup.sensors(t)
        try:
            reach = ctl.reachable_headings(sensors) if sensors else (-math.inf, math.inf)
            self.goal = requests.check_hop_goal(heading_rad, target, charge_level, range_m, reach)
        except requests.RequestRefusedError as e:
            self._refuse(*requests.refusal("hop", ctl.phase, e.code, e.message), t)
            return
        self._heading = self.goal.heading_rad
        if self.goal.target is requests.Target.RANGE:
            if sup.reachable_range is not None:
                try:
                    requests.check_range(self.goal.range_m, sup.reachable_range)
                except requests.RequestRefusedError as e:
                    self._refuse(*requests.refusal("hop", ctl.phase, e.code, e.message), t)
                    return
            self._steps = [
                GoalStep(
                    StepKind.PLAN,
                    range_m=self.goal.range_m,
                    status=f"planning the charge for {self.goal.range_m:.2f} m",
                )
            ]
        else:
            self._charge_known(self.goal.charge_level)

    @property
    def done(self) -> bool:
        return self._done is not None

    def _refuse(self, code: int, text: str, t: Clocks) -> None:
        self.sup.refuse(t, text, code)
        self._finish(code, text, t, fill=False)

    def _finish(self, code: int, text: str, t: Clocks, fill: bool = True) -> None:
        result = self.sup.result(code, text, t) if fill else HopResultView(code, text)
        self._done = GoalStep(StepKind.DONE, result=result)
        if self._owner:
            self.sup.goal_active = self._owner = False

    def _charge_known(self, charge: float) -> None:
        """The charge to hop with: steps to bring the held one to it, then the hop."""
        self._charge = charge
        steps = held_charge_steps(self.sup, charge, self._override)
        if steps:
            status = f"bringing the held charge to {charge:.2f} first"
            steps[0] = replace(steps[0], status=status)
        self._steps.extend(steps)
        self._steps.append(
            GoalStep(
                StepKind.OPERATE,
                Operation.HOP,
                {**charging(charge, self._override), "heading_rad": self._heading},
            )
        )

    def first(self) -> GoalStep:
        """The first step (DONE at once for a refused goal)."""
        return self._done if self._done is not None else self._steps[0]

    def plan_call(self) -> tuple[Any, ...]:
        """The planner and its arguments, for the node to run where the model may load (a child
        process): ``fn(*args)`` returns what :meth:`planned` takes."""
        sup = self.sup
        c = sup.config
        args = (sup.hopper, self.goal.range_m, c.gravity_mps2, c.mu_s, c.mu_d, sup.reachable_range)
        if not c.odometry_from_rest:
            return (requests.plan_range, *args)
        # Planned by where the robot stands again after the hop (the odometry's step).
        return (rest_plan.plan_rest, *args, None, sup.rest_table_dir)

    def planned(self, answer: tuple[float, tuple[float, float]] | Exception, t: Clocks) -> GoalStep:
        """The planner's answer (charge, reachable interval), or its error; the next step."""
        self._steps.pop(0)
        if isinstance(answer, Exception):
            return self._fail(answer, t)
        charge, interval = answer
        self.sup.reachable_range = interval
        try:
            requests.check_range(self.goal.range_m, interval)
        except requests.RequestRefusedError as e:
            self._refuse(*requests.refusal("hop", self.sup.ctl.phase, e.code, e.message), t)
            return self.first()
        self._charge_known(float(charge))
        return self.first()

    def operated(self, code: int, message: str, cancelled: bool, t: Clocks) -> GoalStep:
        """The outcome of the step's operation (its code and words); the next step. A goal
        cancelled between steps ends ABORTED before the next operation begins."""
        step = self._steps.pop(0)
        if step.operation is Operation.DISCHARGE and code == ErrorCode.NONE:
            # Discharged: the hop (or its charge step) charges from IDLE.
            self._steps = [s for s in self._steps if s.operation is not Operation.CHARGE]
        if code != ErrorCode.NONE or step.operation is Operation.HOP:
            self._finish(code, message, t)
            return self.first()
        if cancelled:
            self._finish(ErrorCode.ABORTED, "aborted: hop goal cancelled", t)
            return self.first()
        return self.first()

    def _fail(self, error: Exception, t: Clocks) -> GoalStep:
        if isinstance(error, requests.RequestRefusedError):
            self._refuse(*requests.refusal("hop", self.sup.ctl.phase, error.code, error.message), t)
        else:
            text = f"hop failed inside the cycle: {type(error).__name__}: {error}"
            self.sup._log("error", text)
            self._finish(ErrorCode.INTERNAL, text, t, fill=False)
        return self.first()

    def cancel_pending(self, t: Clocks) -> GoalStep:
        """Cancelled before an operation began (while planning): ends ABORTED."""
        self._finish(ErrorCode.ABORTED, "aborted: hop goal cancelled", t)
        return self.first()

    def proceed(self, cancelled: bool, t: Clocks) -> GoalStep:
        """The step to run now: a goal cancelled before its next operation begins (while its
        charge was planned, or between operations) ends ABORTED instead."""
        if cancelled and self._done is None:
            return self.cancel_pending(t)
        return self.first()


class ChargeRun:
    """The charge service as steps: a held charge topped up, or discharged and charged again,
    to the level asked for; from IDLE one charge. DONE carries the code and words."""

    def __init__(
        self, sup: CycleSupervisor, level: float, t: Clocks, override_energy: bool = False
    ) -> None:
        self.sup = sup
        self._override = override_energy
        self.level = math.nan
        self._steps: list[GoalStep] = []
        self._done: GoalStep | None = None
        checked = sup.check_charge(level, t)
        if isinstance(checked, Begun):
            self._end(checked.code, checked.message)
            return
        self.level = checked
        self._steps = held_charge_steps(sup, checked, override_energy)
        if not self._steps and sup.ctl.phase is Phase.LOCKED:
            self._end(ErrorCode.NONE, "")  # held within the tolerance already
        elif not self._steps:  # from IDLE: one charge (or its refusal, with the words)
            self._steps.append(
                GoalStep(StepKind.OPERATE, Operation.CHARGE, charging(checked, override_energy))
            )

    def _end(self, code: int, message: str) -> None:
        view = HopResultView(error_code=code, error_msg=message)
        self._done = GoalStep(StepKind.DONE, result=view)

    def first(self) -> GoalStep:
        return self._done if self._done is not None else self._steps[0]

    def operated(
        self, code: int, message: str, cancelled: bool = False, t: Clocks | None = None
    ) -> GoalStep:
        """The step's outcome; the next step. (A service call cannot be cancelled: ``cancelled``
        and ``t`` are there so the node drives this and :class:`HopGoalRun` alike.)"""
        step = self._steps.pop(0)
        if code != ErrorCode.NONE:
            self._end(code, message)
        elif step.operation is Operation.DISCHARGE and self.sup.ctl.phase is not Phase.LOCKED:
            # Discharged to IDLE: the charge that follows starts from the retracted stop.
            self._steps = [
                GoalStep(StepKind.OPERATE, Operation.CHARGE, charging(self.level, self._override))
            ]
        elif not self._steps:
            self._end(ErrorCode.NONE, message)
        return self.first()
