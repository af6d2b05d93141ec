"""After the liftoff: flight with joint friction, the legs' lock, landing and tumble to rest.

From the liftoff state of :func:`~hopper_core.dynamics.hop.simulate_hop` (``liftoff_q``,
``liftoff_v``) and the same parameter file:

0. **Toe stance.** Where the takeoff's centre of pressure passes the toe (the takeoff model
   has no tilt about it), the stance goes on with the foot pivoting on its toe until the toe
   leaves the ground; a toe that strikes after the liftoff and keeps pressing stands on it
   the same way (:mod:`hopper_core.dynamics.toe_stance`).
1. **Flight with joint friction.** The free mechanism (8 coordinates, loop and gear
   constraints) with a Coulomb friction torque in each of its six revolute joints
   (:attr:`LandingOptions.joint_friction_nm`, smoothed over ``friction_speed_rad_s``),
   integrated by classical RK4 with projection onto the constraints. Gravity is uniform,
   so it moves only the COM; the friction damps the legs' swing.
2. **Lock.** Once the legs' own kinetic energy (the part of it that is not a rigid motion)
   is below ``lock_energy_j`` and the springs cannot break the joints loose again, the
   mechanism is one rigid body. If an outline point reaches the ground first, the legs lock
   at that moment (an internal plastic impact: it keeps the linear and angular momentum and
   its loss is booked to the joints).
3. **Landing and tumble.** The locked robot is a rigid outline (every body's box from the
   ``design:`` envelope: foot, shank, thigh, trunk, bars 5 and 6 and the 6'' extension) and
   :func:`~hopper_core.dynamics.contact_model.tumble` steps it to rest: impacts at any
   outline point, Coulomb stick and slide with the friction pair, restitution.
4. **Rest.** The pose (upright on the sole, on its front/side, on its back), where the COM
   rests, when, and the energy the joints and the contacts took; then self-righting from
   there (:mod:`hopper_core.dynamics.righting`).

ROS-free, no clock reads, no randomness: a pure function of its inputs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from hopper_core.dynamics import flight_kernel
from hopper_core.dynamics.contact_model import RigidOutline, TumbleResult, convex_hull, tumble
from hopper_core.dynamics.hop import build_dynamics, simulate_takeoff
from hopper_core.dynamics.model import ContactMode, HopperDynamics
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.dynamics.result import (
    HopResult,
    RestPose,
    RestState,
    RightingResult,
)
from hopper_core.dynamics.righting import RightingArm, self_right
from hopper_core.dynamics.toe_stance import StanceRun, Takeover, run_stance, toe_takeover
from hopper_core.errors import ConfigError, DynamicsError
from hopper_core.mechanism.linkage import (
    NQ,
    ROW_A,
    ROW_B,
    ROW_C,
    ROW_D,
    ROW_E,
    ROW_G,
    ROW_P,
    ROW_TIP,
    Linkage,
    locked_pose,
)
from hopper_core.params import HopperParams
from hopper_core.params.design import DesignData, load_design

__all__ = [
    "JOINTS",
    "LandingOptions",
    "LandingRun",
    "classify_rest",
    "internal_kinetic_energy",
    "outline_points",
    "rigid_lock",
    "simulate_landing",
]

FloatArray = npt.NDArray[np.float64]

#: The six revolute joints (:data:`hopper_core.dynamics.flight_kernel.JOINTS`).
JOINTS = flight_kernel.JOINTS
_AIRBORNE = ContactMode(airborne=True)
#: A vertex this close to the ground counts as resting on it (m).
ON_GROUND_M = 1e-5
#: How long every outline point must stay slower than 1 mm/s to count as at rest (s).
REST_HOLD_S = 0.2


@dataclass(frozen=True)
class LandingOptions:
    """What the landing needs beyond ``params/hopper.yaml`` (SI units), each with its source.

    ``joint_friction_nm`` (N·m per joint, Coulomb): **fitted** to the paper's observation that
    the trunk "flies and touches down stably" (§6, Fig. 10): the smallest value, in steps of
    0.01 N·m, at which the legs of the full-charge hop lock before its first touchdown
    (docs/dynamics.md, "Landing, tumble to rest and self-righting"); a lab should measure the breakaway torque of a joint.
    ``friction_speed_rad_s``: the joint speed over which the Coulomb torque is smoothed
    (numerics, tanh). ``restitution``: normal coefficient of restitution of the aluminium
    frame on the ground (**assumed** 0.2: packed soil or regolith; sweep it in a study).
    ``flight_step_s``: RK4 step of the flexible flight; ``contact_step_s``: the tumble's step.
    ``lock_energy_j``: legs' kinetic energy below which they count as stopped.
    ``toe_stance``: the stance on the toe (:mod:`hopper_core.dynamics.toe_stance`) where the
    takeoff's centre of pressure passes the toe, and where a toe strikes after the liftoff and
    keeps pressing (off: the model of session 9, the toe's strikes as scuffs; for comparison).
    """

    joint_friction_nm: float = 0.2
    friction_speed_rad_s: float = 0.2
    restitution: float = 0.2
    flight_step_s: float = 2e-4
    contact_step_s: float = 2.5e-4
    lock_energy_j: float = 1e-4
    max_flex_time_s: float = 3.0
    max_tumble_time_s: float = 20.0
    righting: bool = True
    toe_stance: bool = True

    def __post_init__(self) -> None:
        for name in ("friction_speed_rad_s", "flight_step_s", "contact_step_s", "lock_energy_j"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"landing option {name} must be positive, got {value!r}")
        if not (math.isfinite(self.joint_friction_nm) and self.joint_friction_nm >= 0.0):
            raise ConfigError(f"joint friction must be >= 0 N*m, got {self.joint_friction_nm!r}")
        if not 0.0 <= self.restitution < 1.0:
            raise ConfigError(f"restitution must be in [0, 1), got {self.restitution!r}")


@dataclass(frozen=True)
class LandingRun:
    """A landing with everything behind its :class:`RestState`, for plots and checks.

    ``flex_t``/``flex_q``: the flexible flight (liftoff to the lock); ``friction_work_j``: the
    joints' friction work over it (J, ≥ 0, integrated from the friction power); ``body``: the
    locked rigid outline; ``lock_state``: [x, z, θ, ẋ, ż, θ̇] of its COM at the lock;
    ``tumble``: the contact run; ``release_com_x_m``: the COM's x at release (m);
    ``scuff_loss_j``: what the strikes on the way up and the toe's sliding in its stances
    took (J); energies at the lock, before and after the legs lock, and at rest (J, gravity's
    zero at the ground); ``stances``: the stances on the toe (or another outline point), the
    first of them the takeover of the takeoff's stance where its centre of pressure reached
    the toe (then ``flex_t`` starts there, before the takeoff's own liftoff).
    """

    rest: RestState
    flex_t: FloatArray
    flex_q: FloatArray
    friction_work_j: float
    body: RigidOutline
    lock_q: FloatArray
    lock_state: FloatArray
    tumble: TumbleResult
    release_com_x_m: float
    energy_lock_before_j: float
    energy_lock_after_j: float
    energy_rest_j: float
    scuff_loss_j: float
    scuffs: int
    lock_reason: str
    hull_points: FloatArray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))
    stances: tuple[StanceRun, ...] = field(repr=False, default=())


def outline_points(
    link: Linkage, design: DesignData, q: FloatArray
) -> tuple[FloatArray, tuple[str, ...]]:
    """Every body's outline corners at ``q`` (n, 2) m, with the body each belongs to.

    Foot: the sole H→toe and a box ``foot_height`` above it (labels ``heel``, ``toe``,
    ``foot``). Shank, thigh, bars 5 and 6 and the 6'' extension: bars of ``bar_width``; trunk:
    a box of ``trunk_height`` across its axis C→tip (the design check's envelopes).
    """
    pts = link.points(q)
    g1 = float(q[0])
    up = np.array([-math.sin(g1), math.cos(g1)])
    hf = design.foot_height_m
    corners: list[FloatArray] = [pts["H"], pts["toe"], pts["toe"] + hf * up, pts["H"] + hf * up]
    labels: list[str] = ["heel", "toe", "foot", "foot"]

    def bar(a: FloatArray, b: FloatArray, width: float, name: str, in_foot: bool = False) -> None:
        d = b - a
        n = np.array([-d[1], d[0]]) / max(float(np.hypot(d[0], d[1])), 1e-12)
        half = 0.5 * width * n
        if in_foot:
            # The end at a foot joint (A, G) sits between the foot's side plates: the foot's
            # box is the outline there, and the bar narrows to its bearing.
            corners.extend([a, b - half, b + half])
            labels.extend([name] * 3)
            return
        corners.extend([a - half, b - half, b + half, a + half])
        labels.extend([name] * 4)

    w = design.bar_width_m
    bar(pts["A"], pts["B"], w, "shank", in_foot=True)
    bar(pts["B"], pts["C"], w, "thigh")
    bar(pts["C"], pts["tip"], design.trunk_height_m, "trunk")
    bar(pts["D"], pts["E"], w, "bar5")
    bar(pts["G"], pts["E"], w, "bar6", in_foot=True)
    bar(pts["E"], pts["P"], w, "bar6")
    return np.array(corners), tuple(labels)


class OutlineTable:
    """:func:`outline_points` as rows of the linkage's point table: each corner is fixed on one
    body, so it is ``H + Σ_k A[c,k] e(γ_k + PH[c,k])`` like every joint; positions and their
    Jacobians are then one vectorised expression (the flight checks them every step)."""

    def __init__(self, link: Linkage, design: DesignData) -> None:
        z = link.amp * np.exp(1j * link.phase)
        zero = np.zeros(6, dtype=np.complex128)
        p = link.params
        hf = design.foot_height_m
        rows: list[npt.NDArray[np.complex128]] = []
        labels: list[str] = []

        def on(base: npt.NDArray[np.complex128], col: int, c: complex) -> None:
            r = base.copy()
            r[col] += c
            rows.append(r)

        on(zero, 0, 0.0)
        on(zero, 0, p.foot_sole_length_m)
        on(zero, 0, p.foot_sole_length_m + 1j * hf)
        on(zero, 0, 1j * hf)
        labels += ["heel", "toe", "foot", "foot"]

        def bar(  # noqa: PLR0917
            base: npt.NDArray[np.complex128],
            col: int,
            d: complex,
            width: float,
            name: str,
            in_foot: bool = False,
        ) -> None:
            across = 0.5 * width * 1j * d / abs(d)
            on(base, col, 0.0 if in_foot else -across)
            on(base, col, d - across)
            on(base, col, d + across)
            labels.extend([name] * 3)
            if not in_foot:
                on(base, col, across)
                labels.append(name)

        w = design.bar_width_m
        bar(z[ROW_A], 1, z[ROW_B, 1], w, "shank", in_foot=True)
        bar(z[ROW_B], 2, z[ROW_C, 2] - z[ROW_B, 2], w, "thigh")
        bar(z[ROW_C], 3, z[ROW_TIP, 3] - z[ROW_C, 3], design.trunk_height_m, "trunk")
        bar(z[ROW_D], 4, z[ROW_E, 4] - z[ROW_D, 4], w, "bar5")
        bar(z[ROW_G], 5, complex(p.l6_m), w, "bar6", in_foot=True)
        e_via_g = z[ROW_G].copy()
        e_via_g[5] += p.l6_m
        bar(e_via_g, 5, z[ROW_P, 5] - e_via_g[5], w, "bar6")
        table = np.array(rows)
        self.amp: FloatArray = np.abs(table)
        self.phase: FloatArray = np.angle(table)
        self.labels: tuple[str, ...] = tuple(labels)

    def points(self, q: FloatArray) -> FloatArray:
        """Corner positions (n, 2), m."""
        ang = q[:6] + self.phase
        return np.column_stack(
            [
                q[6] + (self.amp * np.cos(ang)).sum(axis=1),
                q[7] + (self.amp * np.sin(ang)).sum(axis=1),
            ]
        )

    def jacobian(self, q: FloatArray, k: int) -> FloatArray:
        """d(corner k)/dq, (2, 8)."""
        ang = q[:6] + self.phase[k]
        J = np.zeros((2, NQ))
        J[0, :6] = -self.amp[k] * np.sin(ang)
        J[1, :6] = self.amp[k] * np.cos(ang)
        J[0, 6] = J[1, 7] = 1.0
        return J


def _rigid_basis() -> FloatArray:
    R = np.zeros((NQ, 3))
    R[:6, 0] = 1.0  # every bar turning at one rate
    R[6, 1] = 1.0
    R[7, 2] = 1.0
    return R


_R = _rigid_basis()


def _rigid_part(M: FloatArray, v: FloatArray) -> FloatArray:
    """The rigid motion with the momentum and angular momentum of ``v`` (M-projection)."""
    RtM = _R.T @ M
    return np.asarray(_R @ np.linalg.solve(RtM @ _R, RtM @ v), dtype=np.float64)


def internal_kinetic_energy(dyn: HopperDynamics, q: FloatArray, v: FloatArray) -> float:
    """The legs' own kinetic energy (J): total minus that of the rigid motion of equal
    momentum and angular momentum (the two are M-orthogonal)."""
    M = dyn.mass_matrix(q)
    dv = v - _rigid_part(M, v)
    return 0.5 * float(dv @ M @ dv)


def rigid_lock(
    dyn: HopperDynamics, q: FloatArray, v: FloatArray, design: DesignData
) -> tuple[RigidOutline, FloatArray, FloatArray]:
    """Lock the legs at ``q``: the rigid outline, its state [x, z, θ=0, ẋ, ż, θ̇] and the
    outline points in the body frame before the hull (for plots)."""
    link = dyn.linkage
    M = dyn.mass_matrix(q)
    vr = _rigid_part(M, v)
    com = link.com(q)
    vcom = link.com_jacobian(q) @ vr
    pts = link.points(q)
    inertia = float(link.inertia.sum())
    for i in range(6):
        r = pts[f"com{i + 1}"] - com
        inertia += float(link.mass[i] * (r @ r))
    world, labels = outline_points(link, design, q)
    rel = world - com
    hull = convex_hull(rel)
    body = RigidOutline(
        vertices=np.ascontiguousarray(rel[hull]),
        labels=tuple(labels[i] for i in hull),
        mass_kg=link.total_mass,
        inertia_kgm2=inertia,
    )
    state = np.array([com[0], com[1], 0.0, vcom[0], vcom[1], float(vr[0])])
    return body, state, rel


def _friction_force(v: FloatArray, tau: float, w_eps: float) -> FloatArray:
    """Generalized force (8) of the joints' Coulomb friction (smoothed): opposes each joint's
    relative rate."""
    Q = np.zeros(NQ)
    if tau == 0.0:
        return Q
    for a, b in JOINTS:
        f = tau * math.tanh((v[b] - v[a]) / w_eps)
        Q[b] -= f
        Q[a] += f
    return Q


def reference_acceleration(
    dyn: HopperDynamics, q: FloatArray, v: FloatArray, tau: float, w_eps: float
) -> tuple[FloatArray, float]:
    """q̈ of the free mechanism with joint friction, and the friction power (W, ≤ 0): the
    readable numpy form of :func:`hopper_core.dynamics.flight_kernel.accelerate`.

    The takeoff kernel gives q̈ without friction; the friction adds the constrained response
    to its generalized force, [M −Cᵀ; C 0] [Δq̈; μ] = [Q_f; 0] (the system is linear in Q).
    """
    a0, _ = dyn.solve(q, v, _AIRBORNE)
    Qf = _friction_force(v, tau, w_eps)
    M = dyn.mass_matrix(q)
    C = dyn.linkage.internal_jacobian(q)
    K = np.zeros((NQ + 4, NQ + 4))
    K[:NQ, :NQ] = M
    K[:NQ, NQ:] = -C.T
    K[NQ:, :NQ] = C
    rhs = np.concatenate([Qf, np.zeros(4)])
    da = np.linalg.solve(K, rhs)[:NQ]
    return a0 + da, float(Qf @ v)


class _Compiled:
    """The compiled flight step bound to one model and joint friction."""

    def __init__(self, dyn: HopperDynamics, tau: float, w_eps: float) -> None:
        link = dyn.linkage
        self.dyn = dyn
        self.tables = flight_kernel.FrictionTables(link)
        self.tau, self.w_eps = float(tau), float(w_eps)

    def step(self, q: FloatArray, v: FloatArray, h: float) -> tuple[FloatArray, FloatArray, float]:
        t = self.tables
        qn, vn, power, ok = flight_kernel.rk4_step(
            q, v, h, self.dyn.packed, t.args, self.tau, self.w_eps
        )
        if not ok:
            raise DynamicsError("the flight step failed (singular mechanism or projection)")
        return qn, vn, float(power)

    def power(self, q: FloatArray, v: FloatArray) -> float:
        t = self.tables
        _, p, _ = flight_kernel.accelerate(q, v, self.dyn.packed, t.args, self.tau, self.w_eps)
        return float(p)

    def internal_energy(self, q: FloatArray, v: FloatArray) -> float:
        t = self.tables
        return float(flight_kernel.internal_energy(q, v, t.args))


def _stays_locked(dyn: HopperDynamics, q: FloatArray, tau: float) -> bool:
    """Whether the springs' pull on the legs' one internal freedom is within what the joints'
    static friction holds (in flight gravity acts on the COM only)."""
    link = dyn.linkage
    C = link.internal_jacobian(q)
    _, _, vt = np.linalg.svd(C)
    null = vt[4:].T  # (8, 4): the rigid motions and the internal one
    M = dyn.mass_matrix(q)
    internal = null - np.column_stack([_rigid_part(M, null[:, k]) for k in range(4)])
    u = np.linalg.svd(internal)[0][:, 0]  # the one internal freedom (rank 1)
    # dV/ds along u by central differences: first order, so the constraints' second-order
    # drift off the manifold does not enter.
    eps = 1e-6
    dV = (link.spring_energy(q + eps * u) - link.spring_energy(q - eps * u)) / (2.0 * eps)
    bound = tau * sum(abs(u[b] - u[a]) for a, b in JOINTS)
    return bool(abs(dV) <= bound)


#: Strikes on the way up (scuffs) the flexible flight goes on through before the legs are
#: taken as locked (a foot that keeps pressing on the ground is a stance, not a flight). Below
#: charge 0.9 the toe is held on the ground by the legs' push right after liftoff: the
#: strikes then all fall at one instant, and 20, 100 or 400 of them give the same lock.
MAX_SCUFFS = 20
#: How closely a strike in the flexible flight is located in time (s).
STRIKE_TOL_S = 1e-9


@dataclass(frozen=True)
class _Flex:
    t: float
    q: FloatArray
    v: FloatArray
    ts: FloatArray
    qs: FloatArray
    work_j: float
    scuff_j: float
    scuffs: int
    reason: str  # "locked", "touchdown", "scuffs", "stances", "time"
    stances: tuple[StanceRun, ...] = ()


#: Stances on an outline point after the liftoff the flexible flight goes through before the
#: legs are taken as locked (a point that keeps landing and leaving again).
MAX_STANCES = 8


def _flexible_flight(  # noqa: PLR0917
    dyn: HopperDynamics,
    outline: OutlineTable,
    t0: float,
    q0: FloatArray,
    v0: FloatArray,
    opts: LandingOptions,
    stances: list[StanceRun] | None = None,
) -> _Flex:
    """RK4 from liftoff until the legs lock, or an outline corner strikes the ground with the
    COM coming down (the landing: the legs lock at the step's start, above the ground).

    A strike that leaves the COM rising is a scuff: an impact of the free mechanism, and the
    flight goes on (after :data:`MAX_SCUFFS` of them the legs are taken as locked). With
    ``opts.toe_stance``, a struck point that the free motion would press on into the ground
    (its normal force after the plastic strike is positive) is a stance on that point
    (:func:`~hopper_core.dynamics.toe_stance.run_stance`) until it leaves the ground again;
    ``stances`` holds those already run (the takeover of the takeoff's stance) and collects
    the new ones.
    """
    stances = [] if stances is None else stances
    h = opts.flight_step_s
    tau = opts.joint_friction_nm
    comp = _Compiled(dyn, tau, opts.friction_speed_rad_s)
    link = dyn.linkage
    t, q, v = t0, q0.copy(), v0.copy()
    ts = [t]
    qs = [q.copy()]
    work = 0.0
    scuff_j = 0.0
    scuffs = 0
    reason = "time"
    p_prev = comp.power(q, v)
    while t - t0 < opts.max_flex_time_s:
        if comp.internal_energy(q, v) < opts.lock_energy_j and _stays_locked(dyn, q, tau):
            reason = "locked"
            break
        hh = h
        qn, vn, p_new = comp.step(q, v, hh)
        struck = float(outline.points(qn)[:, 1].min()) < 0.0
        if struck:
            # A corner reaches the ground within the step: locate the moment (bisection on
            # the step, to 1 ns) and take the state just above the ground.
            lo, hi = 0.0, h
            while hi - lo > STRIKE_TOL_S:
                mid = 0.5 * (lo + hi)
                qm, _, _ = comp.step(q, v, mid)
                if float(outline.points(qm)[:, 1].min()) < 0.0:
                    hi = mid
                else:
                    lo = mid
            hh = lo
            qn, vn, p_new = comp.step(q, v, hh) if hh > 0.0 else (q, v, p_prev)
        work -= 0.5 * hh * (p_prev + p_new)
        p_prev = p_new
        t, q, v = t + hh, qn, vn
        ts.append(t)
        qs.append(q.copy())
        if not struck:
            continue
        k = int(np.argmin(outline.points(q)[:, 1]))
        Jc = outline.jacobian(q, k)
        com_row = link.com_jacobian(q)[1]
        v_plus = dyn.strike(q, v, Jc)[0] if float(Jc[1] @ v) < 0.0 else v
        rising = float(com_row @ v) > 0.0 and float(com_row @ v_plus) > 0.0
        if not rising:
            reason = "touchdown"  # the landing: the legs lock here, before the impact
            break
        if scuffs >= MAX_SCUFFS:
            reason = "scuffs"
            break
        # A scuff: the COM still rises after the strike, and the flight goes on from v⁺.
        scuffs += 1
        scuff_j += float(sum(dyn.energy(q, v)) - sum(dyn.energy(q, v_plus)))
        v = v_plus
        if opts.toe_stance:
            if len(stances) >= MAX_STANCES:
                reason = "stances"
                break
            st = _stance(comp, outline, k, t, q, v, opts)
            if st is not None:
                stances.append(st)
                work += st.joint_work_j
                scuff_j += st.slide_work_j
                t, q, v = st.t, st.q, st.v
                ts.extend(st.ts[1:].tolist())
                qs.extend(list(st.qs[1:]))
        p_prev = comp.power(q, v)
    return _Flex(t, q, v, np.array(ts), np.array(qs), work, scuff_j, scuffs, reason, tuple(stances))


def _stance(  # noqa: PLR0917
    comp: _Compiled,
    outline: OutlineTable,
    corner: int,
    t: float,
    q: FloatArray,
    v: FloatArray,
    opts: LandingOptions,
) -> StanceRun | None:
    """The stance on ``corner`` from (t, q, v), or None if the point leaves the ground at once."""
    run = run_stance(
        comp.dyn,
        comp.tables,
        outline.amp,
        outline.phase,
        corner,
        t,
        q,
        v,
        comp.tau,
        comp.w_eps,
        opts.flight_step_s,
    )
    return run if run.t > t else None


def classify_rest(body: RigidOutline, state: FloatArray, foot_angle_lock: float) -> RestPose:
    """The rest pose of the locked body at ``state``: upright when heel and toe both rest on
    the ground; otherwise by the foot's pitch (counter-clockwise = backward)."""
    c, s = math.cos(state[2]), math.sin(state[2])
    z = state[1] + s * body.vertices[:, 0] + c * body.vertices[:, 1]
    touching = {body.labels[i] for i in range(len(z)) if z[i] < ON_GROUND_M}
    if {"heel", "toe"} <= touching:
        return RestPose.UPRIGHT
    pitch = math.remainder(foot_angle_lock + float(state[2]), 2.0 * math.pi)
    if pitch > 0.0 or abs(pitch) > 0.75 * math.pi:
        return RestPose.ON_BACK
    return RestPose.ON_SIDE


def _takeover(params: HopperParams, hop: HopResult, dyn: HopperDynamics) -> Takeover | None:
    """Where the takeoff's flat-foot centre of pressure passed the toe, or None.

    The takeoff pivots on its toe itself (:func:`~hopper_core.dynamics.hop.simulate_takeoff`):
    its liftoff is the toe-off, handed over in ``hop.liftoff_q``/``liftoff_v``, and nothing is
    run again. Only a hop of the flat-foot-only model (``IntegratorOptions(toe_pivot=False)``,
    whose series has s1 beyond the sole) is taken over here, its takeoff run again with that
    model (its velocities are not in the result)."""
    sole = params.foot_sole_length_m
    if not bool(np.any(hop.series.s1 > sole)):
        return None
    flat_only = IntegratorOptions(toe_pivot=False)
    _, _, traj = simulate_takeoff(
        params, hop.charge, hop.gravity_mps2, hop.mu_s, hop.mu_d, flat_only
    )
    return toe_takeover(dyn, traj.t, traj.q, traj.v, traj.forces, traj.modes, sole)


def _with_stances(flex: _Flex, stances: list[StanceRun], first: StanceRun | None) -> _Flex:
    """The flexible flight with the takeover's stance in front of it (its samples, its joint
    friction and sliding work)."""
    if first is None:
        return replace(flex, stances=tuple(stances))
    return replace(
        flex,
        ts=np.concatenate([first.ts[:-1], flex.ts]),
        qs=np.concatenate([first.qs[:-1], flex.qs]),
        work_j=flex.work_j + first.joint_work_j,
        scuff_j=flex.scuff_j + first.slide_work_j,
        stances=tuple(stances),
    )


@functools.cache
def _packaged_design() -> DesignData:
    """The packaged file's ``design:`` section, read once (parsing the YAML costs ~50 ms,
    half of a landing)."""
    return load_design()


def simulate_landing(  # noqa: PLR0917
    params: HopperParams,
    hop: HopResult,
    options: LandingOptions | None = None,
    design: DesignData | None = None,
    arm: RightingArm | None = None,
    torque_limit_nm: float | None = None,
) -> LandingRun:
    """Flight, landing and tumble to rest of the hop ``hop`` (from its liftoff state).

    ``design``: the envelopes (default: the packaged file's ``design:`` section);
    ``arm``/``torque_limit_nm``: the self-righting arm and the righting servo's torque
    (default: :class:`RightingArm` and the packaged servo table's limit).
    """
    opts = options or LandingOptions()
    design = design or _packaged_design()
    dyn = build_dynamics(params, hop.charge, hop.gravity_mps2, hop.mu_s, hop.mu_d)
    link = dyn.linkage
    g = dyn.gravity
    release_com_x = float(link.com(locked_pose(params, params.l5_for_charge(hop.charge)))[0])
    outline = OutlineTable(link, design)
    takeover = _takeover(params, hop, dyn) if opts.toe_stance else None
    stances: list[StanceRun] = []
    lead: StanceRun | None = None  # the takeover's stance, ahead of the flexible flight
    if takeover is None:
        t0 = hop.takeoff_duration_s
        q0 = np.array(hop.liftoff_q, dtype=np.float64)
        v0 = np.asarray(hop.liftoff_v, dtype=np.float64)
        # The takeoff ends with the foot on z = 0 to the event's tolerance; lift the mechanism
        # by that round-off (tens of µm at most) so that no outline point starts below it.
        q0[7] += max(0.0, -float(outline.points(q0)[:, 1].min()))
        e_lift = float(sum(dyn.energy(q0, v0)))
    else:
        # The centre of pressure reached the toe: the stance goes on, on the toe. It is the
        # takeoff's stance, so its joints are the takeoff model's (frictionless; with the
        # flight's friction the contact force would jump by 9 N at the switch, charge 0.3);
        # the joint friction acts from the toe-off on.
        t0, q0, v0 = takeover.t_s, takeover.q, takeover.v
        e_lift = float(sum(dyn.energy(q0, v0)))
        comp = _Compiled(dyn, 0.0, opts.friction_speed_rad_s)
        lead = _stance(comp, outline, outline.labels.index("toe"), t0, q0, v0, opts)
        if lead is not None:
            stances.append(lead)
            t0, q0, v0 = lead.t, lead.q, lead.v
    flex = _flexible_flight(dyn, outline, t0, q0, v0, opts, stances)
    if stances:
        flex = _with_stances(flex, stances, lead)
    t_lock, q_lock, v_lock = flex.t, flex.q, flex.v
    e_lock_before = float(sum(dyn.energy(q_lock, v_lock)))
    body, state, rel = rigid_lock(dyn, q_lock, v_lock, design)
    spring = link.spring_energy(q_lock)
    e_lock_after = float(
        0.5 * body.mass_kg * (state[3] ** 2 + state[4] ** 2)
        + 0.5 * body.inertia_kgm2 * state[5] ** 2
        + body.mass_kg * g * state[1]
        + spring
    )
    run = tumble(
        body,
        state,
        t0_s=t_lock,
        gravity=g,
        mu_s=hop.mu_s,
        mu_d=hop.mu_d,
        restitution=opts.restitution,
        step_s=opts.contact_step_s,
        t_max_s=opts.max_tumble_time_s,
        rest_hold_s=REST_HOLD_S,
    )
    # Where the first outline point touched: the rigid flight before it is exactly ballistic.
    dt = max(run.touchdown_t_s - t_lock, 0.0)
    th = state[2] + state[5] * dt
    cx = state[0] + state[3] * dt
    vtx = body.vertices[max(run.touchdown_vertex, 0)]
    touch_x = cx + math.cos(th) * vtx[0] - math.sin(th) * vtx[1]
    pose = classify_rest(body, run.state, float(q_lock[0]))
    righting: RightingResult | None = None
    if opts.righting and pose is not RestPose.UPRIGHT and run.at_rest:
        righting = self_right(
            body,
            run.state,
            arm,
            gravity=g,
            mu_s=hop.mu_s,
            mu_d=hop.mu_d,
            restitution=opts.restitution,
            torque_limit_nm=torque_limit_nm,
            step_s=opts.contact_step_s,
        )
    rest = RestState(
        pose=pose,
        rest_x_m=float(run.state[0]) - release_com_x,
        yaw_rad=0.0,
        pitch_rad=math.remainder(float(q_lock[0]) + float(run.state[2]), 2.0 * math.pi),
        touchdown_x_m=float(touch_x) - release_com_x,
        touchdown_time_s=run.touchdown_t_s,
        lock_time_s=t_lock,
        rest_time_s=run.t_s - (REST_HOLD_S if run.at_rest else 0.0),
        touchdown_body=body.labels[run.touchdown_vertex] if run.touchdown_vertex >= 0 else "",
        bounces=run.bounces,
        energy_liftoff_j=e_lift,
        dissipated_joint_j=flex.work_j + (e_lock_before - e_lock_after),
        dissipated_contact_j=flex.scuff_j + (run.energy_start_j - run.energy_end_j),
        energy_created_j=run.energy_created_j,
        lowest_z_m=min(run.lowest_z_m, float((rel[:, 1] + state[1]).min())),
        at_rest=run.at_rest,
        righting=righting,
    )
    return LandingRun(
        rest=rest,
        flex_t=flex.ts,
        flex_q=flex.qs,
        friction_work_j=flex.work_j,
        scuffs=flex.scuffs,
        lock_reason=flex.reason,
        body=body,
        lock_q=q_lock,
        lock_state=state,
        tumble=run,
        release_com_x_m=release_com_x,
        energy_lock_before_j=e_lock_before,
        energy_lock_after_j=e_lock_after,
        energy_rest_j=run.energy_end_j + spring,
        scuff_loss_j=flex.scuff_j,
        hull_points=rel,
        stances=flex.stances,
    )
