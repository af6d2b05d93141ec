"""The cycle controller: drives the motors through the operation cycle, one step per update.

Pure logic around :class:`~hopper_core.cycle.machine.CycleMachine`: each :meth:`update` takes a
:class:`Sensors` snapshot (board digital inputs and servo states, with their time) and returns
the servo setpoints to send; every phase change goes through the strict machine, so an illegal
request raises and changes nothing. The cycle node is a thin adapter around this class.

How it knows where the nut is: the screw servo in wheel mode reports its present speed; while
the pawl is engaged the controller integrates it into the charge level (nut travel over the
stroke), and the nut's end stops bound the estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from hopper_core.config import check, param
from hopper_core.cycle.machine import (
    CycleInputs,
    CycleMachine,
    ErrorCode,
    Event,
    FaultCode,
    Phase,
    TransitionRefusedError,
)
from hopper_core.errors import CommandError, ConfigError
from hopper_core.protocol.cds5500 import StatusError
from hopper_core.robot import (
    MODE_JOINT,
    MODE_WHEEL,
    ServoRole,
    ServoSetpoint,
    ServoTable,
)


@dataclass(frozen=True)
class CycleConfig:
    """Servo roles and poses (from the servo table, :meth:`from_table`) and timeouts (SI units).

    The servo fields are not parameters: they come from the table, so the cycle can only
    command what the driver accepts. The :func:`~hopper_core.config.param` fields are the
    cycle node's parameters.
    """

    # From the servo table only (:meth:`from_table`): no default restates robot/servos.yaml.
    screw_id: int
    pawl_id: int
    righting_id: int
    steering_id: int
    screw_speed_rad_s: float
    stroke_screw_rad: float  # screw turn for a full nut stroke
    pawl_rest_rad: float
    pawl_trip_rad: float
    righting_rest_rad: float
    righting_sweep_rad: float
    righting_max_torque: float  # the righting servo's torque limit, fraction of stall torque
    steering_min_rad: float
    steering_max_rad: float
    steering_ratio: float  # robot yaw per rad of steering servo
    heading_tolerance_rad: float = param(
        0.01, "rad", "steering servo within this of its goal = steered", 1e-4, 0.5
    )
    retract_timeout_s: float = param(
        90.0, "s", "retract must reach the end stop within", 1.0, 3600.0
    )
    charge_timeout_s: float = param(
        120.0, "s", "charge or discharge must finish within", 1.0, 3600.0
    )
    release_timeout_s: float = param(2.0, "s", "the pawl must trip within", 0.05, 60.0)
    takeoff_timeout_s: float = param(1.0, "s", "the foot must leave the ground within", 0.05, 60.0)
    flight_margin_s: float = param(0.5, "s", "beyond the predicted flight time", 0.0, 60.0)
    settle_s: float = param(0.5, "s", "at rest after touchdown for", 0.01, 60.0)
    righting_timeout_s: float = param(20.0, "s", "self-righting must finish within", 0.5, 600.0)
    righting_settle_s: float = param(
        2.0,
        "s",
        "after a hop whose landing the model predicted: the righting arm at the end of its "
        "sweep this long beyond twice the predicted roll time (0 when it predicted the pose "
        "cannot be righted), with the tilt switch still off = the righting failed; and in any "
        "self-righting: the arm short of its sweep pose without progress this long, its servo "
        "at its torque limit (righting_stall_load) or reporting OVERLOAD, the switch off = it "
        "stalled against the robot (both FAULT_SELF_RIGHTING, with what the servo and the "
        "switch said)",
        0.05,
        60.0,
    )
    righting_stall_load: float = param(
        0.95,
        "1",
        "the righting servo's present load at or above this share of its torque limit = "
        "pushing with all it has (a stall when the arm makes no progress)",
        0.5,
        1.0,
    )
    righting_tolerance_rad: float = param(
        0.05, "rad", "the righting servo within this of its sweep pose = at the end", 1e-3, 0.5
    )
    steer_timeout_s: float = param(20.0, "s", "steering must reach its goal within", 0.5, 600.0)
    fault_after_s: float = param(
        0.1,
        "s",
        "a board link down or a servo offline for this long = FAULT (0: at once)",
        0.0,
        5.0,
    )

    def __post_init__(self) -> None:
        check(self)
        for name in ("screw_speed_rad_s", "stroke_screw_rad", "settle_s"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.steering_min_rad < self.steering_max_rad:
            raise ConfigError("steering_min_rad must be below steering_max_rad")

    @classmethod
    def from_table(cls, table: ServoTable, nut_stroke_m: float, **parameters: float) -> CycleConfig:
        """The cycle's servos and poses from the servo table, timeouts from ``parameters``.

        ``nut_stroke_m`` is the nut's travel between its end stops (the mechanism's bar 5);
        with the screw's lead it gives the screw turn of a full stroke.
        """
        table.require(ServoRole.SCREW, ServoRole.PAWL, ServoRole.RIGHTING, ServoRole.STEERING)
        screw = table.by_role(ServoRole.SCREW)
        pawl = table.by_role(ServoRole.PAWL)
        righting = table.by_role(ServoRole.RIGHTING)
        steering = table.by_role(ServoRole.STEERING)
        return cls(
            screw_id=screw.id,
            pawl_id=pawl.id,
            righting_id=righting.id,
            steering_id=steering.id,
            screw_speed_rad_s=screw.max_speed,
            stroke_screw_rad=table.screw_stroke_rad(nut_stroke_m),
            pawl_rest_rad=pawl.pose("rest"),
            pawl_trip_rad=pawl.pose("trip"),
            righting_rest_rad=righting.pose("rest"),
            righting_sweep_rad=righting.pose("sweep"),
            righting_max_torque=righting.max_torque,
            steering_min_rad=steering.min_angle,
            steering_max_rad=steering.max_angle,
            steering_ratio=steering.ratio,
            **parameters,
        )


@dataclass(frozen=True)
class Sensors:
    """One snapshot of what the cycle looks at (board inputs, servo states, operator)."""

    time_s: float
    pawl_engaged: bool
    nut_retracted: bool
    nut_extended: bool
    foot_contact: bool
    upright: bool
    screw_velocity_rad_s: float
    steering_rad: float
    servos_online: bool = True
    board_link_up: bool = True
    deadman: bool = True
    energy_ok: bool = True
    #: A steady clock's reading, s: fault persistence is judged on it (a simulator's clock can
    #: stop); NaN = use ``time_s``.
    steady_s: float = math.nan
    #: The screw's turn so far, rad, integrated over its readings' own stamps
    #: (:class:`ScrewTurn`); the charge follows its change between updates. NaN = integrate
    #: ``screw_velocity_rad_s`` over the time between updates instead.
    screw_turned_rad: float = math.nan
    #: The righting servo's angle, rad (NaN = unknown: a failed righting is then only seen by
    #: the timeout).
    righting_rad: float = math.nan
    #: The righting servo's present load as read (a signed fraction of the CDS5500's full
    #: scale, the stall torque; at most its table max_torque). NaN = unknown.
    righting_load: float = math.nan
    #: The righting servo's status error bits (:class:`~hopper_core.protocol.cds5500.StatusError`).
    righting_error: int = 0


class ScrewTurn:
    """The screw's turn from its speed readings, integrated over their own stamps.

    A control tick that comes late (a stalled process, an fsync on a busy disk) must not stretch
    the last speed it heard over the whole wait: found by the fault suite on a loaded machine,
    where a tick 1.3 s late after the screw stopped added 0.28 of charge that never went in.
    A gap between readings (messages the stalled process lost from its queue) is bridged; one
    longer than ``max_gap_s`` is not (a driver that died: the silence rule of
    :meth:`CycleController.update` makes the charge unknown then).

    The bridge: a wheel's speed changes when it is commanded, so a gap over one of the cycle's
    own commands (:meth:`commanded`) is the old speed until the command, the commanded ones
    between commands, and from the last a trapezoid to the reading that ends the gap (a loaded
    screw slows as the spring charges). A command's delivery takes milliseconds; the servo
    driver reads the wheel just before its write, so a driver that stalled before writing
    splits the gap there. A gap over no command is a trapezoid (the
    ramps). The fault suite under load saw why: a cycle starved just after it started the screw
    lost the readings over the start from its queue, and the trapezoid from 0 to full speed
    halved the turn in them (it believed 0.511 of charge where the spring held 0.578).
    """

    def __init__(self, max_gap_s: float = 5.0) -> None:
        self.max_gap_s = max_gap_s
        self.total_rad = 0.0
        self._last: tuple[float, float] | None = None  # (stamp, speed) of the latest reading
        self._commands: list[tuple[float, float]] = []  # (time, speed) since that reading

    def commanded(self, time_s: float, speed_rad_s: float) -> None:
        """The cycle commanded the screw ``speed_rad_s`` at ``time_s`` (the readings' clock)."""
        if math.isfinite(time_s) and math.isfinite(speed_rad_s):
            self._commands.append((time_s, speed_rad_s))
            del self._commands[:-16]  # a gap never holds more that matter

    def add(self, stamp_s: float, velocity_rad_s: float) -> None:
        if not (math.isfinite(stamp_s) and math.isfinite(velocity_rad_s)):
            return
        last = self._last
        if last is not None and stamp_s <= last[0]:
            return  # the same reading again, or out of order
        if last is not None and stamp_s - last[0] <= self.max_gap_s:
            self.total_rad += self._bridge(last, (stamp_s, velocity_rad_s))
        self._last = (stamp_s, velocity_rad_s)
        # Bridged (or before a first reading); a later one is for the gap after this reading.
        self._commands = [c for c in self._commands if c[0] >= stamp_s]

    def _bridge(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        # A command stamped before the gap's start, heard after its reading (the readings and
        # the commands cross in flight), took effect in this gap: at its start at the earliest.
        steps = [(max(a[0], when), speed) for when, speed in self._commands if when < b[0]]
        if not steps:
            return 0.5 * (a[1] + b[1]) * (b[0] - a[0])
        turn, t, speed = 0.0, a[0], a[1]
        for when, commanded in steps:
            turn += speed * (when - t)
            t, speed = when, commanded
        # From the last command to the reading: the commanded speed then, the read one now (a
        # loaded screw slows as the spring charges).
        return turn + 0.5 * (speed + b[1]) * (b[0] - t)


class Operation(Enum):
    CHARGE = "charge"
    RELEASE = "release"
    HOP = "hop"
    STEER = "steer"
    SELF_RIGHT = "self_right"
    DISCHARGE = "discharge"


@dataclass(frozen=True)
class Outcome:
    """How an operation ended."""

    operation: Operation
    code: ErrorCode
    message: str
    run_id: int = 0


@dataclass
class _Run:
    operation: Operation
    run_id: int
    charge_level: float = 1.0
    heading_rad: float = math.nan
    flight_s: float = math.nan  # predicted flight time; NaN until the prediction is in
    phase_start_s: float = 0.0
    steering_goal_rad: float = math.nan
    righted: bool = False
    arm_at_end_s: float = math.nan  # when the righting arm reached its sweep end (node time)
    righting_s: float = math.nan  # the model's roll time once the arm is out (NaN = none)
    righting_reason: str = ""  # the model's words on why the righting cannot succeed
    arm_best_rad: float = math.nan  # the arm's furthest along its sweep so far (rad from rest)
    arm_progress_s: float = math.nan  # when it last got further by the tolerance (node time)
    stages: list[str] = field(default_factory=list)
    #: The operator overrode the energy planner for this run: its charge steps ignore
    #: ``Sensors.energy_ok`` (the supervisor event-logs the override with the planner's words).
    override_energy: bool = False


_CHARGING_PHASES = (Phase.RETRACT, Phase.CHARGE)
#: Phases in which the charge estimate follows the screw while the pawl holds the spring.
_TRACKED = (Phase.CHARGE, Phase.DISCHARGE, Phase.LOCKED, Phase.FAULT)
#: A screw turning slower than this fraction of its commanded speed is at rest.
SCREW_STILL = 0.01
#: A held charge at or below this is an unloaded spring (the nut at its retracted stop).
UNLOADED_CHARGE = 0.02


class CycleController:
    """Runs one operation at a time through the cycle; see the module docstring."""

    def __init__(self, config: CycleConfig, machine: CycleMachine | None = None) -> None:
        self.config = config
        self.machine = machine or CycleMachine()
        self.charge_level = 0.0  # estimate, 0..1
        self.heading_rad = 0.0  # estimate from the steering servo's travel on the ground
        self.outcome: Outcome | None = None
        self.fault_text = ""
        self.fault_code = FaultCode.NONE
        self._runs = 0
        self._run: _Run | None = None
        self._last_time_s = math.nan
        self._last_turned_rad = math.nan  # Sensors.screw_turned_rad at the last update
        self._last_steering_rad = math.nan
        self._commands: dict[int, ServoSetpoint] = {}
        self._bad_since: dict[str, float] = {}  # input -> time it went bad (persistence)
        self._restored_charge = math.nan  # a persisted charge estimate, see restore()

    # ----- requests -------------------------------------------------------------------------
    @property
    def phase(self) -> Phase:
        return self.machine.phase

    @property
    def busy(self) -> bool:
        return self._run is not None

    @property
    def operation(self) -> Operation | None:
        return self._run.operation if self._run else None

    @property
    def run_id(self) -> int:
        """Id of the running operation (0 when idle); outcomes carry the id of their run."""
        return self._run.run_id if self._run else 0

    @property
    def awaiting_prediction(self) -> bool:
        """LOCKED in a hop or release that waits for :meth:`set_prediction` before the pawl trips."""
        run = self._run
        return (
            run is not None
            and run.operation in (Operation.HOP, Operation.RELEASE)
            and self.phase is Phase.LOCKED
            and math.isnan(run.flight_s)
        )

    def start(
        self,
        operation: Operation,
        sensors: Sensors,
        *,
        charge_level: float = 1.0,
        heading_rad: float = math.nan,
        override_energy: bool = False,
    ) -> None:
        """Begin ``operation``; raises CommandError or TransitionRefusedError (nothing changes).
        ``override_energy``: the run's charge steps go ahead whatever the energy says."""
        if self._run is not None:
            raise CommandError(f"busy with {self._run.operation.value} in {self.phase.name}")
        if not (math.isfinite(charge_level) and 0.0 <= charge_level <= 1.0):
            raise CommandError(f"charge_level must be in [0, 1], got {charge_level!r}")
        needs_heading = operation in (Operation.STEER, Operation.HOP)
        if needs_heading and not math.isfinite(heading_rad):
            raise CommandError(f"heading must be a finite angle (rad), got {heading_rad!r}")
        first = {
            # From LOCKED a charge tops up (the nut extends from where the pawl holds it).
            Operation.CHARGE: Event.TOP_UP if self.phase is Phase.LOCKED else Event.RETRACT,
            Operation.HOP: Event.STEER,  # from IDLE, or in place when already LOCKED
            Operation.RELEASE: Event.RELEASE,  # checked now, fired once the prediction is in
            Operation.STEER: Event.STEER,
            Operation.SELF_RIGHT: Event.SELF_RIGHT,
            Operation.DISCHARGE: Event.DISCHARGE,
        }[operation]
        inputs = self._inputs(sensors, override_energy)
        # A hop must be allowed all the way to the release, not only its first step: a hop the
        # battery cannot pay for is refused now, not after steering.
        later = {Phase.IDLE: Event.RETRACT, Phase.LOCKED: Event.RELEASE}
        checks = [first]
        if operation is Operation.HOP and self.phase in later:
            checks.append(later[self.phase])
        for event in checks:
            code, reason = self.machine.check(event, inputs)
            if code is not ErrorCode.NONE:
                raise TransitionRefusedError(self.phase, event, code, reason)
        armed = (
            operation in (Operation.RELEASE, Operation.HOP, Operation.CHARGE)
            and self.phase is Phase.LOCKED
        )
        if armed and math.isnan(self.charge_level):
            raise CommandError(
                "charge unknown (started with the spring armed): discharge first, then charge"
            )
        goal = math.nan
        if needs_heading:
            goal = self._steering_goal(sensors, heading_rad)
        # Tracked up to this instant (the charge and heading as they were at rest): the first
        # step after a start then integrates the screw from the start, not from the last
        # update, which at the rest rate may lie a long period back.
        if not math.isnan(self._last_time_s):
            self._track(sensors, max(0.0, sensors.time_s - self._last_time_s))
            self._last_time_s = sensors.time_s
        self._runs += 1
        self._run = _Run(
            operation=operation,
            run_id=self._runs,
            charge_level=charge_level,
            heading_rad=heading_rad,
            steering_goal_rad=goal,
            override_energy=override_energy,
        )
        self.outcome = None
        if operation is not Operation.RELEASE:
            self._fire(first, sensors)
        self._enter(sensors)

    def _steering_goal(self, s: Sensors, heading_rad: float) -> float:
        """Steering servo angle that turns the robot to ``heading_rad``; CommandError if none.

        The servo turns the robot by ``steering_ratio`` per rad within its table limits;
        of the turns that reach the heading (the short way, or once around either way) the
        smallest one inside the servo's range wins.
        """
        c = self.config
        if not math.isfinite(s.steering_rad):
            raise CommandError("the steering servo's angle is unknown: no heading can be planned")
        delta = math.remainder(heading_rad - self.heading_rad, 2 * math.pi)
        candidates = [
            s.steering_rad + (delta + k * 2 * math.pi) / c.steering_ratio for k in (0, -1, 1)
        ]
        inside = [g for g in candidates if c.steering_min_rad <= g <= c.steering_max_rad]
        if not inside:
            lo, hi = self.reachable_headings(s)
            raise CommandError(
                f"heading {heading_rad:.3f} rad is out of the steering servo's reach: "
                f"reachable now {lo:.3f} .. {hi:.3f} rad (robot at {self.heading_rad:.3f} rad, "
                f"servo at {s.steering_rad:.3f} rad of [{c.steering_min_rad:.3f}, "
                f"{c.steering_max_rad:.3f}])"
            )
        return min(inside, key=lambda g: abs(g - s.steering_rad))

    def reachable_headings(self, s: Sensors) -> tuple[float, float]:
        """Headings (rad, unwrapped about the current one) the steering servo can reach now."""
        c = self.config
        ends = [
            self.heading_rad + c.steering_ratio * (g - s.steering_rad)
            for g in (c.steering_min_rad, c.steering_max_rad)
        ]
        return min(ends), max(ends)

    def set_prediction(
        self, flight_s: float, righting_s: float = math.nan, righting_reason: str = ""
    ) -> None:
        """The model's predicted flight time for the coming release (lets the pawl trip) and,
        if it predicts the robot down and rightable, how long the roll takes once the arm is
        out (s; NaN = no such prediction); ``righting_reason``: the model's words when it
        predicts a righting that cannot succeed (a fault's text carries them)."""
        if self._run is None:
            raise CommandError("no operation waits for a prediction")
        if not (math.isfinite(flight_s) and flight_s >= 0.0):
            raise CommandError(f"predicted flight time must be >= 0 s, got {flight_s!r}")
        self._run.flight_s = flight_s
        self._run.righting_s = (
            righting_s if math.isfinite(righting_s) and righting_s >= 0 else math.nan
        )
        self._run.righting_reason = righting_reason

    def abort(self, sensors: Sensors, reason: str, code: ErrorCode = ErrorCode.ABORTED) -> Phase:
        """Stop the operation and hold; raises TransitionRefusedError during a jump. The
        running operation ends with ``code`` (ABORTED; TIMEOUT when a wait gave up)."""
        if self.phase in _CHARGING_PHASES or self.phase in (
            Phase.STEERING,
            Phase.SELF_RIGHTING,
            Phase.DISCHARGE,
        ):
            self._fire(Event.ABORT, sensors)
        elif self.phase in (Phase.RELEASE, Phase.TAKEOFF, Phase.FLIGHT, Phase.LANDING):
            self.machine.fire(Event.ABORT, self._inputs(sensors))  # raises: the jump is under way
        self._stop_motors(sensors)
        self._finish(code, f"aborted: {reason}")
        return self.phase

    # ----- the step -------------------------------------------------------------------------
    def update(self, sensors: Sensors) -> list[ServoSetpoint]:
        """Advance the running operation; return the setpoints that changed since the last call."""
        dt = 0.0 if math.isnan(self._last_time_s) else max(0.0, sensors.time_s - self._last_time_s)
        self._last_time_s = sensors.time_s
        self._track(sensors, dt)
        if self.phase is Phase.UNKNOWN:
            # Started with the spring held by the pawl: how much is in it is not known, unless
            # a persisted estimate survived the restart and the switches agree with it.
            self.charge_level = self._restored_charge if sensors.pawl_engaged else 0.0
            if sensors.pawl_engaged and self._screw_moving(sensors):
                # Still running on the command of a cycle that died: the record lags it.
                self.charge_level = math.nan
            if sensors.pawl_engaged and sensors.nut_retracted:
                self.charge_level = 0.0  # the end stops bound any estimate
            elif sensors.pawl_engaged and sensors.nut_extended:
                self.charge_level = 1.0
            self._fire(Event.INIT_ARMED if sensors.pawl_engaged else Event.INIT, sensors)
            # Whatever a previous run left moving stops: nothing runs without a request.
            self._command(self._wheel(0.0))
            self._command(self._joint(self.config.pawl_id, self.config.pawl_rest_rad))
        steady = sensors.time_s if math.isnan(sensors.steady_s) else sensors.steady_s
        board_bad = self._persistent("board", not sensors.board_link_up, steady)
        servos_bad = self._persistent("servos", not sensors.servos_online, steady)
        if (
            servos_bad
            and sensors.pawl_engaged
            and self._screw_moving(sensors)
            and not (sensors.nut_retracted or sensors.nut_extended)
        ):
            # The screw was turning when its readings went silent for good (a dead driver
            # cannot stop it): how far it got is not known until an end stop says.
            self.charge_level = math.nan
        if board_bad and self.phase is not Phase.FAULT:
            self._fault(sensors, "board link down", FaultCode.BOARD_LINK)
        elif servos_bad and self.phase is not Phase.FAULT:
            self._fault(sensors, "a servo is offline", FaultCode.SERVO_OFFLINE)
        elif self._run is not None:
            try:
                self._step(sensors)
            except TransitionRefusedError as e:
                # A guard said no on the way (deadman dropped, robot tipped): stop and hold
                # where the machine is (a charge stays LOCKED); not a hardware fault.
                self._stop_motors(sensors)
                self._finish(e.code, str(e))
        return self._take_commands()

    def _persistent(self, what: str, bad: bool, now_s: float) -> bool:
        """Has ``what`` been bad for at least ``fault_after_s``? (A blip is not a fault.)"""
        if not bad:
            self._bad_since.pop(what, None)
            return False
        since = self._bad_since.setdefault(what, now_s)
        return now_s - since >= self.config.fault_after_s

    def _track(self, sensors: Sensors, dt: float) -> None:
        c = self.config
        turned = sensors.screw_turned_rad
        if math.isnan(turned) or math.isnan(self._last_turned_rad):
            step = sensors.screw_velocity_rad_s * dt
        else:
            step = turned - self._last_turned_rad
        self._last_turned_rad = turned
        if self.phase in _TRACKED and sensors.pawl_engaged:
            self.charge_level += step / c.stroke_screw_rad
        if sensors.nut_retracted and sensors.pawl_engaged:
            self.charge_level = 0.0
        if sensors.nut_extended and sensors.pawl_engaged:
            self.charge_level = 1.0
        if not math.isnan(self.charge_level):  # NaN = unknown until an end stop says
            self.charge_level = min(1.0, max(0.0, self.charge_level))
        # The heading follows the steering servo's travel on the ground. An unknown angle (the
        # servo offline, its driver dead) keeps the last known one: the servo may run on to its
        # goal meanwhile, and that turn is added when it is heard again.
        if math.isfinite(sensors.steering_rad):
            if not math.isnan(self._last_steering_rad) and sensors.foot_contact:
                self.heading_rad = math.remainder(
                    self.heading_rad
                    + c.steering_ratio * (sensors.steering_rad - self._last_steering_rad),
                    2 * math.pi,
                )
            self._last_steering_rad = sensors.steering_rad

    def _step(self, s: Sensors) -> None:
        run = self._run
        assert run is not None
        c = self.config
        elapsed = s.time_s - run.phase_start_s
        phase = self.phase
        if phase is Phase.STEERING:
            if abs(s.steering_rad - run.steering_goal_rad) < c.heading_tolerance_rad:
                self._fire(Event.STEERED, s)
                if run.operation is Operation.HOP:
                    self._fire(Event.RETRACT, s)
                else:
                    self._finish(ErrorCode.NONE, f"heading {self.heading_rad:.3f} rad")
                self._enter(s)
            elif elapsed > c.steer_timeout_s:
                self._timeout(s, "steering", FaultCode.SERVO_ALARM)
        elif (
            phase is Phase.LOCKED and run.operation is Operation.HOP and "steered" not in run.stages
        ):
            # A hop that starts armed steers in place (LOCKED -> LOCKED) before it releases.
            if abs(s.steering_rad - run.steering_goal_rad) < c.heading_tolerance_rad:
                run.stages.append("steered")
            elif elapsed > c.steer_timeout_s:
                self._timeout(s, "steering", FaultCode.SERVO_ALARM)
        elif phase is Phase.RETRACT:
            if s.nut_retracted and s.pawl_engaged:
                self._fire(Event.RETRACTED, s)
                self.charge_level = 0.0
                self._enter(s)
            elif elapsed > c.retract_timeout_s:
                self._timeout(s, "retract", FaultCode.CHARGE_TIMEOUT)
        elif phase is Phase.CHARGE:
            if self.charge_level >= run.charge_level - 1e-6 or s.nut_extended:
                self._fire(Event.CHARGED, s)
                self._enter(s)
            elif elapsed > c.charge_timeout_s:
                self._timeout(s, "charge", FaultCode.CHARGE_TIMEOUT)
        elif phase is Phase.LOCKED:
            if run.operation is Operation.CHARGE:
                self._finish(ErrorCode.NONE, f"charged to {self.charge_level:.2f}")
            elif not math.isnan(run.flight_s):
                self._fire(Event.RELEASE, s)
                self._enter(s)
        elif phase is Phase.RELEASE:
            if not s.pawl_engaged:
                self._fire(Event.PAWL_TRIPPED, s)
                self.charge_level = 0.0
                self._enter(s)
            elif elapsed > c.release_timeout_s:
                self._timeout(s, "pawl trip", FaultCode.PAWL)
        elif phase is Phase.TAKEOFF:
            if not s.foot_contact:
                self._fire(Event.LIFTOFF, s)
                self._enter(s)
            elif elapsed > c.takeoff_timeout_s:
                self._timeout(s, "liftoff", FaultCode.PAWL)
        elif phase is Phase.FLIGHT:
            # A robot that lands on its side never closes the foot switch: trust the prediction.
            if s.foot_contact or elapsed > run.flight_s + c.flight_margin_s:
                self._fire(Event.TOUCHDOWN, s)
                self._enter(s)
        elif phase is Phase.LANDING:
            if elapsed >= c.settle_s:
                self._fire(Event.AT_REST, s)
                if not s.upright and run.operation is Operation.HOP:
                    self._fire(Event.SELF_RIGHT, s)
                    self._enter(s)
                else:
                    self._finish(
                        ErrorCode.NONE, "landed upright" if s.upright else "landed, not upright"
                    )
        elif phase is Phase.SELF_RIGHTING:
            if s.upright and not run.righted:
                run.righted = True
                self._command(self._joint(c.righting_id, c.righting_rest_rad))
            stalled = "" if run.righted else self._righting_stalled(s, run)
            if run.righted:
                self._fire(Event.RIGHTED, s)
                self._finish(
                    ErrorCode.NONE,
                    "hopped, landed and righted" if run.operation is Operation.HOP else "upright",
                )
            elif stalled:
                self._fault(s, stalled, FaultCode.SELF_RIGHTING)
            elif self._righting_failed(s, run):
                self._fault(
                    s,
                    f"self-righting failed: the righting arm reached the end of its sweep "
                    f"({s.righting_rad:.2f} rad of {c.righting_sweep_rad:.2f}) and the tilt "
                    f"switch still read not upright {s.time_s - run.arm_at_end_s:.1f} s later "
                    f"(the model's roll {run.righting_s:.1f} s): the robot lies where the arm "
                    "cannot turn it",
                    FaultCode.SELF_RIGHTING,
                )
            elif elapsed > c.righting_timeout_s:
                self._timeout(s, "self-righting", FaultCode.SELF_RIGHTING)
        elif phase is Phase.DISCHARGE:
            if s.nut_retracted:
                self._fire(Event.DISCHARGED, s)
                self._enter(s)
                self._finish(ErrorCode.NONE, "spring unloaded")
            elif elapsed > c.charge_timeout_s:
                self._timeout(s, "discharge", FaultCode.CHARGE_TIMEOUT)
        elif phase is Phase.IDLE and run.operation is Operation.RELEASE:
            self._finish(ErrorCode.WRONG_PHASE, "not armed")

    def _enter(self, s: Sensors) -> None:
        """Commands for the phase just entered."""
        run = self._run
        c = self.config
        if run is not None:
            run.phase_start_s = s.time_s
        phase = self.phase
        steering_hop = phase is Phase.LOCKED and run is not None and run.operation is Operation.HOP
        if run is not None and (phase is Phase.STEERING or steering_hop):
            self._command(self._joint(c.steering_id, run.steering_goal_rad))
        if phase is Phase.RETRACT:
            self._command(self._joint(c.pawl_id, c.pawl_rest_rad))
            self._command(self._wheel(-c.screw_speed_rad_s))
        elif phase is Phase.CHARGE:
            self._command(self._wheel(c.screw_speed_rad_s))
        elif phase is Phase.LOCKED:
            self._command(self._wheel(0.0))
        elif phase is Phase.RELEASE:
            self._command(self._joint(c.pawl_id, c.pawl_trip_rad))
        elif phase is Phase.TAKEOFF:
            self._command(self._joint(c.pawl_id, c.pawl_rest_rad))
        elif phase is Phase.SELF_RIGHTING:
            self._command(self._joint(c.righting_id, c.righting_sweep_rad))
        elif phase is Phase.DISCHARGE:
            self._command(self._wheel(-c.screw_speed_rad_s))
        elif phase is Phase.IDLE:
            self._command(self._wheel(0.0))

    # ----- helpers --------------------------------------------------------------------------
    def _inputs(self, s: Sensors, override_energy: bool | None = None) -> CycleInputs:
        if override_energy is None:  # the running operation's, if any
            override_energy = self._run is not None and self._run.override_energy
        return CycleInputs(
            upright=s.upright,
            foot_contact=s.foot_contact,
            pawl_engaged=s.pawl_engaged,
            deadman=s.deadman,
            energy_ok=s.energy_ok or override_energy,
            fault_active=not (s.servos_online and s.board_link_up),
        )

    def _fire(self, event: Event, s: Sensors) -> None:
        self.machine.fire(event, self._inputs(s))

    def _righting_stalled(self, s: Sensors, run: _Run) -> str:
        """The fault's words when the arm has stopped short of its sweep pose: no progress
        along its sweep for ``righting_settle_s`` while its servo drives at its torque limit or
        reports OVERLOAD (the robot in its way is too heavy to roll); "" otherwise. The tilt
        switch is off (the caller's branch)."""
        c = self.config
        if math.isnan(s.righting_rad):
            return ""
        sense = 1.0 if c.righting_sweep_rad >= c.righting_rest_rad else -1.0
        along = (s.righting_rad - c.righting_rest_rad) * sense
        if math.isnan(run.arm_best_rad) or along > run.arm_best_rad + c.righting_tolerance_rad:
            run.arm_best_rad, run.arm_progress_s = along, s.time_s
            return ""
        if abs(s.righting_rad - c.righting_sweep_rad) <= c.righting_tolerance_rad:
            return ""  # at the end of its sweep: _righting_failed judges
        still = s.time_s - run.arm_progress_s
        if still < c.righting_settle_s:
            return ""
        limit = c.righting_max_torque
        load = abs(s.righting_load)  # NaN compares False: unknown is not at the limit
        at_limit = load >= c.righting_stall_load * limit
        overload = bool(s.righting_error & StatusError.OVERLOAD)
        if not (at_limit or overload):
            return ""
        said = (
            f"its present load {'at ' if at_limit else ''}{load:.2f} of its {limit:.2f} torque "
            "limit" + (" and the OVERLOAD error bit (it cuts its torque)" if overload else "")
        )
        model = (
            f": the model said {run.righting_reason}"
            if run.righting_reason
            else f" (the model's roll {run.righting_s:.1f} s)"
            if math.isfinite(run.righting_s)
            else ""
        )
        return (
            f"self-righting failed: the righting arm stopped at {s.righting_rad:.2f} rad, short "
            f"of its sweep pose {c.righting_sweep_rad:.2f} rad (no progress for {still:.1f} s), "
            f"the righting servo reported {said}, and the tilt switch still read "
            f"not upright: the robot is too heavy for the arm to roll{model}"
        )

    def _righting_failed(self, s: Sensors, run: _Run) -> bool:
        """The arm is at the end of its sweep (by the servo's report) and has been for
        ``righting_settle_s`` while the tilt switch says the robot is still down."""
        c = self.config
        at_end = abs(s.righting_rad - c.righting_sweep_rad) <= c.righting_tolerance_rad
        if not at_end:  # NaN (unknown) is not at the end either
            run.arm_at_end_s = math.nan
            return False
        if math.isnan(run.arm_at_end_s):
            run.arm_at_end_s = s.time_s
        # The roll follows the arm: twice the model's time for it (the charge the model saw is
        # an estimate, and the tumble's rest is chaotic in it), then the settle time, before the
        # switch's silence counts as a failure. Without a prediction (a self-right asked for on
        # its own) only the timeout judges.
        if math.isnan(run.righting_s):
            return False
        wait = c.righting_settle_s + 2.0 * run.righting_s
        return s.time_s - run.arm_at_end_s >= wait

    def _timeout(self, s: Sensors, what: str, fault: FaultCode) -> None:
        self._fault(s, f"{what} did not finish in time", fault, ErrorCode.TIMEOUT)

    def _fault(
        self,
        s: Sensors,
        text: str,
        fault: FaultCode,
        code: ErrorCode = ErrorCode.HARDWARE_FAULT,
    ) -> None:
        self.fault_text = text
        self.fault_code = fault
        if self.phase is not Phase.FAULT:
            self.machine.fire(Event.FAULT, self._inputs(s))
        self._stop_motors(s)
        if self._run is not None:
            self._finish(code, text)

    def internal_fault(self, text: str, steering_rad: float = math.nan) -> list[ServoSetpoint]:
        """An error in the cycle's own code: latch FAULT_INTERNAL, hold safe, end the run.

        Needs no sensor snapshot (the error may have come from building one): the screw stops,
        the pawl and righting servos go to rest, the steering holds ``steering_rad`` if known.
        Returns the safe-hold setpoints to send now. Abort and discharge stay available.
        """
        self.fault_text = f"internal error: {text}"
        self.fault_code = FaultCode.INTERNAL
        if self.phase is not Phase.FAULT:
            self.machine.fire(Event.FAULT, CycleInputs(fault_active=True))
        c = self.config
        self._command(self._wheel(0.0))
        self._command(self._joint(c.righting_id, c.righting_rest_rad))
        self._command(self._joint(c.pawl_id, c.pawl_rest_rad))
        if math.isfinite(steering_rad) and c.steering_min_rad <= steering_rad <= c.steering_max_rad:
            self._command(self._joint(c.steering_id, steering_rad))
        self._finish(ErrorCode.HARDWARE_FAULT, self.fault_text)
        return self._take_commands()

    @property
    def steering_seen_rad(self) -> float:
        """The steering servo's angle the heading estimate has taken in so far (NaN before a
        reading): saved with the heading, so a restart adds the turn made meanwhile."""
        return self._last_steering_rad

    def restore(
        self,
        charge_level: float,
        heading_rad: float,
        pawl_engaged: bool,
        nut_retracted: bool,
        steering_rad: float = math.nan,
    ) -> None:
        """Take back a persisted estimate after a restart, checked against the switches.

        Only while UNKNOWN (before the first update): a charge is believed only if the pawl
        still holds one and the nut is not at its retracted stop; never starts anything. The
        heading goes on from ``steering_rad``, the servo angle it was saved at (when known and
        within the servo's limits): a steer the dead cycle commanded ran on without it, and the
        first update adds that turn (on the ground) as any other.
        """
        if self.phase is not Phase.UNKNOWN:
            raise CommandError(f"restore only at start (in {self.phase.name})")
        self._restored_charge = (
            charge_level
            if pawl_engaged and not nut_retracted and 0.0 <= charge_level <= 1.0
            else math.nan
        )
        if math.isfinite(heading_rad):
            self.heading_rad = math.remainder(heading_rad, 2 * math.pi)
            c = self.config
            if c.steering_min_rad <= steering_rad <= c.steering_max_rad:  # NaN fails
                self._last_steering_rad = steering_rad

    def start_up_failed(self, text: str, fault: FaultCode) -> None:
        """Start-up gave up on an input (see :mod:`hopper_core.cycle.startup`): UNKNOWN -> FAULT.

        No sensor snapshot is needed (there may never have been one): the screw stops and the
        pawl and righting servos go to rest; the steering is left alone (its angle is unknown).
        A spring found held later stays of unknown charge.
        """
        if self.phase is not Phase.UNKNOWN:
            raise CommandError(f"start-up already over (in {self.phase.name})")
        self.machine.fire(Event.FAULT, CycleInputs(fault_active=True))
        self.fault_text = text
        self.fault_code = fault
        self.charge_level = math.nan
        c = self.config
        self._command(self._wheel(0.0))
        self._command(self._joint(c.righting_id, c.righting_rest_rad))
        self._command(self._joint(c.pawl_id, c.pawl_rest_rad))

    def reset(self, sensors: Sensors) -> Phase:
        """Leave FAULT once its cause is gone: to IDLE, or to LOCKED if the pawl holds a charge
        whose level is known. A held charge of unknown level is refused (discharge it first):
        a release from LOCKED must never throw a charge nobody asked for."""
        if sensors.pawl_engaged and not self.charge_level > UNLOADED_CHARGE:
            why = (
                "the pawl holds a charge of unknown level"
                if math.isnan(self.charge_level)
                else "the pawl holds an unloaded spring"
            )
            raise TransitionRefusedError(
                self.phase,
                Event.RESUME_ARMED,
                ErrorCode.WRONG_PHASE,
                f"{why}: discharge it (allowed now: discharge), which ends in IDLE",
            )
        event = Event.RESUME_ARMED if sensors.pawl_engaged else Event.RESET
        self._fire(event, sensors)
        self.fault_text = ""
        self.fault_code = FaultCode.NONE
        return self.phase

    def _finish(self, code: ErrorCode, message: str) -> None:
        if self._run is not None:
            self.outcome = Outcome(self._run.operation, code, message, self._run.run_id)
        self._run = None

    def _stop_motors(self, s: Sensors) -> None:
        """Everything to a safe hold: screw stopped, steering held where it is, righting arm and
        pawl servo back to rest (a pawl left at its trip angle would let a charge go)."""
        c = self.config
        self._command(self._wheel(0.0))
        hold = s.steering_rad if math.isfinite(s.steering_rad) else self._last_steering_rad
        if math.isfinite(hold):  # unknown and never known: no goal to hold (nothing invented)
            self._command(self._joint(c.steering_id, hold))
        self._command(self._joint(c.righting_id, c.righting_rest_rad))
        self._command(self._joint(c.pawl_id, c.pawl_rest_rad))

    def _screw_moving(self, s: Sensors) -> bool:
        return abs(s.screw_velocity_rad_s) > SCREW_STILL * self.config.screw_speed_rad_s

    def _wheel(self, speed: float) -> ServoSetpoint:
        return ServoSetpoint(id=self.config.screw_id, mode=MODE_WHEEL, goal=speed)

    @staticmethod
    def _joint(servo_id: int, goal: float) -> ServoSetpoint:
        return ServoSetpoint(id=servo_id, mode=MODE_JOINT, goal=goal)

    def _command(self, setpoint: ServoSetpoint) -> None:
        self._commands[setpoint.id] = setpoint

    def take_commands(self) -> list[ServoSetpoint]:
        """The setpoints queued since the last update (what :meth:`start` commanded), now."""
        return self._take_commands()

    def _take_commands(self) -> list[ServoSetpoint]:
        out = sorted(self._commands.values(), key=lambda sp: sp.id)
        self._commands.clear()
        return out
