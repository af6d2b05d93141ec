"""Where the robot is: dead reckoning from its hops, and a plan of hops to a point.

Frame ``odom``: x, y in m on the ground plane, origin where the robot stood at start, yaw in rad
counter-clockwise from x (the frame of HopperState.heading). The robot cannot see where it
lands; each hop moves it to where the model predicts it comes to rest for the charge that was
released (the landing's tumble, ``HopResult.rest.rest_x_m``; the COM range
``TakeoffReport.range`` when the model has no rest), along the heading it flew, and a
self-righting by the COM shift the righting model gives: where the simulated world puts it. (Not the foot's first strike, ``landing_x``: the legs swing
in flight, so where the foot strikes first jumps between neighbouring charges, and at some it is
unresolved.) Its uncertainty grows
with the distance travelled (``sigma_per_m`` of it, one standard deviation per axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hopper_core.errors import CommandError


@dataclass(frozen=True)
class Pose2D:
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Landing:
    """One dead-reckoned hop: where it landed, along which heading, how far (m)."""

    hop_number: int
    pose: Pose2D
    distance_m: float


@dataclass
class HopOdometry:
    """The dead-reckoned pose and the landings so far (see the module docstring)."""

    start: Pose2D = field(default_factory=Pose2D)
    sigma_per_m: float = 0.05
    landings: list[Landing] = field(default_factory=list)
    travelled_m: float = 0.0

    def __post_init__(self) -> None:
        self._pose = self.start

    @property
    def pose(self) -> Pose2D:
        return self._pose

    def turned(self, yaw_rad: float) -> None:
        """The robot turned in place (steering on the ground); NaN leaves the yaw as it was."""
        if math.isfinite(yaw_rad):
            self._pose = Pose2D(self._pose.x_m, self._pose.y_m, yaw_rad)

    def hop(self, heading_rad: float, distance_m: float, hop_number: int) -> Landing:
        """Move by ``distance_m`` (m) along ``heading_rad``: negative is behind the release (a
        tumble that ends behind it); CommandError if either is not finite."""
        if not (math.isfinite(heading_rad) and math.isfinite(distance_m)):
            raise CommandError(
                f"hop {hop_number}: heading {heading_rad!r} rad and distance {distance_m!r} m "
                "must be finite"
            )
        p = self._pose
        self._pose = Pose2D(
            p.x_m + distance_m * math.cos(heading_rad),
            p.y_m + distance_m * math.sin(heading_rad),
            heading_rad,
        )
        self.travelled_m += abs(distance_m)
        landing = Landing(hop_number, self._pose, distance_m)
        self.landings.append(landing)
        return landing

    def shift(self, heading_rad: float, distance_m: float) -> None:
        """The robot moved on the ground by ``distance_m`` along ``heading_rad`` after its last
        landing (a self-righting rolls its COM): the last landing's pose moves with it."""
        if not (math.isfinite(heading_rad) and math.isfinite(distance_m)) or distance_m == 0.0:
            return
        p = self._pose
        self._pose = Pose2D(
            p.x_m + distance_m * math.cos(heading_rad),
            p.y_m + distance_m * math.sin(heading_rad),
            p.yaw_rad,
        )
        self.travelled_m += abs(distance_m)
        if self.landings:
            last = self.landings[-1]
            self.landings[-1] = Landing(last.hop_number, self._pose, last.distance_m + distance_m)

    def lost(self) -> None:
        """A hop flew whose distance is not known: the position is unknown (NaN) from now on;
        the yaw (the steering's) stays known."""
        self._pose = Pose2D(math.nan, math.nan, self._pose.yaw_rad)

    @property
    def position_known(self) -> bool:
        return math.isfinite(self._pose.x_m) and math.isfinite(self._pose.y_m)

    @property
    def position_variance_m2(self) -> float:
        """Variance of x and of y (m^2), each: (sigma_per_m * distance travelled)^2."""
        return (self.sigma_per_m * self.travelled_m) ** 2


@dataclass(frozen=True)
class PlannedHop:
    """One hop of a plan: heading (rad, odom frame) and the foot landing distance (m)."""

    heading_rad: float
    distance_m: float


def plan_hops(  # noqa: PLR0917
    pose: Pose2D,
    goal_xy_m: tuple[float, float],
    reach: tuple[float, float],
    distances_m: tuple[float, float],
    arrive_within_m: float = 0.1,
    max_hops: int = 50,
) -> list[PlannedHop]:
    """Hops from ``pose`` to ``goal_xy_m``: full hops along the bearing, the last one shortened.

    ``reach`` is the heading interval the steering reaches (rad, unwrapped about the current
    yaw); the bearing must lie inside it (CommandError with the interval otherwise).
    ``distances_m`` is the (shortest, longest) distance a hop can move the robot (what a range
    hop goal asks for). Empty when the goal is within ``arrive_within_m``; a goal no number of
    hops reaches within ``arrive_within_m`` is refused with the distances they add up to.
    """
    if not (math.isfinite(pose.x_m) and math.isfinite(pose.y_m)):
        raise CommandError(
            "the robot's position is unknown (a hop flew that odometry did not see): "
            "no plan from an unknown point"
        )
    dx, dy = goal_xy_m[0] - pose.x_m, goal_xy_m[1] - pose.y_m
    remaining = math.hypot(dx, dy)
    if not math.isfinite(remaining):
        raise CommandError(f"goal {goal_xy_m!r} is not a finite point")
    if remaining <= arrive_within_m:
        return []
    bearing = math.atan2(dy, dx)
    lo, hi = reach
    turned = [bearing + k * 2 * math.pi for k in (-1, 0, 1)]
    inside = [b for b in turned if lo - 1e-9 <= b <= hi + 1e-9]
    if not inside:
        raise CommandError(
            f"the goal lies at bearing {bearing:.3f} rad, outside the steering reach "
            f"{lo:.3f} .. {hi:.3f} rad"
        )
    heading = math.remainder(inside[0], 2 * math.pi)
    shortest, longest = distances_m
    if not 0.0 < shortest <= longest:
        raise CommandError(f"hop distances must satisfy 0 < shortest <= longest, got {distances_m}")
    return [
        PlannedHop(heading, d)
        for d in _hop_distances(remaining, shortest, longest, arrive_within_m, max_hops)
    ]


def _hop_distances(
    remaining: float, shortest: float, longest: float, within: float, max_hops: int
) -> list[float]:
    """Full hops, the last one shortened; a remainder below the shortest hop is shared with
    the hops before it. Where no number of hops adds up to ``remaining`` (a short reach,
    ``shortest`` > ``longest`` / 2: the landing model's), the nearest total within ``within``
    is flown, or the goal is refused with the distances that can be reached."""
    full = math.floor(remaining / longest)
    rest = remaining - full * longest
    if rest <= within:
        hops = [longest] * full
    elif rest >= shortest:
        hops = [longest] * full + [rest]
    else:
        n = full + 1  # the fewest hops that can cover it: share it out evenly if they can
        if n * shortest <= remaining:
            hops = [remaining / n] * n
        elif n * shortest - remaining <= within:
            hops = [shortest] * n  # overshoots by at most `within`
        else:
            reach = ", ".join(
                f"{k * shortest:.2f}-{k * longest:.2f}" for k in range(1, max(full, 1) + 2)
            )
            if not full:
                raise CommandError(
                    f"the goal is {remaining:.2f} m away, nearer than the shortest hop "
                    f"({shortest:.2f} m)"
                )
            raise CommandError(
                f"the goal is {remaining:.2f} m away: hops of {shortest:.2f}-{longest:.2f} m "
                f"add up to {reach} m, none within {within:.2f} m of it"
            )
    if len(hops) > max_hops:
        raise CommandError(f"the goal needs {len(hops)} hops, more than {max_hops}")
    return hops
