"""Self-righting as mechanics: the righting servo rolls the locked robot back onto its sole.

The robot lies on a face of its outline's hull (:mod:`hopper_core.dynamics.landing`). The
righting servo (role ``righting`` in ``robot/servos.yaml``, a CDS5500) drives the righting
arm through a reduction; the arm turns the robot about the ground vertex V on the side it
rolls toward. Quasi-static (the servo is slow against the fall it ends in), the moment
balance about V gives the servo torque at each angle α of the roll:

    τ(α) = m g |x_COM(α) − x_V| / (n η),

n the arm's reduction and η its efficiency (the arm is idealised as a torque about V: where
its tip meets the ground is not modelled). τ falls to 0 as the COM comes over V; past that
point gravity finishes the roll, and the fall onto the next face is stepped by
:func:`~hopper_core.dynamics.contact_model.tumble` (it may bounce, or go on over further
faces). Rolls repeat until the robot rests on its sole. It fails when the torque needed
exceeds the servo's limit (stall torque :data:`~hopper_core.robot.STALL_TORQUE_NM` × the
table's ``max_torque``), or when the arm's sweep (n × the roll angle, summed over the rolls)
exceeds the servo's joint range. Both roll directions are tried; the cheaper success wins.
About its fixed pivot a roll asks the most torque at its start (the COM swings toward over V,
its lever shrinks), so a servo that cannot give it stalls the arm where that roll begins: the
result's ``roll_demand`` (each roll's sweep at its start and the torque it asks) says where,
for this servo and for a weaker one (:meth:`~hopper_core.dynamics.RightingResult.stall_sweep_rad`;
the simulated world stops its righting arm there).

Time: the push along the CDS5500's linear torque–speed line (no-load
:data:`~hopper_core.robot.NO_LOAD_SPEED_RAD_S` at 0 torque, 0 at stall, capped by the table's
``max_speed``), then each fall. Energy drawn: the supply voltage times a current that rises
with the torque from an idle share to the full-duty current (the simulated world's servo power
model, ``WorldParams.servo_current_a``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hopper_core.dynamics.contact_model import RigidOutline, tumble
from hopper_core.dynamics.result import RightingResult
from hopper_core.robot import (
    NO_LOAD_SPEED_RAD_S,
    NOMINAL_VOLTAGE_V,
    STALL_TORQUE_NM,
    ServoRole,
    load_servo_table,
)

__all__ = [
    "MAX_ROLLS",
    "ROLL_STEPS",
    "RightingArm",
    "resting_faces",
    "self_right",
    "servo_torque_limit",
]

FloatArray = npt.NDArray[np.float64]

#: Angles per roll at which the quasi-static balance is evaluated.
ROLL_STEPS = 60
#: Rolls (faces passed) before righting is given up.
MAX_ROLLS = 8
#: The arm's last push past the balance point, as a spin (rad/s) at the release.
RELEASE_SPIN_RAD_S = 0.05
#: Longest fall after a roll that is stepped (s; a lunar fall from the balance point is slow).
FALL_TIME_MAX_S = 60.0
_ON_GROUND_M = 1e-5


@functools.cache
def servo_torque_limit() -> tuple[float, float, float, float]:
    """From the packaged servo table: the righting servo's torque limit (N·m), speed limit
    (rad/s) and joint range (rad, min, max); read once."""
    servo = load_servo_table().by_role(ServoRole.RIGHTING)
    return (
        STALL_TORQUE_NM * servo.max_torque,
        servo.max_speed,
        servo.min_angle,
        servo.max_angle,
    )


@dataclass(frozen=True)
class RightingArm:
    """The self-righting arm's drive (SI units). The paper (§5) only names "a self-righting
    mechanism"; **reconstructed**: ``reduction`` 2 (arm turns per servo turn 1/2, a
    two-stage spur pair in the trunk) at ``efficiency`` 0.8 (spur gears, Shigley §13),
    sized so that the CDS5500 lifts the 1.3 kg robot about a pivot 0.18 m from its COM.
    ``supply_v``: the pack's nominal voltage; ``full_duty_current_a`` and ``idle_share``: the
    world's servo power model."""

    reduction: float = 2.0
    efficiency: float = 0.8
    supply_v: float = NOMINAL_VOLTAGE_V
    full_duty_current_a: float = 0.9
    idle_share: float = 0.1


@dataclass
class _Attempt:
    success: bool = False
    reason: str = ""
    time_s: float = 0.0
    energy_j: float = 0.0
    charge_as: float = 0.0
    work_j: float = 0.0
    peak_nm: float = 0.0
    rolls: int = 0
    com_x: float = 0.0
    sweep_rad: float = 0.0
    #: Per roll begun: the sweep at its start (rad) and the largest torque it asked (N·m).
    demand: list[tuple[float, float]] = field(default_factory=list)


def _world(body: RigidOutline, s: FloatArray) -> FloatArray:
    c, sn = math.cos(s[2]), math.sin(s[2])
    v = body.vertices
    return np.column_stack([s[0] + c * v[:, 0] - sn * v[:, 1], s[1] + sn * v[:, 0] + c * v[:, 1]])


def _upright(body: RigidOutline, s: FloatArray) -> bool:
    z = _world(body, s)[:, 1]
    touching = {body.labels[i] for i in range(len(z)) if z[i] < _ON_GROUND_M}
    return {"heel", "toe"} <= touching


def _rotate_about(s: FloatArray, pivot: FloatArray, angle: float) -> FloatArray:
    """The body state turned by ``angle`` (rad, counter-clockwise) about the ground ``pivot``."""
    c, sn = math.cos(angle), math.sin(angle)
    r = s[:2] - pivot
    out = s.copy()
    out[0] = pivot[0] + c * r[0] - sn * r[1]
    out[1] = pivot[1] + sn * r[0] + c * r[1]
    out[2] = s[2] + angle
    return out


def _roll(  # noqa: PLR0917
    body: RigidOutline,
    s: FloatArray,
    d: int,
    arm: RightingArm,
    g: float,
    limit: float,
    speed: float,
    att: _Attempt,
) -> tuple[FloatArray, bool] | None:
    """One quasi-static roll about the ground vertex toward ``d`` (+1 counter-clockwise);
    returns the state where the COM is over the pivot (True: gravity takes over) or where the
    next face lands first (False: the arm goes on about the new pivot), or None
    (``att.reason`` says why)."""
    m = body.mass_kg
    w = _world(body, s)
    ground = np.flatnonzero(w[:, 1] < _ON_GROUND_M)
    # Counter-clockwise roll turns about the rearmost ground vertex, clockwise the foremost.
    pivot_i = int(ground[np.argmin(w[ground, 0])] if d > 0 else ground[np.argmax(w[ground, 0])])
    V = np.array([w[pivot_i, 0], 0.0])
    r = s[:2] - V
    # Angle until the COM is straight above V, and until another vertex would touch.
    phi = math.atan2(r[1], r[0])
    alpha_over = (math.pi / 2 - phi) * d
    if alpha_over <= 0.0:
        return s.copy(), True  # already over: gravity rolls it
    alpha_end = alpha_over
    for j in range(len(w)):
        rj = w[j] - V
        if j == pivot_i or float(np.hypot(rj[0], rj[1])) < 1e-9:
            continue
        # Vertex j meets the ground when its angle about V reaches pi (ccw roll) or 0 (cw).
        aj = math.atan2(rj[1], rj[0])
        target = math.pi if d > 0 else 0.0
        da = (math.remainder((target - aj) * d, 2.0 * math.pi)) % (2.0 * math.pi)
        if 1e-9 < da < alpha_end:
            alpha_end = da
    gain = arm.reduction * arm.efficiency
    att.demand.append((att.sweep_rad, 0.0))
    for k in range(ROLL_STEPS):
        # Midpoint of each slice of the roll: torque, servo speed, current.
        a = alpha_end * (k + 0.5) / ROLL_STEPS
        sk = _rotate_about(s, V, d * a)
        torque = m * g * abs(float(sk[0] - V[0])) / gain
        att.peak_nm = max(att.peak_nm, torque)
        start, need = att.demand[-1]
        if torque > need:
            att.demand[-1] = (start, torque)
        if torque > limit:
            att.reason = (
                f"roll {att.rolls + 1} needs {torque:.2f} N*m at the righting servo, it gives "
                f"{limit:.2f} N*m ({math.degrees(a):.0f} deg into the roll)"
            )
            return None
        dbeta = arm.reduction * alpha_end / ROLL_STEPS
        omega = min(speed, NO_LOAD_SPEED_RAD_S * (1.0 - torque / STALL_TORQUE_NM))
        dt = dbeta / omega
        duty = max(torque / STALL_TORQUE_NM, omega / NO_LOAD_SPEED_RAD_S)
        current = arm.full_duty_current_a * min(1.0, arm.idle_share + duty)
        att.time_s += dt
        att.energy_j += arm.supply_v * current * dt
        att.charge_as += current * dt
        att.work_j += torque * dbeta
        att.sweep_rad += dbeta
    return _rotate_about(s, V, d * alpha_end), alpha_end >= alpha_over


def _attempt(  # noqa: PLR0917
    body: RigidOutline,
    s0: FloatArray,
    d: int,
    arm: RightingArm,
    g: float,
    mu_s: float,
    mu_d: float,
    restitution: float,
    limit: float,
    speed: float,
    sweep_max: float,
    step_s: float,
) -> _Attempt:
    att = _Attempt(com_x=float(s0[0]))
    s = s0.copy()
    while att.rolls < MAX_ROLLS:
        if _upright(body, s):
            att.success = True
            att.reason = ""
            att.com_x = float(s[0])
            return att
        out = _roll(body, s, d, arm, g, limit, speed, att)
        if out is None:
            return att
        s_end, over = out
        if att.sweep_rad > sweep_max:
            att.reason = (
                f"the arm would sweep {att.sweep_rad:.2f} rad of the servo, its range is "
                f"{sweep_max:.2f} rad (roll {att.rolls + 1})"
            )
            return att
        att.rolls += 1
        if not over:
            s = s_end  # on the next face with the COM still behind it: the arm holds on
            continue
        # At the balance point: let go with a nudge toward the roll (0.05 rad/s, a slow push
        # past the top; balanced exactly, the stepper would find it at rest there) and step
        # the fall to rest.
        start = s_end.copy()
        start[3:] = 0.0
        start[5] = RELEASE_SPIN_RAD_S * d
        fall = tumble(
            body,
            start,
            gravity=g,
            mu_s=mu_s,
            mu_d=mu_d,
            restitution=restitution,
            step_s=step_s,
            t_max_s=FALL_TIME_MAX_S,
        )
        if not fall.at_rest:
            att.reason = "the robot did not come to rest after a roll"
            return att
        att.time_s += fall.t_s
        s = fall.state.copy()
        s[3:] = 0.0
    att.reason = att.reason or f"not upright after {MAX_ROLLS} rolls"
    return att


def resting_faces(body: RigidOutline) -> list[FloatArray]:
    """Every state [x, z, θ, 0, 0, 0] in which ``body`` can rest on a face of its hull: the
    face on the ground and the COM above it (x = 0 at the COM; the ways it can lie)."""
    v = body.vertices
    out: list[FloatArray] = []
    n = len(v)
    for i in range(n):
        a, b = v[i], v[(i + 1) % n]
        # A counter-clockwise hull has the body on the left of a→b: that face is the bottom
        # when a→b points along +x.
        th = -math.atan2(b[1] - a[1], b[0] - a[0])
        s = np.array([0.0, 0.0, th, 0.0, 0.0, 0.0])
        w = _world(body, s)
        s[1] = -float(w[:, 1].min())
        xa, xb = float(w[i, 0]), float(w[(i + 1) % n, 0])
        if min(xa, xb) < 0.0 < max(xa, xb):
            out.append(s)
    return out


def self_right(
    body: RigidOutline,
    rest_state: FloatArray,
    arm: RightingArm | None = None,
    *,
    gravity: float,
    mu_s: float,
    mu_d: float,
    restitution: float,
    torque_limit_nm: float | None = None,
    step_s: float = 2.5e-4,
) -> RightingResult:
    """Whether, how fast and at what cost the arm rights ``body`` from ``rest_state``.

    ``torque_limit_nm``: the righting servo's torque (default: the packaged servo table's
    ``max_torque`` × the CDS5500's stall torque); speed and joint range come from the table.
    """
    arm = arm or RightingArm()
    limit, speed, lo, hi = servo_torque_limit()
    if torque_limit_nm is not None:
        limit = float(torque_limit_nm)
    s0 = np.asarray(rest_state, dtype=np.float64).copy()
    s0[3:] = 0.0
    attempts = [
        _attempt(body, s0, d, arm, gravity, mu_s, mu_d, restitution, limit, speed, hi - lo, step_s)
        for d in (-1, 1)
    ]
    wins = [a for a in attempts if a.success]
    if wins:
        best = min(wins, key=lambda a: a.energy_j)
    else:
        # The attempt that came closest: the lowest torque asked against the limit.
        best = min(attempts, key=lambda a: a.peak_nm)
        if not best.reason:
            best.reason = "not upright"
    return RightingResult(
        success=best.success,
        reason=best.reason,
        duration_s=float(best.time_s),
        energy_j=float(best.energy_j),
        work_j=float(best.work_j),
        peak_torque_nm=float(best.peak_nm),
        torque_limit_nm=float(limit),
        rolls=best.rolls,
        com_shift_m=float(best.com_x - s0[0]) if best.success else 0.0,
        charge_as=float(best.charge_as),
        roll_demand=tuple((float(a), float(b)) for a, b in best.demand),
    )
