"""Design checks: could one build the robot a parameter file describes?

:func:`design_check` sizes the springs, gears and power screw for the loads the model predicts
and compares them with cited limits; it also checks that each body's centre of mass and inertia
can come from mass inside that body. Every limit lives here once, with its source:

- **Springs** (helical extension, music wire ASTM A228): J. E. Shigley, *Mechanical
  Engineering Design* (Budynas & Nisbett, 9th ed., 2011), §10-11: Table 10-4 (Sut = A/d^m,
  A = 2211 MPa·mm^m, m = 0.145), Table 10-5 (G = 81.0 GPa, E = 196.5 GPa), Table 10-7 (static
  extension springs: body torsion ≤ 45 % Sut, hook bending ≤ 75 % Sut), eq. (10-34)/(10-35)
  (hook bending), eq. (10-39) (free length 2(D − d) + (Nb + 1) d, Na = Nb + G/E), eq. (10-40)
  (preferred initial-tension stress 231/e^(0.105 C) ± 6.9 (4 − (C − 3)/6.5) MPa), §10-2
  (spring index 4 ≤ C ≤ 12). Spring makers' catalogues (e.g. Lee Spring's) rate the maximum
  extended length of stock springs from the same body and hook stress.
- **Gears** (spur, 20° full depth): Shigley §14-1 Lewis bending σ = Kv Wt / (b m Y) with the
  Lewis form factor of Table 14-2 and the cut/milled-profile velocity factor
  Kv = (6.1 + V)/6.1 (eq. 14-4b); the smallest pinion without interference, eq. (13-11);
  face width at most 16 modules (§14-1: 3 to 5 circular pitches). Allowable bending stress:
  steel, through-hardened grade 1 at 300 HB, St = 0.533 HB + 88.3 MPa = 248 MPa (Shigley
  Fig. 14-2, AGMA 2001-D04); aluminium 7075-T6 (the paper's "aircraft aluminium"), fatigue
  strength 159 MPa at 5e8 cycles (ASM Aerospace Specification Metals / MatWeb data sheet).
- **Servo** (motor 5''' turning the power screw): the CDS5500's stall torque and no-load speed,
  :data:`hopper_core.robot.STALL_TORQUE_NM` / ``NO_LOAD_SPEED_RAD_S`` (datasheet, 7.4 V);
  screw torque T = F·lead/(2π η) (Shigley eq. 8-1 with the efficiency folded in), speed on a
  linear torque-speed line.
- **Mass**: the prototype weighs 1.3 kg (paper §5).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics.hop import simulate_takeoff
from hopper_core.dynamics.model import HopperDynamics
from hopper_core.dynamics.newmark import IntegratorOptions, Trajectory
from hopper_core.errors import DynamicsError
from hopper_core.mechanism.linkage import (
    ROW_A,
    ROW_C,
    ROW_D,
    ROW_G,
    Linkage,
    locked_pose,
)
from hopper_core.params import HopperParams
from hopper_core.params.design import DesignData
from hopper_core.robot import NO_LOAD_SPEED_RAD_S as NO_LOAD_SPEED
from hopper_core.robot import STALL_TORQUE_NM as STALL_TORQUE

__all__ = [
    "GEAR_ALLOWABLE_PA",
    "LEWIS_Y",
    "PROTOTYPE_MASS_KG",
    "Check",
    "DesignReport",
    "GearLoads",
    "design_check",
    "gear_loads",
    "spring_design",
]

FloatArray = npt.NDArray[np.float64]

SHIGLEY = "Shigley, Mechanical Engineering Design, 9th ed."
#: Music wire A228: Sut = A / d^m (d in mm, Sut in MPa), Shigley Table 10-4.
MUSIC_WIRE_A_MPA, MUSIC_WIRE_M = 2211.0, 0.145
#: Music wire moduli (Pa), Shigley Table 10-5; density (kg/m³).
MUSIC_WIRE_G_PA, MUSIC_WIRE_E_PA, STEEL_DENSITY = 81.0e9, 196.5e9, 7850.0
#: Static extension springs, fractions of Sut (Shigley Table 10-7).
BODY_TORSION_FRACTION, HOOK_BENDING_FRACTION = 0.45, 0.75
#: Spring index range (Shigley §10-2).
SPRING_INDEX_RANGE = (4.0, 12.0)
#: Allowable bending stress (Pa) by gear material (module docstring for the sources).
GEAR_ALLOWABLE_PA = {"steel": (0.533 * 300.0 + 88.3) * 1e6, "aluminium": 159e6}
#: Lewis form factor Y, 20° full depth (Shigley Table 14-2): teeth → Y.
LEWIS_Y = (
    (12, 0.245),
    (13, 0.261),
    (14, 0.277),
    (15, 0.290),
    (16, 0.296),
    (17, 0.303),
    (18, 0.309),
    (19, 0.314),
    (20, 0.322),
    (21, 0.328),
    (22, 0.331),
    (24, 0.337),
    (26, 0.346),
    (28, 0.353),
    (30, 0.359),
    (34, 0.371),
    (38, 0.384),
    (43, 0.397),
    (50, 0.409),
    (60, 0.422),
    (75, 0.435),
    (100, 0.447),
    (150, 0.460),
    (300, 0.472),
    (400, 0.480),
)
#: ISO 54 first-choice modules (m).
STANDARD_MODULES_M = (
    0.1e-3,
    0.2e-3,
    0.3e-3,
    0.4e-3,
    0.5e-3,
    0.6e-3,
    0.8e-3,
    1.0e-3,
    1.25e-3,
    1.5e-3,
    2.0e-3,
    2.5e-3,
    3.0e-3,
)
FACE_WIDTH_MODULES = 16.0  # b ≤ 16 m (Shigley §14-1)
#: The prototype's mass and the tolerance we hold it to (paper §5: "weighs 1.3 kg").
PROTOTYPE_MASS_KG, MASS_TOLERANCE = 1.3, 0.005


@dataclass(frozen=True)
class Check:
    """One pass/fail check: ``value`` against ``limit`` (``kind`` ``max`` or ``min``)."""

    name: str
    value: float
    limit: float
    unit: str
    kind: str
    source: str

    @property
    def passed(self) -> bool:
        """True when the value is within its limit."""
        ok = self.value <= self.limit if self.kind == "max" else self.value >= self.limit
        return bool(ok) and math.isfinite(self.value)

    @property
    def violation(self) -> float:
        """How far outside its limit, relative to the limit (0 when it passes)."""
        if not math.isfinite(self.value):
            return 1e3
        scale = max(abs(self.limit), 1e-12)
        excess = self.value - self.limit if self.kind == "max" else self.limit - self.value
        return max(excess, 0.0) / scale


@dataclass
class DesignReport:
    """The checks and the sizing figures (informational, SI units) of one parameter file."""

    checks: list[Check] = field(default_factory=list)
    figures: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Every check passes."""
        return all(c.passed for c in self.checks)

    @property
    def violation(self) -> float:
        """Sum of the relative violations (0 for a buildable design)."""
        return float(sum(c.violation for c in self.checks))

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` object."""
        return {
            "passed": self.passed,
            "checks": [
                {
                    "name": c.name,
                    "value": c.value,
                    "limit": c.limit,
                    "unit": c.unit,
                    "kind": c.kind,
                    "passed": c.passed,
                    "source": c.source,
                }
                for c in self.checks
            ],
            "figures": dict(self.figures),
        }


# --- springs --------------------------------------------------------------------------------
def spring_design(
    k_npm: float, model_l0_m: float, wire_d_m: float, coil_mean_d_m: float
) -> dict[str, float]:
    """Coils, free length, initial tension and mass of one extension spring of rate ``k_npm``.

    The model's force k·(L − l0) is a real spring's Fi + k·(L − Lf) above its free length Lf:
    the model's l0 is Lf − Fi/k, so the initial tension that the spring must be wound with is
    Fi = k (Lf − l0).
    """
    d, D = wire_d_m, coil_mean_d_m
    na = MUSIC_WIRE_G_PA * d**4 / (8.0 * D**3 * k_npm)
    nb = max(na - MUSIC_WIRE_G_PA / MUSIC_WIRE_E_PA, 0.0)
    free = 2.0 * (D - d) + (nb + 1.0) * d
    fi = k_npm * (free - model_l0_m)
    c = D / d
    tau_i = 8.0 * fi * D / (math.pi * d**3)
    tau_pref = 231.0 / math.exp(0.105 * c)
    band = 6.9 * (4.0 - (c - 3.0) / 6.5)
    wire_len = math.pi * D * (nb + 2.0)  # body plus two machine hooks
    return {
        "active_coils": na,
        "body_coils": nb,
        "free_length_m": free,
        "initial_tension_n": fi,
        "initial_tension_stress_pa": tau_i,
        "initial_tension_stress_max_pa": (tau_pref + band) * 1e6,
        "initial_tension_stress_min_pa": (tau_pref - band) * 1e6,
        "index": c,
        "mass_kg": STEEL_DENSITY * wire_len * math.pi * d * d / 4.0,
    }


def _sut_pa(wire_d_m: float) -> float:
    return float(MUSIC_WIRE_A_MPA / (wire_d_m * 1e3) ** MUSIC_WIRE_M * 1e6)


def _spring_checks(
    params: HopperParams,
    design: DesignData,
    length_max_m: float,
    length_min_stance_m: float,
    report: DesignReport,
) -> None:
    k, l0 = params.k_npm, params.l0_m
    d, D = design.wire_d_m, design.coil_mean_d_m
    s = spring_design(k, l0, d, D)
    c = s["index"]
    f_max = k * max(length_max_m - l0, 0.0)
    sut = _sut_pa(d)
    kb = (4.0 * c + 2.0) / (4.0 * c - 3.0)
    tau_body = kb * 8.0 * f_max * D / (math.pi * d**3)
    ka = (4.0 * c * c - c - 1.0) / (4.0 * c * (c - 1.0))
    sigma_hook = f_max * (ka * 16.0 * D / (math.pi * d**3) + 4.0 / (math.pi * d * d))
    free = s["free_length_m"]
    fi = s["initial_tension_n"]
    e_spring = fi * (length_max_m - free) + 0.5 * k * (length_max_m - free) ** 2
    e_left = 0.5 * k * max(length_min_stance_m - l0, 0.0) ** 2
    report.figures |= {
        "spring_free_length_m": free,
        "spring_max_length_m": length_max_m,
        "spring_max_over_free": length_max_m / free,
        "spring_min_stance_length_m": length_min_stance_m,
        "spring_max_force_n": f_max,
        "spring_energy_j": e_spring,
        "spring_energy_left_at_liftoff_j": e_left,
        "spring_active_coils": s["active_coils"],
        "spring_initial_tension_n": fi,
        "spring_index": c,
        "spring_mass_kg": s["mass_kg"],
        "spring_wire_sut_pa": sut,
    }
    src = f"{SHIGLEY} §10-11"
    report.checks += [
        Check("spring index D/d, low", c, SPRING_INDEX_RANGE[0], "1", "min", f"{SHIGLEY} §10-2"),
        Check("spring index D/d, high", c, SPRING_INDEX_RANGE[1], "1", "max", f"{SHIGLEY} §10-2"),
        Check(
            "spring body torsion stress at full charge",
            tau_body,
            BODY_TORSION_FRACTION * sut,
            "Pa",
            "max",
            f"{src}, Table 10-7 (45 % Sut), Table 10-4 (Sut)",
        ),
        Check(
            "spring hook bending stress at full charge",
            sigma_hook,
            HOOK_BENDING_FRACTION * sut,
            "Pa",
            "max",
            f"{src}, eq. (10-34), Table 10-7 (75 % Sut)",
        ),
        Check(
            "spring initial tension (>= 0: model l0 below the free length)",
            fi,
            0.0,
            "N",
            "min",
            f"{src}, eq. (10-39) free length; F = Fi + k (L - Lf)",
        ),
        Check(
            "spring initial-tension stress within the windable range",
            s["initial_tension_stress_pa"],
            s["initial_tension_stress_max_pa"],
            "Pa",
            "max",
            f"{src}, eq. (10-40)",
        ),
        Check(
            "spring stays above its free length in the stance (model exact)",
            length_min_stance_m,
            free,
            "m",
            "min",
            "below Lf the coils close and the real force is 0, not k (L - l0)",
        ),
    ]


# --- gears ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GearLoads:
    """Peak mesh torques (N·m, on bars 2 and 3) and relative speeds (rad/s) over the stance."""

    torque_2_nm: float
    torque_3_nm: float
    speed_2_rad_s: float
    speed_3_rad_s: float
    spring_length_min_m: float


def gear_loads(dyn: HopperDynamics, traj: Trajectory) -> GearLoads:
    """Mesh torques from the gear multipliers ρ1, ρ2 along a simulated stance (``dyn`` and
    ``traj`` of :func:`~hopper_core.dynamics.hop.simulate_takeoff`)."""
    t2 = t3 = w2 = w3 = 0.0
    lmin = math.inf
    link = dyn.linkage
    for rec in traj.steps:
        if rec.mode.airborne:
            continue
        rho = dyn.internal_multipliers(rec.q, rec.v, rec.mode)
        t2 = max(t2, abs(float(rho[2])))
        t3 = max(t3, abs(float(rho[3])))
        w2 = max(w2, abs(float(rec.v[1] - rec.v[0])))
        w3 = max(w3, abs(float(rec.v[2] - rec.v[3])))
        lmin = min(lmin, link.spring_length(rec.q))
    return GearLoads(t2, t3, w2, w3, lmin)


def _lewis_y(teeth: float) -> float:
    table = LEWIS_Y
    if teeth <= table[0][0]:
        return table[0][1]
    for (n0, y0), (n1, y1) in itertools.pairwise(table):
        if teeth <= n1:
            return y0 + (y1 - y0) * (teeth - n0) / (n1 - n0)
    return table[-1][1]


def min_pinion_teeth(ratio: float, pressure_angle_rad: float) -> int:
    """Fewest pinion teeth that mesh a gear ``ratio`` times larger without interference."""
    m = max(ratio, 1.0)
    s2 = math.sin(pressure_angle_rad) ** 2
    n = 2.0 / ((1.0 + 2.0 * m) * s2) * (m + math.sqrt(m * m + (1.0 + 2.0 * m) * s2))
    return math.ceil(n - 1e-9)


def _gear_pair(  # noqa: PLR0917
    name: str,
    centre_m: float,
    ratio: float,
    torque_nm: float,
    rel_speed: float,
    design: DesignData,
    report: DesignReport,
) -> None:
    # ratio = r_driven / r_bar (see internal_multipliers): r_bar = a / (1 + ratio).
    r_bar = centre_m / (1.0 + ratio)
    r_other = centre_m - r_bar
    r_pinion = min(r_bar, r_other)
    big = max(r_bar, r_other) / r_pinion
    z_min = min_pinion_teeth(big, design.pressure_angle_rad)
    fits = [m for m in STANDARD_MODULES_M if 2.0 * r_pinion / m >= z_min]
    module = max(fits) if fits else STANDARD_MODULES_M[0]
    teeth = 2.0 * r_pinion / module
    force = torque_nm / r_bar
    v_pitch = rel_speed * r_bar
    kv = (6.1 + v_pitch) / 6.1
    allow = GEAR_ALLOWABLE_PA[design.gear_material]
    width = kv * force / (module * _lewis_y(teeth) * allow)
    room = min(design.face_width_max_m, FACE_WIDTH_MODULES * module)
    report.figures |= {
        f"gear_{name}_pitch_radii_m": r_bar,
        f"gear_{name}_pitch_radius_other_m": r_other,
        f"gear_{name}_tooth_force_n": force,
        f"gear_{name}_module_m": module,
        f"gear_{name}_pinion_teeth": teeth,
        f"gear_{name}_face_width_needed_m": width,
    }
    report.checks.append(
        Check(
            f"gear {name}: face width needed (Lewis, {design.gear_material}, module "
            f"{module * 1e3:.2f} mm, {teeth:.0f} teeth)",
            width,
            room,
            "m",
            "max",
            f"{SHIGLEY} §14-1 Lewis, Table 14-2, eq. (14-4b), eq. (13-11); b <= min(16 m, "
            "room); allowable stress: Fig. 14-2 (steel) / ASM 7075-T6 (aluminium)",
        )
    )


# --- screw and servo ------------------------------------------------------------------------
def _screw(params: HopperParams, design: DesignData, gravity: float, report: DesignReport) -> None:
    n = 21
    charges = np.linspace(0.0, 1.0, n)
    energy = np.empty(n)
    lengths = np.array([params.l5_for_charge(float(c)) for c in charges])
    for i, l5 in enumerate(lengths):
        q = locked_pose(params, float(l5))
        link = Linkage(params, float(l5))
        energy[i] = link.spring_energy(q) + gravity * link.total_mass * float(link.com(q)[1])
    force = np.gradient(energy, lengths)  # axial load on the nut (N)
    torque = force * design.screw_lead_m / (2.0 * math.pi * design.screw_efficiency)
    t_max = float(np.max(torque))
    omega = NO_LOAD_SPEED * np.clip(1.0 - torque / STALL_TORQUE, 0.0, None)
    speed = omega * design.screw_lead_m / (2.0 * math.pi)
    with np.errstate(divide="ignore"):
        inv = np.where(speed > 0.0, 1.0 / np.maximum(speed, 1e-300), math.inf)
    seg = 0.5 * (inv[1:] + inv[:-1]) * np.diff(lengths)
    charge_time = float(np.sum(seg)) if np.all(np.isfinite(seg)) else math.inf
    report.figures |= {
        "screw_axial_force_max_n": float(np.max(force)),
        "screw_torque_max_nm": t_max,
        "screw_speed_at_max_torque_mps": float(speed[int(np.argmax(torque))]),
        "charge_time_s": charge_time,
        "servo_stall_torque_nm": STALL_TORQUE,
        "servo_no_load_speed_rad_s": NO_LOAD_SPEED,
    }
    report.checks.append(
        Check(
            "screw torque to charge vs the CDS5500's stall torque",
            t_max,
            STALL_TORQUE,
            "N*m",
            "max",
            "CDS5500 datasheet (hopper_core.robot.STALL_TORQUE_NM); T = F lead/(2 pi eta)",
        )
    )


# --- bodies ---------------------------------------------------------------------------------
def _body_checks(params: HopperParams, design: DesignData, report: DesignReport) -> None:
    p = params
    w = design.bar_width_m
    # (name, COM along the body, COM across it, extent along [lo, hi], across [lo, hi], m, I)
    foot_along = p.h1_m * math.cos(p.theta1_rad)
    foot_up = p.h1_m * math.sin(p.theta1_rad)
    bodies = [
        (
            "foot",
            foot_along,
            foot_up,
            (0.0, p.foot_sole_length_m),
            (0.0, design.foot_height_m),
            p.m1_kg,
            p.I1_kgm2,
        ),
    ]
    for name, h, th, length, m, inertia in (
        ("shank", p.h2_m, p.theta2_rad, p.l2_m, p.m2_kg, p.I2_kgm2),
        ("thigh", p.h3_m, p.theta3_rad, p.l3_m, p.m3_kg, p.I3_kgm2),
        ("bar5 at charge 0", p.h5_m, p.theta5_rad, p.l5_min_m, p.m5_kg, p.I5_kgm2),
        ("bar6", p.h6_m, p.theta6_rad, p.l6_m + p.l6pp_m, p.m6_kg, p.I6_kgm2),
    ):
        bodies.append(
            (
                name,
                h * math.cos(th),
                h * math.sin(th),
                (0.0, length),
                (-w / 2, w / 2),
                m,
                inertia,
            )
        )
    bodies.append(
        (
            "trunk",
            p.h4_m * math.cos(p.theta4_rad),
            p.h4_m * math.sin(p.theta4_rad),
            (0.0, p.L4_m),
            (-design.trunk_height_m / 2, design.trunk_height_m / 2),
            p.m4_kg,
            p.I4_kgm2,
        )
    )
    for name, along, across, (a0, a1), (c0, c1), m, inertia in bodies:
        outside = max(a0 - along, along - a1, c0 - across, across - c1, 0.0)
        report.checks.append(
            Check(
                f"{name}: COM inside the body (distance outside)",
                outside,
                0.0,
                "m",
                "max",
                "mass can only sit where the body is (envelope in the design section)",
            )
        )
        reach2 = max((x - along) ** 2 + (y - across) ** 2 for x in (a0, a1) for y in (c0, c1))
        report.checks.append(
            Check(
                f"{name}: inertia about the COM realizable (I <= m r_max^2)",
                inertia,
                m * reach2,
                "kg*m^2",
                "max",
                "no mass inside the envelope lies farther than its farthest corner",
            )
        )
    report.checks.append(
        Check(
            "total mass, low",
            p.total_mass_kg,
            PROTOTYPE_MASS_KG * (1 - MASS_TOLERANCE),
            "kg",
            "min",
            "paper §5: the prototype weighs 1.3 kg",
        )
    )
    report.checks.append(
        Check(
            "total mass, high",
            p.total_mass_kg,
            PROTOTYPE_MASS_KG * (1 + MASS_TOLERANCE),
            "kg",
            "max",
            "paper §5: the prototype weighs 1.3 kg",
        )
    )


#: Joints that ride on the moving bars (not on the foot): they must clear the ground.
_CLEARANCE_POINTS = ("B", "C", "D", "E", "P", "tip")


def _layout_checks(
    params: HopperParams,
    design: DesignData,
    pts: dict[str, FloatArray],
    report: DesignReport,
) -> None:
    """The foot's joints A and G on the foot; the other joints clear the ground in the crouch."""
    p = params
    for name in ("A", "G"):
        x, z = (float(v) for v in pts[name] - pts["H"])
        outside = max(-x, x - p.foot_sole_length_m, -z, z - design.foot_height_m, 0.0)
        report.checks.append(
            Check(
                f"foot joint {name}: on the foot (distance outside)",
                outside,
                0.0,
                "m",
                "max",
                "a joint of the foot is a bearing in the foot body (envelope in the design "
                "section)",
            )
        )
    lowest = min(float(pts[n][1]) for n in _CLEARANCE_POINTS)
    report.figures["crouch_lowest_joint_height_m"] = lowest
    report.checks.append(
        Check(
            "crouch: joints of bars 2-6 clear the ground by half a bar width",
            lowest,
            design.bar_width_m / 2.0,
            "m",
            "min",
            "a bar of the envelope's width around each joint stays above the ground (z = 0)",
        )
    )


def design_check(
    params: HopperParams,
    design: DesignData,
    gravity: float = EARTH_GRAVITY_MPS2,
    options: IntegratorOptions | None = None,
) -> DesignReport:
    """Every design check of a parameter file, for the paper's hop (full charge, μs 1.1/0.7)."""
    report = DesignReport()
    try:
        q_full = locked_pose(params, params.l5_max_m)
    except DynamicsError as e:  # a failed check, not an exception: the file is what is wrong
        report.checks.append(
            Check(
                f"the mechanism assembles at full charge ({e})", math.inf, 0.0, "1", "max", "model"
            )
        )
        return report
    link = Linkage(params, params.l5_max_m)
    pts = link.points(q_full)
    try:
        dyn, _, traj = simulate_takeoff(params, 1.0, gravity, DEFAULT_MU_S, DEFAULT_MU_D, options)
        loads = gear_loads(dyn, traj)
    except DynamicsError as e:
        report.checks.append(Check(f"the hop simulates ({e})", math.inf, 0.0, "1", "max", "model"))
        return report
    _spring_checks(params, design, link.spring_length(q_full), loads.spring_length_min_m, report)
    a_26 = float(np.hypot(*(link.point_xy(q_full, ROW_A) - link.point_xy(q_full, ROW_G))))
    a_35 = float(np.hypot(*(link.point_xy(q_full, ROW_C) - link.point_xy(q_full, ROW_D))))
    _gear_pair("2-6", a_26, params.i1, loads.torque_2_nm, loads.speed_2_rad_s, design, report)
    _gear_pair("3-5", a_35, params.i2, loads.torque_3_nm, loads.speed_3_rad_s, design, report)
    _screw(params, design, gravity, report)
    _body_checks(params, design, report)
    _layout_checks(params, design, pts, report)
    report.figures |= {
        "gear_2_6_torque_nm": loads.torque_2_nm,
        "gear_3_5_torque_nm": loads.torque_3_nm,
        "trunk_com_height_m": float(pts["com4"][1]),
        "hip_height_m": float(pts["C"][1]),
        "robot_com_height_m": float(link.com(q_full)[1]),
        "total_mass_kg": params.total_mass_kg,
        "knee_to_p_m": float(np.hypot(*(pts["B"] - pts["P"]))),
    }
    return report
