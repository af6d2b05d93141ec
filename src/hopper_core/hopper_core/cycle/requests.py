"""What an operator can ask of the cycle, checked in one place: hop goals and service requests.

The cycle node's action and services and the ``hopper`` command all take their names, their
checks and their refusal texts from here, so a goal and a service refuse the same thing the
same way, with an :class:`ErrorCode` and words an operator can act on ("allowed now: hop,
charge, steer, self-right"). Pure functions: no ROS, no clock.

Headings: a goal's heading is a yaw in the odom frame in [-pi, pi] (rad, counter-clockwise from
x); it is never wrapped silently. It is flown only if the steering servo can turn the robot
there from where it stands now (the reach, :meth:`CycleController.reachable_headings`);
otherwise it is refused with the reachable interval.

Charges held by the pawl: a request for a charge that differs from the held one by more than
:data:`CHARGE_TOLERANCE` first tops the spring up, or discharges it and charges again
(:func:`charge_steps`), so nothing releases a charge other than the one asked for.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum, IntEnum

from hopper_core import names
from hopper_core.cycle.controller import Operation
from hopper_core.cycle.machine import TRANSITIONS, ErrorCode, Event, Phase
from hopper_core.errors import CommandError, ConfigError
from hopper_core.params import HopperParams

#: The cycle's names (one home: hopper_core.names).
PREFIX = names.CYCLE_PREFIX
ACTION_HOP = names.HOP_ACTION
SERVICES = names.CYCLE_SERVICES

#: A held charge within this of the requested one is released as it is (0..1 of full charge).
#: Mirrored as hopper_msgs/srv/Charge CHARGE_TOLERANCE (a test keeps them equal).
CHARGE_TOLERANCE = 0.02
#: The lowest charge the range planner considers (below it the takeoff model barely lifts off).
MIN_PLAN_CHARGE = 0.1


class Target(IntEnum):
    """hopper_msgs/action/Hop TARGET_*."""

    CHARGE = 0
    RANGE = 1


class RequestRefusedError(CommandError):
    """A request is refused before anything moves; ``code`` is the ErrorCode to answer with."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message

    def __reduce__(self) -> tuple[type[RequestRefusedError], tuple[ErrorCode, str]]:
        # Raised in the planner's child process: it must come back whole, code included.
        return type(self), (self.code, self.message)


#: The operator's word for each request (what the ``hopper`` command calls it).
WORDS: dict[Operation, str] = {
    Operation.HOP: "hop",
    Operation.CHARGE: "charge",
    Operation.STEER: "steer",
    Operation.SELF_RIGHT: "self-right",
    Operation.DISCHARGE: "discharge",
    Operation.RELEASE: "release",
}

#: The machine event each request needs first in a phase (LOCKED: a charge tops up).
_FIRST: dict[Operation, dict[Phase, Event]] = {
    Operation.HOP: {Phase.IDLE: Event.STEER, Phase.LOCKED: Event.STEER},
    Operation.CHARGE: {Phase.IDLE: Event.RETRACT, Phase.LOCKED: Event.TOP_UP},
    Operation.STEER: {Phase.IDLE: Event.STEER},  # armed, a hop steers in place itself
    Operation.SELF_RIGHT: {Phase.IDLE: Event.SELF_RIGHT},
    Operation.DISCHARGE: {p: Event.DISCHARGE for p in Phase},
    Operation.RELEASE: {p: Event.RELEASE for p in Phase},
}

#: What each phase means to an operator (the reason a request does not fit it).
PHASE_TEXT: dict[Phase, str] = {
    Phase.UNKNOWN: "the cycle is starting up",
    Phase.IDLE: "the spring is not charged",
    Phase.RETRACT: "the linkage is retracting",
    Phase.CHARGE: "the spring is charging",
    Phase.LOCKED: "the spring is charged and held by the pawl",
    Phase.RELEASE: "the pawl is being tripped",
    Phase.TAKEOFF: "the jump is under way",
    Phase.FLIGHT: "the robot is in the air",
    Phase.LANDING: "the robot is landing",
    Phase.SELF_RIGHTING: "the robot is righting itself",
    Phase.STEERING: "the robot is steering",
    Phase.DISCHARGE: "the spring is being unloaded",
    Phase.FAULT: "the cycle is in FAULT",
}


def _possible(operation: Operation, phase: Phase) -> bool:
    event = _FIRST[operation].get(phase)
    return event is not None and (phase, event) in TRANSITIONS


def allowed_requests(phase: Phase, busy: bool = False) -> list[str]:
    """The requests an operator can make in ``phase``, in operator words.

    While an operation runs (``busy``) only abort is; in FAULT only reset.
    """
    words = [] if busy else [WORDS[op] for op in WORDS if _possible(op, phase)]
    if (phase, Event.ABORT) in TRANSITIONS:
        words.append("abort")
    if (phase, Event.RESET) in TRANSITIONS:
        words.append("reset")
    return words


def allowed_text(phase: Phase, busy: bool = False) -> str:
    words = allowed_requests(phase, busy)
    return "allowed now: " + (", ".join(words) if words else "nothing, wait for the phase to end")


def refusal(
    word: str, phase: Phase, code: ErrorCode, reason: str, busy: bool = False
) -> tuple[int, str]:
    """The (error_code, error_msg) of a refused request: what, why, and what the operator can do."""
    return int(code), f"{word} refused in {phase.name}: {reason}; {allowed_text(phase, busy)}"


def wrong_phase(operation: Operation, phase: Phase, busy: bool = False) -> tuple[int, str] | None:
    """The refusal of ``operation`` when ``phase`` has no way to start it, else None."""
    if _possible(operation, phase) and not busy:
        return None
    if busy:
        return refusal(WORDS[operation], phase, ErrorCode.BUSY, "another request is running", busy)
    reason = PHASE_TEXT[phase]
    if operation is Operation.RELEASE:
        reason += " (release needs LOCKED: charge first)"
    return refusal(WORDS[operation], phase, ErrorCode.WRONG_PHASE, reason, busy)


# ----- values -----------------------------------------------------------------------------------


def check_charge(charge_level: float) -> float:
    if not (math.isfinite(charge_level) and 0.0 <= charge_level <= 1.0):
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT, f"charge_level must be in [0, 1], got {charge_level!r}"
        )
    return charge_level


def check_heading(heading_rad: float, reach: tuple[float, float]) -> float:
    """``heading_rad`` if it is in [-pi, pi] and within ``reach`` (rad, unwrapped about the
    robot's heading, as :meth:`CycleController.reachable_headings` gives it)."""
    if not math.isfinite(heading_rad):
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT,
            f"heading must be a finite angle in rad, got {heading_rad!r}",
        )
    if not -math.pi <= heading_rad <= math.pi:
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT,
            f"heading must be in [-pi, pi] rad (not wrapped), got {heading_rad:.3f} rad",
        )
    lo, hi = reach
    eps = 1e-9
    if not any(lo - eps <= heading_rad + k * 2 * math.pi <= hi + eps for k in (-1, 0, 1)):
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT,
            f"heading {heading_rad:.3f} rad ({math.degrees(heading_rad):.0f} deg) is out of the "
            f"steering reach: reachable now {_wrap(lo):.3f} .. {_wrap(hi):.3f} rad "
            f"({math.degrees(_wrap(lo)):.0f} .. {math.degrees(_wrap(hi)):.0f} deg)",
        )
    return heading_rad


def _wrap(angle: float) -> float:
    return math.remainder(angle, 2 * math.pi)


def check_range(range_m: float, reachable: tuple[float, float]) -> float:
    """``range_m`` if it lies in the reachable interval (m, COM range), else refused with it."""
    lo, hi = reachable
    if not (math.isfinite(range_m) and range_m > 0.0):
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT, f"range must be a positive distance in m, got {range_m!r}"
        )
    if not lo <= range_m <= hi:
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT,
            f"range {range_m:.3f} m is not reachable: the model gives {lo:.3f} .. {hi:.3f} m "
            "for this gravity and friction",
        )
    return range_m


@dataclass(frozen=True)
class HopGoal:
    """A checked hop goal; ``range_m`` is NaN for a goal by charge, ``charge_level`` NaN until
    the planner has turned a range into a charge."""

    heading_rad: float
    target: Target
    charge_level: float
    range_m: float


def check_hop_goal(
    heading_rad: float, target: int, charge_level: float, range_m: float, reach: tuple[float, float]
) -> HopGoal:
    """The goal's fields checked (the range against the model later, :func:`check_range`)."""
    try:
        kind = Target(target)
    except ValueError:
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT,
            f"target must be {Target.CHARGE} (by charge) or {Target.RANGE} (by range), "
            f"got {target}",
        ) from None
    if kind is Target.CHARGE:
        check_charge(charge_level)
    elif not (math.isfinite(range_m) and range_m > 0.0):
        raise RequestRefusedError(
            ErrorCode.INVALID_ARGUMENT, f"range must be a positive distance in m, got {range_m!r}"
        )
    check_heading(heading_rad, reach)
    return HopGoal(
        heading_rad=heading_rad,
        target=kind,
        charge_level=charge_level if kind is Target.CHARGE else math.nan,
        range_m=range_m if kind is Target.RANGE else math.nan,
    )


# ----- a held charge ------------------------------------------------------------------------


class Step(Enum):
    """What runs before a hop or a charge, given what the pawl holds."""

    DISCHARGE = "discharge"  # unload fully (the held charge is too high or unknown)
    CHARGE = "charge"  # charge (from IDLE) or top up (from LOCKED) to the requested level


def charge_steps(phase: Phase, held: float, requested: float) -> list[Step]:
    """The steps that bring the spring to ``requested`` before ``Operation.HOP`` releases it.

    From LOCKED: nothing if ``held`` is within :data:`CHARGE_TOLERANCE`; a top-up if it is
    lower; a discharge and a charge if it is higher or unknown (NaN). From IDLE the hop charges
    itself (nothing to do first).
    """
    if phase is not Phase.LOCKED:
        return []
    if math.isnan(held) or held > requested + CHARGE_TOLERANCE:
        return [Step.DISCHARGE, Step.CHARGE]
    if held < requested - CHARGE_TOLERANCE:
        return [Step.CHARGE]
    return []


# ----- a range into a charge ---------------------------------------------------------------------

RangeOf = Callable[[float], float]


def reachable_range(range_of: RangeOf, low_charge: float = MIN_PLAN_CHARGE) -> tuple[float, float]:
    """The interval of COM ranges (m) between ``low_charge`` and a full charge.

    ``range_of(charge)`` is the model's range for a charge (range grows with charge).
    """
    return range_of(low_charge), range_of(1.0)


def com_reach(
    params: HopperParams, gravity: float, mu_s: float, mu_d: float
) -> tuple[float, float]:
    """:func:`reachable_range` of the takeoff model (two hops; loads the kernel: for a child
    process, as :func:`plan_range`)."""
    from hopper_core.dynamics.hop import simulate_hop  # noqa: PLC0415

    return reachable_range(
        lambda c: simulate_hop(params, c, gravity, mu_s, mu_d, flight=False).range_m
    )


def plan_range(  # noqa: PLR0917
    params: HopperParams,
    range_m: float,
    gravity: float,
    mu_s: float,
    mu_d: float,
    reachable: tuple[float, float] | None = None,
) -> tuple[float, tuple[float, float]]:
    """(charge for ``range_m``, reachable interval) from the takeoff model; the charge is NaN
    when the range is outside the interval. Runs where the model's kernel may load (the cycle
    starts a child process for it): the kernel is imported here, not at module level."""
    from hopper_core.dynamics.hop import plan_charge, simulate_hop  # noqa: PLC0415

    def range_of(charge: float) -> float:
        return simulate_hop(params, charge, gravity, mu_s, mu_d, flight=False).range_m

    interval = reachable or reachable_range(range_of)
    if not interval[0] <= range_m <= interval[1]:
        return math.nan, interval
    try:
        charge, _result = plan_charge(params, range_m, gravity, mu_s, mu_d)
    except ConfigError as e:  # no charge hops it (a jump of the model's range): a refusal
        raise RequestRefusedError(ErrorCode.INVALID_ARGUMENT, str(e)) from e
    return float(charge), interval
