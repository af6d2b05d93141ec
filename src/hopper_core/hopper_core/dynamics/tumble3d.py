"""The tumble after a hop in 3-D (MuJoCo), a cross-check of the planar contact model (issue 25).

The planar landing (:mod:`hopper_core.dynamics.landing`) locks the legs into one rigid body
and tumbles its outline on flat ground in the sagittal plane
(:func:`~hopper_core.dynamics.contact_model.tumble`): it cannot say at what yaw the robot
comes to rest, how far it drifts sideways, or whether it ends on a true side (a roll). This
module takes the same lock (the :class:`~hopper_core.dynamics.landing.LandingRun`'s locked
body and its state) and steps it in MuJoCo:

* **one free body**, its collision shape the planar convex hull extruded across the robot's
  lateral width (:data:`LATERAL_WIDTH`: the parameter file has no width, so it is an explicit
  input, *assumed*); mass and COM are the file's (the locked linkage's); the **pitch inertia
  is the linkage's** (the landing model's, about the COM); the **roll and yaw inertias** take
  the linkage's in-plane spread plus the **extruded shape's lateral one** (the mass uniform
  across the width, m w²/12): the file says nothing of how the mass spreads across, and the
  hull filled uniformly is not physical with the linkage's pitch (:func:`inertia_tensor`);
  the collision points are the extruded hull's corners (a small sphere at each);
* flat ground (or a ground tilted across the heading: gravity turned in the ground's frame,
  the lock taken from the planar landing under the slope-normal part of gravity, and the
  sideways drift from the toe-off to the lock added);
* the contact: MuJoCo's soft constraint with **one** Coulomb coefficient per contact, set to
  the pair's μd (MuJoCo has no static coefficient: a contact sticks while its force is in the
  μd cone, the planar model holds up to μs while sticking); the normal is a linear
  spring-damper in the constraint space (``solref`` = time constant, damping ratio) whose
  damping ratio is set so that a single-point impact rebounds with the planar model's
  restitution 0.2 (:func:`damping_ratio_for_restitution`, the dashpot with the unilateral
  force cut-off), ``solimp`` flat at 0.95 so that ratio holds at every penetration.

The rest is classified in 3-D (:class:`Pose3D`: upright, on its back, on its front, the planar
model's ``ON_SIDE``, on its left or right side) with the yaw and the rest position (x along
the heading from the COM at release, y lateral, + left). ``python -m
hopper_core.dynamics.tumble3d --out docs/figures/landing3d`` writes the cross-check against
the planar tumble, the perturbation study and the width table (markdown) and the PNGs.

No clock reads and no global random generator: the study takes a seeded
``numpy.random.Generator``.
"""

from __future__ import annotations

import argparse
import enum
import functools
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco  # type: ignore[import-untyped]
import numpy as np
import numpy.typing as npt

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics.contact_model import RigidOutline
from hopper_core.dynamics.hop import simulate_hop
from hopper_core.dynamics.landing import (
    ON_GROUND_M,
    REST_HOLD_S,
    LandingOptions,
    LandingRun,
    simulate_landing,
)
from hopper_core.dynamics.result import HopResult, RestPose
from hopper_core.errors import ConfigError, DynamicsError
from hopper_core.mechanism.linkage import Linkage
from hopper_core.params import HopperParams, load_params
from hopper_core.params.design import DesignData, load_design

__all__ = [
    "CORNER_RADIUS_M",
    "LATERAL_WIDTH",
    "SCENARIOS",
    "STUDY_CHARGES",
    "ExternalEntry",
    "Lock",
    "LockCache",
    "Perturbation",
    "Pose3D",
    "Rest3D",
    "Sample",
    "Tumble3DOptions",
    "by_charge_table",
    "calibrated_damping_ratio",
    "classify_rest_3d",
    "cross_check",
    "cross_check_table",
    "damping_ratio_for_restitution",
    "draw_perturbation",
    "inertia_table",
    "inertia_tensor",
    "linkage_second_moments",
    "lock_for_hop",
    "lock_from_landing",
    "main",
    "mjcf",
    "model_for",
    "peak_penetration_m",
    "perturbation_study",
    "perturbation_table",
    "prism_vertices",
    "restitution_of_damping_ratio",
    "static_penetration_m",
    "tumble3d",
    "width_study",
    "width_table",
    "write_figures",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ExternalEntry:
    """An entry the parameter file does not hold: value (SI), unit, and where it comes from."""

    value: float
    unit: str
    source: str


#: The robot's lateral width: the extrusion of the planar hull. Not in ``params/hopper.yaml``
#: (its ``design:`` envelopes are in-plane: foot height, bar width, trunk height).
LATERAL_WIDTH = ExternalEntry(
    0.08,
    "m",
    "assumed: two 60 g servos side by side in the trunk (paper §5; a standard servo is "
    "~20 mm x 40 mm in plan) and the two springs either side of the sagittal plane; the "
    "study shows how much the rest depends on it",
)

#: The charges of the cross-check (issue 25's landing study sweep).
STUDY_CHARGES = (0.3, 0.5, 0.6, 0.7, 0.9, 1.0)
#: Radius of the contact sphere at each hull corner (m): small against every length of the
#: outline (the bars are 20 mm wide), so the contact geometry is the hull's to 0.1 mm.
CORNER_RADIUS_M = 1e-4
#: |sin| of the lateral axis' elevation above which the robot lies on a side (45°).
SIDE_SIN = math.sin(math.radians(45.0))


def restitution_of_damping_ratio(zeta: float) -> float:
    """Normal restitution of a linear spring-damper contact whose force may push, never pull.

    Penetration r̈ + 2ζω ṙ + ω² r = 0 from r = 0, ṙ = −v₀; the contact lets go where the
    force 2ζω ṙ + ω² r falls to zero (before r returns to 0), e = ṙ there / v₀ (Schwager &
    Pöschel 2007): e = exp(−ζ/√(1−ζ²) · (π − atan2(2ζ√(1−ζ²), 1 − 2ζ²))), 0 < ζ < 1.
    Independent of ω and v₀ (gravity over the contact's few ms is left out).
    """
    if not 0.0 < zeta < 1.0:
        raise ConfigError(f"damping ratio must be in (0, 1), got {zeta!r}")
    w = math.sqrt(1.0 - zeta * zeta)
    return math.exp(-(zeta / w) * (math.pi - math.atan2(2.0 * zeta * w, 1.0 - 2.0 * zeta * zeta)))


def damping_ratio_for_restitution(e: float) -> float:
    """The damping ratio ζ whose contact rebounds with restitution ``e`` (bisection; e falls
    monotonically from 1 at ζ → 0 to 0 at ζ → 1)."""
    if not 0.0 < e < 1.0:
        raise ConfigError(f"restitution must be in (0, 1) for a spring-damper contact, got {e!r}")
    lo, hi = 1e-9, 1.0 - 1e-12
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if restitution_of_damping_ratio(mid) > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _probe_restitution(model: Any, data: Any, zeta: float, speed: float) -> float:
    """The rebound ratio of MuJoCo's point contact with damping ratio ``zeta``, struck at
    ``speed``."""
    model.geom_solref[:, 1] = zeta
    mujoco.mj_resetData(model, data)
    data.qpos[2] = model.geom_size[1, 0]
    data.qvel[2] = -speed
    touched = False
    for _ in range(100_000):
        mujoco.mj_step(model, data)
        touched = touched or data.ncon > 0
        if touched and data.ncon == 0:
            break
    return float(data.qvel[2]) / speed


@functools.lru_cache(maxsize=64)
def calibrated_damping_ratio(  # noqa: PLR0917
    restitution: float,
    timeconst_s: float,
    step_s: float,
    impedance: float,
    integrator: str,
    gravity: float,
    speed_mps: float,
) -> float:
    """The damping ratio at which MuJoCo's own contact rebounds with ``restitution``.

    :func:`damping_ratio_for_restitution` is the continuous dashpot's. MuJoCo's differs in two
    ways: its step (at 0.25 ms the dashpot's ζ rebounds 0.18, not 0.2), and gravity: the
    constraint holds the penetration on its spring-damper whatever the free acceleration, so
    the contact lets go only where that acceleration reaches −g, early, and the rebound falls
    with the impact speed (0.176 at 1 m/s). A sphere of radius ``CORNER_RADIUS_M`` struck onto
    the plane at ``speed_mps`` under ``gravity`` is solved for ζ by bisection.
    """
    d = impedance
    xml = f"""<mujoco><option timestep="{step_s:.12g}" gravity="0 0 {-gravity:.12g}"
  integrator="{integrator}"/>
  <default><geom condim="1" solref="{timeconst_s:.12g} 0.5" solimp="{d} {d} 0.001 0.5 2"/></default>
  <worldbody><geom type="plane" size="0 0 1"/><body><freejoint/>
  <geom type="sphere" size="{CORNER_RADIUS_M}" mass="1"/></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    z0 = damping_ratio_for_restitution(restitution)
    lo, hi = 0.25 * z0, min(0.999, 1.5 * z0)

    def e(z: float) -> float:
        return _probe_restitution(model, data, z, speed_mps)

    if not e(lo) > restitution > e(hi):
        raise ConfigError(f"no damping ratio gives restitution {restitution} at this step")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if e(mid) > restitution:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Tumble3DOptions:
    """The 3-D tumble's choices beyond the lock (SI units).

    ``width_m``: the lateral width (:data:`LATERAL_WIDTH`, assumed). ``step_s``: MuJoCo's
    time step (the planar tumble's 0.25 ms). ``contact_timeconst_s``: the normal
    spring-damper's time constant (its natural frequency is 1/(timeconst·ζ)); 2 ms keeps 8
    steps per time constant (MuJoCo asks at least 2) and the penetration at a 3 m/s strike
    near 2 mm. ``impedance``: solimp's d, flat (dmin = dmax; MuJoCo's default dmax 0.95):
    with d constant the contact's stiffness and damping scale together and the damping ratio
    is the contact's at any depth. (At 0.99 a robot lying on its side across a 6-7° slope
    chattered at 1.5 mm/s and never came to rest: 2 of 48 tilted tumbles; MuJoCo's no-slip
    pass cures that too but breaks the left-right symmetry, 2 mm of y at charge 0.9.)
    ``restitution``: None takes the landing model's (:class:`LandingOptions`); solref's damping
    ratio is MuJoCo's own for it (``calibrate_damping``), at ``calibration_speed_mps`` (2 m/s:
    the tumble's strikes come at 1-4 m/s; a soft contact's rebound falls with the speed under
    gravity, the planar model's Newton restitution does not). Rest as the
    planar model: every outline corner slower than ``rest_speed_mps`` for ``rest_hold_s``
    while touching the ground; ``t_max_s`` gives up. ``integrator``: MuJoCo's RK4 (with the
    mesh and solimp 0.99 its default semi-implicit Euler kept the charge-0.3 robot resting on
    two edges rocking in a 4 mm/s limit cycle; with the defaults here Euler rests it too).
    ``collision``: ``corners`` (a sphere of :data:`CORNER_RADIUS_M` at each extruded hull
    corner, the only points of the hull that can touch a plane, as the planar model's
    vertices) or ``mesh`` (MuJoCo's convex mesh against the plane, up to 4 contacts, which
    keeps switching among the 5-6 corners of a face the robot lies on and never rests there).
    """

    width_m: float = LATERAL_WIDTH.value
    step_s: float = 2.5e-4
    contact_timeconst_s: float = 2e-3
    impedance: float = 0.95
    restitution: float | None = None
    rest_speed_mps: float = 1e-3
    rest_hold_s: float = REST_HOLD_S
    t_max_s: float = 20.0
    record_every: int = 8
    solver_iterations: int = 100
    integrator: str = "RK4"
    collision: str = "corners"
    calibrate_damping: bool = True
    calibration_speed_mps: float = 2.0

    def damping_ratio(self, restitution: float, gravity: float) -> float:
        """solref's damping ratio for ``restitution``: MuJoCo's own contact's, struck at
        ``calibration_speed_mps`` under ``gravity`` (:func:`calibrated_damping_ratio`), or the
        continuous dashpot's when ``calibrate_damping`` is off."""
        if not self.calibrate_damping:
            return damping_ratio_for_restitution(restitution)
        return calibrated_damping_ratio(
            restitution,
            self.contact_timeconst_s,
            self.step_s,
            self.impedance,
            self.integrator,
            gravity,
            self.calibration_speed_mps,
        )

    def __post_init__(self) -> None:
        for name in ("width_m", "step_s", "contact_timeconst_s", "rest_speed_mps", "t_max_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"tumble3d option {name} must be positive, got {value!r}")
        if self.contact_timeconst_s < 2.0 * self.step_s:
            raise ConfigError("the contact time constant must be at least two time steps")
        if self.integrator not in {"Euler", "RK4", "implicit", "implicitfast"}:
            raise ConfigError(f"unknown MuJoCo integrator {self.integrator!r}")
        if self.collision not in {"corners", "mesh"}:
            raise ConfigError(f"collision must be 'corners' or 'mesh', got {self.collision!r}")
        if not 0.0 < self.impedance < 1.0:
            raise ConfigError(f"impedance must be in (0, 1), got {self.impedance!r}")


@dataclass(frozen=True)
class Perturbation:
    """Out-of-plane disturbances at the lock: a lateral COM velocity (m/s, + left), a roll
    rate about the heading (rad/s, right-handed about +x: + lifts the left side, rolling the
    robot towards its right side), and the ground tilted across the heading (rad, + falls
    away to the robot's right, −y)."""

    lateral_velocity_mps: float = 0.0
    roll_rate_rad_s: float = 0.0
    ground_tilt_rad: float = 0.0

    def __post_init__(self) -> None:
        if not abs(self.ground_tilt_rad) < math.radians(45.0):
            raise ConfigError(f"ground tilt must be within 45 deg, got {self.ground_tilt_rad!r}")


@dataclass(frozen=True)
class Lock:
    """The locked robot as the planar landing hands it over, in the ground's frame.

    ``body``: the hull (vertices relative to the COM, body frame = world frame at the lock),
    mass and pitch inertia (the linkage's); ``state``: [x, z, θ, ẋ, ż, θ̇] at the lock
    (θ counter-clockwise in the x-z plane, i.e. about −y); ``foot_angle_rad``: the foot axis'
    angle at the lock (the pose classification's reference); ``inplane_moments_kgm2``: the
    linkage's [∫x², ∫z², ∫xz] dm about the COM (:func:`linkage_second_moments`);
    ``release_com_x_m``: the COM's x
    at release; ``lateral_y_m``/``lateral_vy_mps``: the sideways drift gravity's across-slope
    part gave the flight before the lock; the planar tumble's own rest (``planar_*``) from
    the same lock.
    """

    body: RigidOutline
    state: FloatArray
    foot_angle_rad: float
    release_com_x_m: float
    t_lock_s: float
    gravity_mps2: float
    mu_s: float
    mu_d: float
    restitution: float
    inplane_moments_kgm2: FloatArray = field(default_factory=lambda: np.zeros(3))
    ground_tilt_rad: float = 0.0
    lateral_y_m: float = 0.0
    lateral_vy_mps: float = 0.0
    planar_pose: RestPose | None = None
    planar_rest_x_m: float = float("nan")
    planar_rest_time_s: float = float("nan")
    planar_touchdown_body: str = ""
    planar_traj: FloatArray = field(repr=False, default_factory=lambda: np.zeros((0, 7)))
    charge: float = float("nan")


def lock_from_landing(  # noqa: PLR0917
    run: LandingRun,
    hop: HopResult,
    params: HopperParams,
    design: DesignData,
    restitution: float,
    ground_tilt_rad: float = 0.0,
    gravity_mps2: float | None = None,
) -> Lock:
    """The :class:`Lock` of a planar landing ``run`` of ``hop`` (``gravity_mps2``: the
    magnitude of gravity when the run was made under its slope-normal part)."""
    g = hop.gravity_mps2 if gravity_mps2 is None else gravity_mps2
    # The ground holds the foot until its last stance ends; then the across-slope part of
    # gravity drifts the COM sideways until the lock (in flight it acts on the COM only).
    leave = max([hop.takeoff_duration_s, *(st.t for st in run.stances)])
    flight = max(run.rest.lock_time_s - leave, 0.0)
    g_side = -g * math.sin(ground_tilt_rad)
    return Lock(
        body=run.body,
        state=np.array(run.lock_state, dtype=np.float64),
        foot_angle_rad=float(run.lock_q[0]),
        inplane_moments_kgm2=linkage_second_moments(params, design, hop.charge, run.lock_q),
        release_com_x_m=run.release_com_x_m,
        t_lock_s=run.rest.lock_time_s,
        gravity_mps2=g,
        mu_s=hop.mu_s,
        mu_d=hop.mu_d,
        restitution=restitution,
        ground_tilt_rad=ground_tilt_rad,
        lateral_y_m=0.5 * g_side * flight * flight,
        lateral_vy_mps=g_side * flight,
        planar_pose=run.rest.pose,
        planar_rest_x_m=run.rest.rest_x_m,
        planar_rest_time_s=run.rest.rest_time_s,
        planar_touchdown_body=run.rest.touchdown_body,
        planar_traj=np.asarray(run.tumble.traj),
        charge=hop.charge,
    )


def lock_for_hop(  # noqa: PLR0917
    params: HopperParams,
    charge: float,
    gravity: float = EARTH_GRAVITY_MPS2,
    mu_s: float = DEFAULT_MU_S,
    mu_d: float = DEFAULT_MU_D,
    ground_tilt_rad: float = 0.0,
    design: DesignData | None = None,
    options: LandingOptions | None = None,
) -> Lock:
    """The hop at ``charge`` from the file's parameters to its lock (the planar landing, no
    righting), on ground tilted ``ground_tilt_rad`` across the heading: the in-plane motion
    is the planar model's under g·cos(tilt), the sideways part g·sin(tilt) drifts the COM."""
    opts = replace(options or LandingOptions(), righting=False)
    g_plane = gravity * math.cos(ground_tilt_rad)
    hop = simulate_hop(params, charge, g_plane, mu_s, mu_d, to_rest=False)
    design = design or load_design()
    run = simulate_landing(params, hop, opts, design)
    return lock_from_landing(run, hop, params, design, opts.restitution, ground_tilt_rad, gravity)


def prism_vertices(body: RigidOutline, width_m: float) -> tuple[FloatArray, tuple[str, ...]]:
    """The hull extruded across ``width_m``: (2n, 3) corners in the body frame (x forward, y
    left, z up; the planar (x, z) at y = ±w/2), left copies first, with their labels."""
    v = np.asarray(body.vertices, dtype=np.float64)
    n = len(v)
    out = np.zeros((2 * n, 3))
    for k, y in enumerate((0.5 * width_m, -0.5 * width_m)):
        out[k * n : (k + 1) * n, 0] = v[:, 0]
        out[k * n : (k + 1) * n, 1] = y
        out[k * n : (k + 1) * n, 2] = v[:, 1]
    return out, body.labels + body.labels


def linkage_second_moments(
    params: HopperParams, design: DesignData, charge: float, q: FloatArray
) -> FloatArray:
    """In-plane second moments of the locked linkage's mass about its COM: [∫x², ∫z², ∫xz]
    dm (kg·m², the lock's frame).

    Each bar's mass at its COM (the file's), plus its own inertia I_i spread as a uniform
    rectangle along its axis (angle γ_i) and across it: the share L²/(L² + w²) along, with L
    its length and w its envelope (foot: sole and ``foot_height``; trunk: ``total_length``
    and ``trunk_height``; shank, thigh, bars 5, 6: ``bar_width``). The trace ∫(x² + z²) dm is
    the linkage's pitch inertia exactly (the landing model's).
    """
    link = Linkage(params, params.l5_for_charge(charge))
    pts = link.points(q)
    com = link.com(q)
    p = params
    lengths = (p.foot_sole_length_m, p.l2_m, p.l3_m, p.L4_m, link.l5_m, p.l6_m + p.l6pp_m)
    widths = (
        design.foot_height_m,
        design.bar_width_m,
        design.bar_width_m,
        design.trunk_height_m,
        design.bar_width_m,
        design.bar_width_m,
    )
    J = np.zeros((2, 2))
    for i in range(6):
        r = pts[f"com{i + 1}"] - com
        d = np.array([math.cos(q[i]), math.sin(q[i])])
        n = np.array([-d[1], d[0]])
        along = lengths[i] ** 2 / (lengths[i] ** 2 + widths[i] ** 2)
        own = link.inertia[i] * (along * np.outer(d, d) + (1.0 - along) * np.outer(n, n))
        J += link.mass[i] * np.outer(r, r) + own
    return np.array([J[0, 0], J[1, 1], J[0, 1]])


def inertia_tensor(lock: Lock, width_m: float) -> FloatArray:
    """The locked robot's inertia about its COM in the body frame (3×3, kg·m²).

    I_yy (pitch) is the linkage's (``body.inertia_kgm2``, the landing model's). Roll and yaw
    take the linkage's in-plane spread (:func:`linkage_second_moments`) plus the extrusion's
    lateral one, the mass uniform across the width: I_xx = ∫z² + m w²/12, I_zz = ∫x² + m w²/12,
    I_xz = −∫xz. (The hull filled uniformly would not do: its in-plane spread is far wider
    than the linkage's, whose mass sits in the trunk, and with the linkage's pitch its
    principal moments break the triangle inequality.) Lateral symmetry keeps the pitch axis
    principal (I_xy = I_yz = 0).
    """
    body = lock.body
    m = body.mass_kg
    sxx, szz, sxz = (float(v) for v in lock.inplane_moments_kgm2)
    lateral = m * width_m * width_m / 12.0
    return np.array(
        [
            [szz + lateral, 0.0, -sxz],
            [0.0, body.inertia_kgm2, 0.0],
            [-sxz, 0.0, sxx + lateral],
        ]
    )


def _fmt(values: Sequence[float] | FloatArray) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.ravel(values))


def _gravity_vector(g: float, tilt: float) -> FloatArray:
    """Gravity in the ground's frame (x along the heading, y left, z the ground's normal)."""
    return np.array([0.0, -g * math.sin(tilt), -g * math.cos(tilt)])


def mjcf(lock: Lock, options: Tumble3DOptions | None = None) -> str:
    """The MJCF (XML) of the locked robot over its ground, in the ground's frame."""
    opts = options or Tumble3DOptions()
    verts, _ = prism_vertices(lock.body, opts.width_m)
    inertia = inertia_tensor(lock, opts.width_m)
    e = opts.restitution if opts.restitution is not None else lock.restitution
    zeta = opts.damping_ratio(e, lock.gravity_mps2)
    grav = _gravity_vector(lock.gravity_mps2, lock.ground_tilt_rad)
    d = opts.impedance
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], 0.0]
    if opts.collision == "mesh":
        hull = '      <geom name="hull" type="mesh" mesh="outline"/>'
    else:
        # The hull's corners are the only points of it that can touch a plane: one small
        # sphere at each (the planar model's contact set), the mesh drawn only.
        rows = ['      <geom name="hull" type="mesh" mesh="outline" contype="0" conaffinity="0"/>']
        rows += [
            f'      <geom name="corner{k}" type="sphere" size="{CORNER_RADIUS_M:.6g}" '
            f'pos="{_fmt(c)}"/>'
            for k, c in enumerate(verts)
        ]
        hull = "\n".join(rows)
    return f"""<mujoco model="hopper_locked">
  <compiler angle="radian"/>
  <option timestep="{opts.step_s:.12g}" gravity="{_fmt(grav)}" cone="elliptic"
          integrator="{opts.integrator}" solver="Newton" iterations="{opts.solver_iterations}"
          tolerance="1e-12"/>
  <default>
    <geom condim="3" friction="{lock.mu_d:.12g} 0 0" margin="0"
          solref="{opts.contact_timeconst_s:.12g} {zeta:.12g}" solimp="{d:.12g} {d:.12g} 0.001 0.5 2"/>
  </default>
  <asset>
    <mesh name="outline" vertex="{_fmt(verts)}"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.05"/>
    <body name="robot" pos="0 0 1">
      <freejoint name="free"/>
      <inertial pos="0 0 0" mass="{lock.body.mass_kg:.12g}" fullinertia="{_fmt(full)}"/>
{hull}
    </body>
  </worldbody>
</mujoco>
"""


class Pose3D(enum.Enum):
    """Rest pose in 3-D. ``UPRIGHT``: heel and toe on the ground, the lateral axis level;
    ``ON_BACK``/``ON_FRONT``: pitched back / forward (the planar model's ``ON_BACK`` and
    ``ON_SIDE``); ``ON_LEFT_SIDE``/``ON_RIGHT_SIDE``: rolled more than 45° onto that side."""

    UPRIGHT = "upright"
    ON_BACK = "on_back"
    ON_FRONT = "on_front"
    ON_LEFT_SIDE = "on_left_side"
    ON_RIGHT_SIDE = "on_right_side"

    @property
    def planar(self) -> RestPose | None:
        """The planar model's name for this pose (None: a roll it cannot have)."""
        return _PLANAR.get(self)


_PLANAR = {
    Pose3D.UPRIGHT: RestPose.UPRIGHT,
    Pose3D.ON_BACK: RestPose.ON_BACK,
    Pose3D.ON_FRONT: RestPose.ON_SIDE,
}


def _rotation(quat: FloatArray) -> FloatArray:
    w, x, y, z = (float(c) for c in quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _quat_pitch(theta: float) -> FloatArray:
    """The planar θ (counter-clockwise in x-z, about −y) as a quaternion (w, x, y, z)."""
    return np.array([math.cos(0.5 * theta), 0.0, -math.sin(0.5 * theta), 0.0])


def classify_rest_3d(  # noqa: PLR0917
    verts: FloatArray,
    labels: Sequence[str],
    pos: FloatArray,
    quat: FloatArray,
    foot_angle: float,
    clearance_m: float = 0.0,
) -> tuple[Pose3D, float, float, float]:
    """Pose, yaw, pitch and roll (rad) of the body at (``pos``, ``quat``).

    On a side when the body's lateral axis stands more than 45° out of the ground plane (+y
    up: lying on its right side). Otherwise upright when a heel and a toe corner touch, else
    by the foot's pitch as the planar :func:`~hopper_core.dynamics.landing.classify_rest`.
    Pitch θ = atan2(x_b·ẑ, z_b·ẑ) (the planar angle, yaw-free), roll = asin(y_b·ẑ). Yaw is the
    heading of the linkage's plane (the lateral axis turned back by 90°); on a side, where
    that plane lies on the ground and yaw and pitch are one rotation, the heading of the body
    x axis (the hop direction at the lock). ``clearance_m``: how far above a corner its
    contact point is reached (the corner spheres' radius).
    """
    R = _rotation(quat)
    xb, yb, zb = R[:, 0], R[:, 1], R[:, 2]
    roll = math.asin(max(-1.0, min(1.0, float(yb[2]))))
    theta = math.atan2(float(xb[2]), float(zb[2]))
    z = pos[2] + verts @ R[2] - clearance_m
    if abs(yb[2]) > SIDE_SIN:
        yaw = math.atan2(float(xb[1]), float(xb[0]))
        pose = Pose3D.ON_RIGHT_SIDE if yb[2] > 0.0 else Pose3D.ON_LEFT_SIDE
        return pose, yaw, theta, roll
    yaw = math.atan2(-float(yb[0]), float(yb[1]))
    touching = {labels[i] for i in range(len(z)) if z[i] < ON_GROUND_M}
    if {"heel", "toe"} <= touching:
        return Pose3D.UPRIGHT, yaw, theta, roll
    pitch = math.remainder(foot_angle + theta, 2.0 * math.pi)
    if pitch > 0.0 or abs(pitch) > 0.75 * math.pi:
        return Pose3D.ON_BACK, yaw, theta, roll
    return Pose3D.ON_FRONT, yaw, theta, roll


@dataclass(frozen=True)
class Rest3D:
    """A 3-D tumble from the lock to rest.

    ``pose``, ``yaw_rad``, ``pitch_rad`` (the planar θ at rest), ``roll_rad``; ``x_m``: the
    COM's rest along the heading from the COM at release (the planar ``rest_x_m``), ``y_m``
    lateral (+ left); ``rest_time_s`` from the release (the hold left out, as the planar
    model's); ``at_rest``; ``touchdown_body``: the first outline body to touch;
    ``lowest_z_m``: the deepest corner over the run (< 0: MuJoCo's soft penetration);
    ``rest_penetration_m``: the deepest corner at rest; ``energy_j``: kinetic + potential
    (gravity's zero on the ground at the origin) at each recorded step, ``contact`` whether
    the step had a contact; ``traj``: (k, 8) t, COM position, quaternion; ``steps``.
    """

    pose: Pose3D
    x_m: float
    y_m: float
    yaw_rad: float
    pitch_rad: float
    roll_rad: float
    rest_time_s: float
    at_rest: bool
    touchdown_body: str
    lowest_z_m: float
    rest_penetration_m: float
    energy_start_j: float
    energy_end_j: float
    steps: int
    traj: FloatArray = field(repr=False)
    energy_j: FloatArray = field(repr=False)
    contact: npt.NDArray[np.bool_] = field(repr=False)


def model_for(lock: Lock, options: Tumble3DOptions | None = None) -> Any:
    """The compiled ``mujoco.MjModel`` of :func:`mjcf`."""
    try:
        return mujoco.MjModel.from_xml_string(mjcf(lock, options))
    except ValueError as e:
        raise DynamicsError(f"MuJoCo would not compile the locked robot: {e}") from e


def tumble3d(
    lock: Lock,
    perturbation: Perturbation | None = None,
    options: Tumble3DOptions | None = None,
) -> Rest3D:
    """Step the locked robot from ``lock`` (with ``perturbation`` added) to rest in MuJoCo."""
    opts = options or Tumble3DOptions()
    pert = perturbation or Perturbation()
    if not math.isclose(pert.ground_tilt_rad, lock.ground_tilt_rad, abs_tol=1e-12):
        raise ConfigError(
            "the lock was made for another ground tilt: build it with lock_for_hop(..., "
            f"ground_tilt_rad={pert.ground_tilt_rad!r})"
        )
    model = model_for(lock, opts)
    data = mujoco.MjData(model)
    verts, labels = prism_vertices(lock.body, opts.width_m)
    inertia = inertia_tensor(lock, opts.width_m)
    m = lock.body.mass_kg
    grav = _gravity_vector(lock.gravity_mps2, lock.ground_tilt_rad)
    s = lock.state
    data.qpos[:3] = (s[0], lock.lateral_y_m, s[1])
    data.qpos[3:7] = _quat_pitch(float(s[2]))
    R0 = _rotation(data.qpos[3:7])
    omega_world = np.array([pert.roll_rate_rad_s, -float(s[5]), 0.0])
    data.qvel[:3] = (s[3], lock.lateral_vy_mps + pert.lateral_velocity_mps, s[4])
    data.qvel[3:6] = R0.T @ omega_world  # a free joint's angular velocity is in the body frame
    mujoco.mj_forward(model, data)

    qpos, qvel = data.qpos, data.qvel

    def energy() -> float:
        v = qvel[:3]
        w = qvel[3:6]
        return float(0.5 * m * (v @ v) + 0.5 * (w @ inertia @ w) - m * (grav @ qpos[:3]))

    h = opts.step_s
    n_max = math.ceil(opts.t_max_s / h)
    t = lock.t_lock_s
    energies = np.empty(n_max + 1)
    contacts = np.zeros(n_max + 1, dtype=np.bool_)
    energies[0] = e0 = energy()
    traj = [np.concatenate([[t], qpos[:7]])]
    rbuf = np.empty(9)
    mujoco.mju_quat2Mat(rbuf, qpos[3:7])
    # A corner sphere touches the ground with its centre one radius above it: heights are the
    # spheres' bottoms (the hull grown by the radius).
    clear = CORNER_RADIUS_M if opts.collision == "corners" else 0.0
    lowest = float((qpos[2] + verts @ rbuf[6:9]).min()) - clear
    cx, cy, cz = (np.ascontiguousarray(verts[:, k]) for k in range(3))
    rest2 = opts.rest_speed_mps**2
    touchdown = ""
    still_since = -1.0
    at_rest = False
    steps = 0
    while steps < n_max:
        mujoco.mj_step(model, data)
        steps += 1
        t += h
        mujoco.mju_quat2Mat(rbuf, qpos[3:7])
        R = rbuf.reshape(3, 3)
        z = qpos[2] + verts @ R[2] - clear
        lowest = min(lowest, float(z.min()))
        in_contact = data.ncon > 0
        if in_contact and not touchdown:
            touchdown = labels[int(np.argmin(z))]
        # Every corner's speed, in the body frame: |Rᵀv + ω × r| (a free joint's ω is local).
        vb = R.T @ qvel[:3]
        w0, w1, w2 = float(qvel[3]), float(qvel[4]), float(qvel[5])
        ux = vb[0] + w1 * cz - w2 * cy
        uy = vb[1] + w2 * cx - w0 * cz
        uz = vb[2] + w0 * cy - w1 * cx
        fastest2 = float((ux * ux + uy * uy + uz * uz).max())
        energies[steps] = energy()
        contacts[steps] = in_contact
        if steps % opts.record_every == 0:
            traj.append(np.concatenate([[t], qpos[:7]]))
            if not np.all(np.isfinite(qpos)):
                raise DynamicsError(f"the 3-D tumble diverged at t = {t:.4f} s")
        if fastest2 < rest2 and in_contact:
            if still_since < 0.0:
                still_since = t
            elif t - still_since >= opts.rest_hold_s - 0.5 * h:
                at_rest = True
                break
        else:
            still_since = -1.0
    traj.append(np.concatenate([[t], data.qpos[:7]]))
    pos = np.array(data.qpos[:3])
    quat = np.array(data.qpos[3:7])
    pose, yaw, pitch, roll = classify_rest_3d(verts, labels, pos, quat, lock.foot_angle_rad, clear)
    R = _rotation(quat)
    return Rest3D(
        pose=pose,
        x_m=float(pos[0]) - lock.release_com_x_m,
        y_m=float(pos[1]),
        yaw_rad=yaw,
        pitch_rad=pitch,
        roll_rad=roll,
        rest_time_s=t - (opts.rest_hold_s if at_rest else 0.0),
        at_rest=at_rest,
        touchdown_body=touchdown,
        lowest_z_m=lowest,
        rest_penetration_m=float((pos[2] + verts @ R[2]).min()) - clear,
        energy_start_j=e0,
        energy_end_j=float(energies[steps]),
        steps=steps,
        traj=np.array(traj),
        energy_j=energies[: steps + 1].copy(),
        contact=contacts[: steps + 1].copy(),
    )


def peak_penetration_m(
    impact_speed_mps: float, gravity: float, options: Tumble3DOptions | None = None
) -> float:
    """The deepest penetration (m) of one contact struck at ``impact_speed_mps``: the
    spring-damper's first minimum, v₀/ω · exp(−ζ/√(1−ζ²) · atan(√(1−ζ²)/ζ)), ω = 1/(τζ)."""
    opts = options or Tumble3DOptions()
    e = opts.restitution if opts.restitution is not None else LandingOptions().restitution
    zeta = opts.damping_ratio(e, gravity)
    omega = 1.0 / (opts.contact_timeconst_s * zeta)
    w = math.sqrt(1.0 - zeta * zeta)
    return impact_speed_mps / omega * math.exp(-zeta / w * math.atan2(w, zeta))


def static_penetration_m(gravity: float, options: Tumble3DOptions | None = None) -> float:
    """Resting penetration (m) of a point mass on one soft contact: the solver's
    regularization R = (1−d)/d·A leaves −k r = R f, with k = 1/(d τ² ζ²) (d = dmin = dmax):
    r = g (1−d) τ² ζ². A corner of a body carries less than its weight but has a larger A; a corner of
    the locked robot rests 0.3 of this deep (see the tests)."""
    opts = options or Tumble3DOptions()
    e = opts.restitution if opts.restitution is not None else LandingOptions().restitution
    zeta = opts.damping_ratio(e, gravity)
    d = opts.impedance
    return gravity * (1.0 - d) * (opts.contact_timeconst_s * zeta) ** 2


# --- the study: the cross-check against the planar tumble and the perturbations ----------

Progress = Callable[[str], None]


def cross_check(  # noqa: PLR0917
    params: HopperParams,
    charges: Sequence[float] = STUDY_CHARGES,
    gravity: float = EARTH_GRAVITY_MPS2,
    mu_s: float = DEFAULT_MU_S,
    mu_d: float = DEFAULT_MU_D,
    options: Tumble3DOptions | None = None,
    design: DesignData | None = None,
) -> list[tuple[Lock, Rest3D]]:
    """The planar landing's lock and the 3-D tumble from it, with no perturbation, per charge."""
    out = []
    for c in charges:
        lock = lock_for_hop(params, c, gravity, mu_s, mu_d, design=design)
        out.append((lock, tumble3d(lock, None, options)))
    return out


def cross_check_table(rows: Sequence[tuple[Lock, Rest3D]]) -> str:
    """The cross-check as a markdown table."""
    lines = [
        "| charge | spin at lock rad/s | planar pose | 3-D pose | planar rest m | 3-D rest m "
        "| Δx m | planar at rest s | 3-D at rest s | first touch (planar / 3-D) | 3-D max "
        "abs y m | 3-D max abs yaw rad | deepest mm |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for lock, r in rows:
        ppose = lock.planar_pose.value if lock.planar_pose is not None else "–"
        y_max = float(np.abs(r.traj[:, 2]).max())
        # |yaw| and |roll| over the run bound by the quaternion's x and z parts (2 asin).
        q_off = float(np.abs(r.traj[:, [5, 7]]).max())
        lines.append(
            f"| {lock.charge:.1f} | {lock.state[5]:.1f} | {ppose} | {r.pose.value} | "
            f"{lock.planar_rest_x_m:.3f} | {r.x_m:.3f} | {r.x_m - lock.planar_rest_x_m:+.3f} | "
            f"{lock.planar_rest_time_s:.2f} | {r.rest_time_s:.2f} | "
            f"{lock.planar_touchdown_body} / {r.touchdown_body} | {y_max:.1e} | "
            f"{2.0 * math.asin(min(q_off, 1.0)):.1e} | {-r.lowest_z_m * 1e3:.2f} |"
        )
    return "\n".join(lines)


#: The perturbation scenarios: what each draws (magnitudes uniform, signs ±).
SCENARIOS: dict[str, str] = {
    "lateral": "lateral COM velocity 0.05-0.2 m/s (a steering misalignment of 1.5-6 deg at 2 m/s)",
    "roll": "roll rate 0.2-3 rad/s at the lock (assumed: uneven push of the two springs)",
    "tilt": "ground tilted 2-10 deg across the heading",
    "combined": "all three at once",
}
LATERAL_RANGE_MPS = (0.05, 0.2)
ROLL_RANGE_RAD_S = (0.2, 3.0)
TILT_RANGE_DEG = (2.0, 10.0)


def draw_perturbation(rng: np.random.Generator, scenario: str) -> Perturbation:
    """One perturbation of ``scenario`` (:data:`SCENARIOS`) from ``rng``: each magnitude
    uniform on its range, each sign ±1 with equal odds; unused draws are still made so that
    every scenario consumes the generator alike."""
    if scenario not in SCENARIOS:
        raise ConfigError(f"unknown scenario {scenario!r}; known: {sorted(SCENARIOS)}")
    u = rng.uniform(size=3)
    sign = np.where(rng.uniform(size=3) < 0.5, -1.0, 1.0)
    vy = sign[0] * (LATERAL_RANGE_MPS[0] + u[0] * (LATERAL_RANGE_MPS[1] - LATERAL_RANGE_MPS[0]))
    wx = sign[1] * (ROLL_RANGE_RAD_S[0] + u[1] * (ROLL_RANGE_RAD_S[1] - ROLL_RANGE_RAD_S[0]))
    tilt_deg = TILT_RANGE_DEG[0] + u[2] * (TILT_RANGE_DEG[1] - TILT_RANGE_DEG[0])
    tilt = sign[2] * math.radians(tilt_deg)
    use = {"lateral": (1, 0, 0), "roll": (0, 1, 0), "tilt": (0, 0, 1), "combined": (1, 1, 1)}
    a, b, c = use[scenario]
    return Perturbation(float(a * vy), float(b * wx), float(c * tilt))


@dataclass(frozen=True)
class Sample:
    """One perturbed tumble: its scenario, charge, perturbation, the 3-D rest and the
    unperturbed 3-D rest of the same charge (``base``)."""

    scenario: str
    charge: float
    perturbation: Perturbation
    rest: Rest3D
    base: Rest3D


class LockCache:
    """Locks by (charge, tilt): the planar landing runs once per pair."""

    def __init__(
        self,
        params: HopperParams,
        gravity: float = EARTH_GRAVITY_MPS2,
        mu_s: float = DEFAULT_MU_S,
        mu_d: float = DEFAULT_MU_D,
        design: DesignData | None = None,
    ) -> None:
        self.params, self.gravity, self.mu_s, self.mu_d = params, gravity, mu_s, mu_d
        self.design = design or load_design()
        self._locks: dict[tuple[float, float], Lock] = {}

    def get(self, charge: float, tilt_rad: float = 0.0) -> Lock:
        """The lock of the hop at ``charge`` on ground tilted ``tilt_rad``."""
        key = (float(charge), float(tilt_rad))
        if key not in self._locks:
            self._locks[key] = lock_for_hop(
                self.params, charge, self.gravity, self.mu_s, self.mu_d, tilt_rad, self.design
            )
        return self._locks[key]


def perturbation_study(  # noqa: PLR0917
    cache: LockCache,
    rng: np.random.Generator,
    n: int,
    scenarios: Sequence[str] = tuple(SCENARIOS),
    charges: Sequence[float] = STUDY_CHARGES,
    options: Tumble3DOptions | None = None,
    progress: Progress | None = None,
) -> list[Sample]:
    """``n`` tumbles per scenario, each at a charge drawn from ``charges`` with a perturbation
    from :func:`draw_perturbation`, all from ``rng`` (seeded by the caller)."""
    out: list[Sample] = []
    bases = {c: tumble3d(cache.get(c), None, options) for c in charges}
    total = n * len(scenarios)
    for scenario in scenarios:
        for _ in range(n):
            charge = float(charges[int(rng.integers(len(charges)))])
            pert = draw_perturbation(rng, scenario)
            lock = cache.get(charge, pert.ground_tilt_rad)
            out.append(Sample(scenario, charge, pert, tumble3d(lock, pert, options), bases[charge]))
            if progress is not None and (len(out) % 10 == 0 or len(out) == total):
                r = out[-1].rest
                progress(
                    f"[{len(out)}/{total}] {scenario}: charge {charge:.1f} -> {r.pose.value}, "
                    f"yaw {math.degrees(r.yaw_rad):+.1f} deg, y {r.y_m:+.3f} m"
                )
    return out


def _stats(values: Sequence[float]) -> tuple[float, float, float]:
    a = np.abs(np.asarray(values, dtype=np.float64))
    return float(np.median(a)), float(np.percentile(a, 90)), float(a.max())


def perturbation_table(samples: Sequence[Sample]) -> str:
    """The perturbation study as a markdown table: poses, yaw and lateral offset."""
    lines = [
        "| scenario | N | upright | on back | on front | on left side | on right side "
        "| pose as unperturbed | abs yaw deg median / p90 / max | abs y m median / p90 / max "
        "| x shift m median / p90 / max | not at rest |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scenario in dict.fromkeys(s.scenario for s in samples):
        ss = [s for s in samples if s.scenario == scenario]
        counts = {p: sum(1 for s in ss if s.rest.pose is p) for p in Pose3D}
        same = sum(1 for s in ss if s.rest.pose is s.base.pose)
        yaw = _stats([math.degrees(s.rest.yaw_rad) for s in ss])
        lat = _stats([s.rest.y_m for s in ss])
        dx = _stats([s.rest.x_m - s.base.x_m for s in ss])
        lines.append(
            f"| {scenario} | {len(ss)} | {counts[Pose3D.UPRIGHT]} | {counts[Pose3D.ON_BACK]} | "
            f"{counts[Pose3D.ON_FRONT]} | {counts[Pose3D.ON_LEFT_SIDE]} | "
            f"{counts[Pose3D.ON_RIGHT_SIDE]} | {same} | {yaw[0]:.1f} / {yaw[1]:.1f} / "
            f"{yaw[2]:.1f} | {lat[0]:.3f} / {lat[1]:.3f} / {lat[2]:.3f} | {dx[0]:.3f} / "
            f"{dx[1]:.3f} / {dx[2]:.3f} | {sum(1 for s in ss if not s.rest.at_rest)} |"
        )
    return "\n".join(lines)


def by_charge_table(samples: Sequence[Sample]) -> str:
    """On a side, by charge and scenario (count / N)."""
    charges = sorted({s.charge for s in samples})
    scenarios = list(dict.fromkeys(s.scenario for s in samples))
    lines = [
        "| scenario | " + " | ".join(f"charge {c:.1f}" for c in charges) + " |",
        "|---|" + "---|" * len(charges),
    ]
    side = (Pose3D.ON_LEFT_SIDE, Pose3D.ON_RIGHT_SIDE)
    for sc in scenarios:
        cells = []
        for c in charges:
            ss = [s for s in samples if s.scenario == sc and s.charge == c]
            cells.append(f"{sum(1 for s in ss if s.rest.pose in side)} / {len(ss)}")
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def width_study(  # noqa: PLR0917
    cache: LockCache,
    samples: Sequence[Sample],
    widths: Sequence[float],
    options: Tumble3DOptions | None = None,
    progress: Progress | None = None,
    charges: Sequence[float] = STUDY_CHARGES,
) -> list[tuple[float, list[Sample], list[tuple[Lock, Rest3D]]]]:
    """The same perturbed samples (and the unperturbed charges) again at each width."""
    opts = options or Tumble3DOptions()
    out = []
    for w in widths:
        o = replace(opts, width_m=w)
        plain = [(cache.get(c), tumble3d(cache.get(c), None, o)) for c in charges]
        bases = {lock.charge: r for lock, r in plain}
        again = [
            replace(
                s,
                rest=tumble3d(
                    cache.get(s.charge, s.perturbation.ground_tilt_rad), s.perturbation, o
                ),
                base=bases[s.charge],
            )
            for s in samples
        ]
        out.append((w, again, plain))
        if progress is not None:
            progress(f"width {w * 1e3:.0f} mm: {len(again)} tumbles")
    return out


def width_table(results: Sequence[tuple[float, list[Sample], list[tuple[Lock, Rest3D]]]]) -> str:
    """How much the answer depends on the assumed width."""
    lines = [
        "| width m | roll inertia at charge 1.0 kg·m² | unperturbed: max abs Δx to planar m "
        "| unperturbed: poses as planar | perturbed N | on a side | pose as unperturbed "
        "| abs yaw deg p90 | abs y m p90 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for w, ss, plain in results:
        side = sum(1 for s in ss if s.rest.pose in (Pose3D.ON_LEFT_SIDE, Pose3D.ON_RIGHT_SIDE))
        same = sum(1 for s in ss if s.rest.pose is s.base.pose)
        agree = sum(1 for lock, r in plain if r.pose.planar is lock.planar_pose)
        dx = max(abs(r.x_m - lock.planar_rest_x_m) for lock, r in plain)
        full = [lock for lock, _ in plain if math.isclose(lock.charge, 1.0)]
        i_roll = f"{inertia_tensor(full[0], w)[0, 0]:.5f}" if full else "–"
        yaw = _stats([math.degrees(s.rest.yaw_rad) for s in ss])
        lat = _stats([s.rest.y_m for s in ss])
        lines.append(
            f"| {w:.3f} | {i_roll} | {dx:.3f} | {agree} / {len(plain)} | {len(ss)} | {side} | "
            f"{same} | {yaw[1]:.1f} | {lat[1]:.3f} |"
        )
    return "\n".join(lines)


def inertia_table(rows: Sequence[tuple[Lock, Rest3D]], width_m: float) -> str:
    """The locked body's inertia per charge: the linkage's pitch, roll and yaw with the width."""
    lines = [
        "| charge | mass kg | pitch I_yy (linkage) kg·m² | roll I_xx kg·m² | yaw I_zz kg·m² "
        "| I_xz kg·m² |",
        "|---|---|---|---|---|---|",
    ]
    for lock, _ in rows:
        t = inertia_tensor(lock, width_m)
        lines.append(
            f"| {lock.charge:.1f} | {lock.body.mass_kg:.4f} | {t[1, 1]:.5f} | {t[0, 0]:.5f} | "
            f"{t[2, 2]:.5f} | {t[0, 2]:+.5f} |"
        )
    return "\n".join(lines)


# --- figures and the command line ----------------------------------------------------------

_POSE_STYLE = {
    Pose3D.UPRIGHT: ("s", "C2"),
    Pose3D.ON_BACK: ("^", "C0"),
    Pose3D.ON_FRONT: ("o", "C1"),
    Pose3D.ON_LEFT_SIDE: ("<", "C3"),
    Pose3D.ON_RIGHT_SIDE: (">", "C4"),
}


def write_figures(
    rows: Sequence[tuple[Lock, Rest3D]],
    samples: Sequence[Sample],
    widths: Sequence[tuple[float, list[Sample], list[tuple[Lock, Rest3D]]]],
    out: Path,
) -> list[Path]:
    """cross_check.png, perturbations.png, yaw_lateral.png, width.png in ``out``."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)

    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    charges = [lock.charge for lock, _ in rows]
    ax[0].plot(charges, [lock.planar_rest_x_m for lock, _ in rows], "k--", lw=0.8)
    ax[0].plot(charges, [r.x_m for _, r in rows], "-", color="C0", lw=0.8)
    for lock, r in rows:
        ax[0].plot(lock.charge, lock.planar_rest_x_m, "o", mfc="none", mec="k", ms=9)
        mark, col = _POSE_STYLE[r.pose]
        ax[0].plot(lock.charge, r.x_m, mark, color=col)
        ax[0].annotate(
            f"{r.pose.value}\n{r.x_m - lock.planar_rest_x_m:+.3f}",
            (lock.charge, r.x_m),
            textcoords="offset points",
            xytext=(0, 8),
            ha="center",
            fontsize=7,
        )
    ax[0].set_xlabel("charge")
    ax[0].set_ylabel("COM at rest, m from the release")
    ax[0].set_title("rest: planar (open circles, dashed) and 3-D (markers: pose, Δx)")
    ax[0].grid(alpha=0.3)
    for k, (lock, r) in enumerate(rows):
        shade = plt.get_cmap("viridis")(k / max(len(rows) - 1, 1))
        pt = lock.planar_traj
        ax[1].plot(pt[:, 1] - lock.release_com_x_m, pt[:, 2], "--", color=shade, lw=0.8)
        ax[1].plot(
            r.traj[:, 1] - lock.release_com_x_m,
            r.traj[:, 3],
            "-",
            color=shade,
            lw=1.0,
            label=f"{lock.charge:.1f}",
        )
    ax[1].set_xlabel("COM x from the release, m")
    ax[1].set_ylabel("COM z, m")
    ax[1].set_title("COM from the lock to rest: planar dashed, 3-D solid")
    ax[1].legend(title="charge", fontsize=7)
    ax[1].grid(alpha=0.3)
    save(fig, "cross_check.png")

    scenarios = list(dict.fromkeys(s.scenario for s in samples))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.2 * len(scenarios), 4.2), sharey=True)
    for a, sc in zip(np.atleast_1d(axes), scenarios, strict=True):
        for pose, (mark, col) in _POSE_STYLE.items():
            ss = [s for s in samples if s.scenario == sc and s.rest.pose is pose]
            if ss:
                a.plot(
                    [s.rest.x_m for s in ss],
                    [s.rest.y_m for s in ss],
                    mark,
                    color=col,
                    ls="none",
                    label=f"{pose.value} ({len(ss)})",
                )
        a.plot([r.x_m for _, r in rows], [0.0] * len(rows), "k+", ms=10, label="unperturbed")
        a.axhline(0.0, color="k", lw=0.4)
        a.set_title(sc)
        a.set_xlabel("rest x along the heading, m")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    np.atleast_1d(axes)[0].set_ylabel("rest y lateral (+ left), m")
    save(fig, "perturbations.png")

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    bins = np.linspace(-180.0, 180.0, 37)
    for sc in scenarios:
        ss = [s for s in samples if s.scenario == sc]
        ax[0].hist([math.degrees(s.rest.yaw_rad) for s in ss], bins=bins, histtype="step", label=sc)
        tilted = [s for s in ss if s.perturbation.ground_tilt_rad != 0.0]
        if tilted:
            ax[1].plot(
                [math.degrees(abs(s.perturbation.ground_tilt_rad)) for s in tilted],
                [-s.rest.y_m * math.copysign(1.0, s.perturbation.ground_tilt_rad) for s in tilted],
                ".",
                label=sc,
            )
    ax[0].set_xlabel("yaw at rest, deg")
    ax[0].set_ylabel("tumbles")
    ax[0].legend(fontsize=7)
    ax[0].grid(alpha=0.3)
    ax[1].set_xlabel("ground tilt across the heading, deg")
    ax[1].set_ylabel("rest offset downhill, m")
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)
    save(fig, "yaw_lateral.png")

    fig, ax = plt.subplots(figsize=(6, 4))
    ws = [w * 1e3 for w, _, _ in widths]
    side = [
        sum(1 for s in ss if s.rest.pose in (Pose3D.ON_LEFT_SIDE, Pose3D.ON_RIGHT_SIDE)) / len(ss)
        for _, ss, _ in widths
    ]
    same = [sum(1 for s in ss if s.rest.pose is s.base.pose) / len(ss) for _, ss, _ in widths]
    ax.plot(ws, side, "o-", label="on a side")
    ax.plot(ws, same, "s-", label="pose as unperturbed")
    ax.axvline(LATERAL_WIDTH.value * 1e3, color="k", lw=0.6, ls=":", label="assumed width")
    ax.set_xlabel("lateral width, mm")
    ax.set_ylabel("share of the combined scenario's tumbles")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "width.png")
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: the cross-check, the perturbation study and the width table; prints markdown,
    writes the PNGs."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("docs/figures/landing3d"))
    ap.add_argument("--samples", type=int, default=48, help="tumbles per scenario")
    ap.add_argument("--seed", type=int, default=25)
    ap.add_argument(
        "--widths", type=float, nargs="+", default=[0.04, 0.06, 0.08, 0.12, 0.16], help="m"
    )
    args = ap.parse_args(argv)

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    params = load_params()
    opts = Tumble3DOptions()
    progress(f"cross-check at charges {', '.join(f'{c:.1f}' for c in STUDY_CHARGES)}")
    cache = LockCache(params)
    rows = [(cache.get(c), tumble3d(cache.get(c), None, opts)) for c in STUDY_CHARGES]
    print(
        f"## Cross-check (width {opts.width_m:.3f} m, Earth, μs {DEFAULT_MU_S}, μd {DEFAULT_MU_D})"
    )
    print(cross_check_table(rows))
    print()
    print(inertia_table(rows, opts.width_m))
    print()
    fine = replace(opts, step_s=1e-4)
    progress(f"the cross-check again at a {fine.step_s * 1e3:.2f} ms step")
    print(f"## Cross-check at a {fine.step_s * 1e3:.2f} ms step (damping ratio set for it)")
    print(cross_check_table([(lock, tumble3d(lock, None, fine)) for lock, _ in rows]))
    print()
    rng = np.random.default_rng(args.seed)
    samples = perturbation_study(cache, rng, args.samples, options=opts, progress=progress)
    print(f"## Perturbations ({args.samples} per scenario, seed {args.seed})")
    for name, text in SCENARIOS.items():
        print(f"- {name}: {text}")
    print()
    print(perturbation_table(samples))
    print()
    print(by_charge_table(samples))
    print()
    combined = [s for s in samples if s.scenario == "combined"]
    widths = width_study(cache, combined, args.widths, opts, progress)
    print("## Width (the combined scenario's samples again)")
    print(width_table(widths))
    print()
    for path in write_figures(rows, samples, widths, args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
