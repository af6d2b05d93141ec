"""The results of the dynamics, importable without the integrator (and without numba).

The onboard nodes convert and report hop results but never integrate: they import these
types from here, and :mod:`hopper_core.dynamics` loads its compiled kernel only when
something asks for :func:`~hopper_core.dynamics.hop.simulate_hop` (see
:mod:`hopper_core.dynamics.worker` for a prediction in a child process).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from hopper_core.bodies import GRAVITY_MPS2
from hopper_core.errors import ConfigError

if TYPE_CHECKING:
    from hopper_core.dynamics.newmark import EventRecord

__all__ = [
    "GRAVITY",
    "HopResult",
    "LandingState",
    "RestPose",
    "RestState",
    "RightingResult",
    "TakeoffSeries",
    "ballistic",
    "resolve_gravity",
]

FloatArray = npt.NDArray[np.float64]

#: Surface gravity (m/s²) by body name.
#: Surface gravity per body (m/s^2): the one table, hopper_core.bodies.
GRAVITY: Mapping[str, float] = GRAVITY_MPS2


def resolve_gravity(value: str | float) -> float:
    """``earth``/``moon``/``mars`` or a number (m/s²) → gravity in m/s²."""
    if isinstance(value, str):
        name = value.strip().lower()
        if name in GRAVITY:
            return GRAVITY[name]
        try:
            g = float(name)
        except ValueError as e:
            raise ConfigError(f"gravity must be earth, moon, mars or m/s^2, got {value!r}") from e
    else:
        g = float(value)
    if not (math.isfinite(g) and g > 0.0):
        raise ConfigError(f"gravity must be a positive number of m/s^2, got {value!r}")
    return g


@dataclass(frozen=True)
class TakeoffSeries:
    """Time series of the stance (release to liftoff), one sample per accepted step.

    t (s), normal_force / tangential_force (N), spring_force (N), s1 (m, ahead of the heel
    H), s0 (m, position of H), q1 (rad, foot tilt, toe up), trunk_angle (rad), trunk COM position (m),
    velocity (m/s) and acceleration (m/s²), each shape (n, 2) for the last three, and the
    energy terms (J) with the cumulative friction work (J). ``contact_x`` (m): where the foot
    touches the ground, H or, while the foot pivots on its toe, the toe less the sole's length
    (so it is continuous at the switch and its change is the foot's slide).
    """

    t: FloatArray
    normal_force: FloatArray
    tangential_force: FloatArray
    spring_force: FloatArray
    s1: FloatArray
    s0: FloatArray
    q1: FloatArray
    trunk_angle: FloatArray
    trunk_com: FloatArray
    trunk_velocity: FloatArray
    trunk_acceleration: FloatArray
    kinetic: FloatArray
    gravitational: FloatArray
    elastic: FloatArray
    friction_work: FloatArray
    modes: tuple[str, ...]
    poses: FloatArray
    contact_x: FloatArray | None = None


@dataclass(frozen=True)
class LandingState:
    """Rest state after the landing impact.

    ``landing_x_m``: where the first foot point touched (m, ground frame); ``contact``:
    ``heel`` (H) or ``toe``; ``impact_*``: impulses (N·s); ``upright``: the robot settles on its
    foot (``False``: it tips over and needs self-righting); ``tip_margin_j``: energy (J) left
    over the tipping barrier (> 0 tips over); ``scuff_times_s``: when the foot struck on the way
    up and left the COM rising (the flight went on through them; ``scuffs`` counts them); ``contact`` ``unresolved``: the toe kept
    pressing into the ground, and every landing figure is NaN.
    """

    landing_x_m: float
    touchdown_time_s: float
    contact: str
    impact_normal_ns: float
    impact_tangential_ns: float
    slid_at_impact: bool
    upright: bool
    tip_margin_j: float
    flight_com: FloatArray
    flight_t: FloatArray
    scuff_times_s: tuple[float, ...] = ()

    @property
    def scuffs(self) -> int:
        """How many foot strikes on the way up the flight went on through."""
        return len(self.scuff_times_s)


class RestPose(enum.Enum):
    """How the robot lies once the landing's tumble has stopped (sagittal-plane model).

    ``UPRIGHT``: on the foot's sole (heel and toe on the ground). ``ON_SIDE``: pitched forward
    onto the front of its legs and trunk (the planar model rolls only about the lateral axis,
    so this is the side that faces the hop; the simulator has called it "on its side").
    ``ON_BACK``: pitched backward onto the heel and the back of the trunk, or upside down.
    """

    UPRIGHT = "upright"
    ON_SIDE = "on_side"
    ON_BACK = "on_back"


@dataclass(frozen=True)
class RightingResult:
    """Self-righting from a rest pose, quasi-static mechanics of the righting arm.

    ``success``: the arm turns the robot onto its sole within its torque and joint range;
    ``reason``: why not (empty on success); ``duration_s``: arm travel at the torque-limited
    speed; ``energy_j``: electrical energy drawn (J); ``work_j``: mechanical work of the arm
    (J); ``peak_torque_nm`` against ``torque_limit_nm`` (N·m); ``rolls``: faces it rolls over;
    ``com_shift_m``: the COM's ground displacement along the heading when it is upright (m);
    ``charge_as``: the charge the righting servo draws from the battery over ``duration_s``
    (A·s; ``energy_j`` is it at the arm's supply voltage), what a simulated world's pack gives.
    ``roll_demand``: per roll the arm began (the one that failed too), the servo's sweep at
    the roll's start (rad from where the arm starts) and the largest torque the roll asked of
    the servo (N·m); :meth:`stall_sweep_rad` reads where a servo stalls from it.
    """

    success: bool
    reason: str
    duration_s: float
    energy_j: float
    work_j: float
    peak_torque_nm: float
    torque_limit_nm: float
    rolls: int
    com_shift_m: float
    charge_as: float
    roll_demand: tuple[tuple[float, float], ...] = ()

    @property
    def mean_current_a(self) -> float:
        """The righting servo's mean current over the righting (or the attempt), A; 0 when
        it takes no time."""
        return self.charge_as / self.duration_s if self.duration_s > 0.0 else 0.0

    @property
    def failed_by_torque(self) -> bool:
        """The righting failed because a roll asked more torque than ``torque_limit_nm``
        (not because the arm's range ran out)."""
        return not self.success and self.peak_torque_nm > self.torque_limit_nm

    def stall_sweep_rad(self, limit_nm: float | None = None) -> float:
        """The servo's sweep (rad from where the arm starts) at which a servo giving
        ``limit_nm`` (default ``torque_limit_nm``) stalls against the roll: the start of the
        first roll that asks more. About its fixed pivot a roll asks the most at its start
        (the COM swings toward over the pivot, its lever shrinks), so the arm stops there.
        NaN: no roll asks more than that."""
        limit = self.torque_limit_nm if limit_nm is None else limit_nm
        return next((sweep for sweep, need in self.roll_demand if need > limit), math.nan)


@dataclass(frozen=True)
class RestState:
    """Flight, landing and tumble to rest of one hop (:mod:`hopper_core.dynamics.landing`).

    Distances are in the hop's sagittal plane, measured along the heading from the COM's
    ground point at release: ``touchdown_x_m`` (first outline point to touch), ``rest_x_m``
    (the COM's ground point at rest). ``yaw_rad``: heading change by the tumble (0 in the
    planar model). ``pitch_rad``: the foot axis' angle at rest (rad, counter-clockwise, 0 =
    flat sole). Times from the release (s). Energies (J): ``energy_liftoff_j`` (kinetic +
    gravity + springs where the landing model starts: the takeoff's liftoff, or where its
    stance passes to the toe; gravity's zero at the ground), ``dissipated_joint_j`` (joint
    friction in flight and the legs' lock), ``dissipated_contact_j`` (impacts and sliding,
    the toe's stance included),
    ``energy_created_j`` (largest rise of the total energy over one contact step, ≥ 0, a
    check). ``touchdown_body``: which body touched first; ``lowest_z_m``: the lowest any
    outline point went (≥ 0: no part below the ground). ``righting``: the self-righting from
    this rest (None when upright).
    """

    pose: RestPose
    rest_x_m: float
    yaw_rad: float
    pitch_rad: float
    touchdown_x_m: float
    touchdown_time_s: float
    lock_time_s: float
    rest_time_s: float
    touchdown_body: str
    bounces: int
    energy_liftoff_j: float
    dissipated_joint_j: float
    dissipated_contact_j: float
    energy_created_j: float
    lowest_z_m: float
    at_rest: bool
    righting: RightingResult | None = None

    @property
    def upright(self) -> bool:
        """The robot rests on its sole."""
        return self.pose is RestPose.UPRIGHT

    def rest_point(
        self, start_xy_m: tuple[float, float], heading_rad: float, righted: bool = False
    ) -> tuple[float, float]:
        """Where the COM rests (m, world frame) for a hop from ``start_xy_m`` along
        ``heading_rad``; ``righted``: after a successful self-righting (its COM shift too).
        What the simulated world does, and what the cycle's odometry should step by."""
        d = self.rest_x_m
        if righted and self.righting is not None and self.righting.success:
            d += self.righting.com_shift_m
        return (
            start_xy_m[0] + d * math.cos(heading_rad),
            start_xy_m[1] + d * math.sin(heading_rad),
        )


@dataclass(frozen=True)
class HopResult:
    """Everything one hop predicts; names follow the JSON report and TakeoffReport.msg."""

    charge: float
    gravity_mps2: float
    mu_s: float
    mu_d: float
    spring_energy_j: float
    takeoff_speed_mps: float
    takeoff_angle_rad: float
    takeoff_duration_s: float
    kinetic_energy_j: float
    range_m: float
    apex_m: float
    slide_m: float
    s1_initial_m: float
    peak_fn_n: float
    peak_ft_n: float
    trunk_rotation_rad: float
    constraint_residual_max: float
    energy_error_j: float
    landed_upright: bool
    landing_x_m: float
    events: tuple[EventRecord, ...]
    series: TakeoffSeries
    landing: LandingState | None
    liftoff_q: FloatArray
    liftoff_v: FloatArray
    steps: int
    evaluations: int
    #: Flight with joint friction, landing and tumble to rest (None: not computed).
    rest: RestState | None = None

    @property
    def takeoff_angle_deg(self) -> float:
        """Takeoff angle of the COM velocity above horizontal (deg)."""
        return math.degrees(self.takeoff_angle_rad)

    @property
    def toe_pivot_s(self) -> float:
        """How long the foot pivoted on its toe before the toe-off (s; 0 if it never did)."""
        starts = [e.t for e in self.events if e.kind == "toe"]
        return self.takeoff_duration_s - starts[0] if starts else 0.0

    def report(self) -> dict[str, float | bool | str]:
        """The scalar report (the ``--json`` object); with :attr:`rest`, its ``rest_*`` and
        ``righting_*`` figures too."""
        out = self._takeoff_report()
        rest = self.rest
        if rest is not None:
            out |= {
                "rest_pose": rest.pose.value,
                "rest_x_m": rest.rest_x_m,
                "rest_time_s": rest.rest_time_s,
                "rest_touchdown_x_m": rest.touchdown_x_m,
                "rest_touchdown_body": rest.touchdown_body,
            }
            if rest.righting is not None:
                out |= {
                    "righting_success": rest.righting.success,
                    "righting_duration_s": rest.righting.duration_s,
                    "righting_energy_j": rest.righting.energy_j,
                    "righting_reason": rest.righting.reason,
                }
        return out

    def _takeoff_report(self) -> dict[str, float | bool | str]:
        return {
            "takeoff_speed_mps": self.takeoff_speed_mps,
            "takeoff_angle_deg": self.takeoff_angle_deg,
            "takeoff_duration_s": self.takeoff_duration_s,
            "range_m": self.range_m,
            "apex_m": self.apex_m,
            "slide_m": self.slide_m,
            "s1_initial_m": self.s1_initial_m,
            "peak_fn_n": self.peak_fn_n,
            "peak_ft_n": self.peak_ft_n,
            "spring_energy_j": self.spring_energy_j,
            "kinetic_energy_j": self.kinetic_energy_j,
            "trunk_rotation_deg": math.degrees(self.trunk_rotation_rad),
            "landed_upright": self.landed_upright,
            "landing_x_m": self.landing_x_m,
            "constraint_residual_max": self.constraint_residual_max,
            "energy_error_j": self.energy_error_j,
            "charge": self.charge,
            "gravity_mps2": self.gravity_mps2,
            "mu_s": self.mu_s,
            "mu_d": self.mu_d,
            "events": " ".join(f"{e.kind}@{e.t * 1e3:.2f}ms" for e in self.events),
        }


def ballistic(vx: float, vz: float, gravity: float) -> tuple[float, float, float]:
    """Closed-form (range m, apex m, flight time s) back to the launch height."""
    t_flight = 2.0 * vz / gravity
    return vx * t_flight, vz * vz / (2.0 * gravity), t_flight
