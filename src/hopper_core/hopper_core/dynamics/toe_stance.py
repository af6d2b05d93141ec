"""The stance on one outline point (the toe): a unilateral contact with Coulomb friction.

The takeoff model (:mod:`hopper_core.dynamics.hop`) holds the foot flat until the centre of
pressure s1 reaches the heel H, then lets it tilt about H; it never lets the foot tilt about
its toe. At charges 0.1-0.825 (packaged file) the centre of pressure moves forward instead,
and past the toe (s1 > the sole's length) the flat-foot constraint pulls the ground down
beyond the sole: at charge 0.3, s1 reaches 26 m just before its liftoff. Where that happens the landing model
takes the stance over at the moment s1 reaches the toe, and from there the foot pivots on
its toe (:func:`toe_takeover`; that stance keeps the takeoff model's frictionless joints, so
the toe takes the load over as it is). A toe that strikes again after the liftoff and keeps
pressing into the ground enters the same stance (:mod:`hopper_core.dynamics.landing`).

The stance: the free mechanism (8 coordinates, loop and gear constraints, the springs,
gravity, the joints' Coulomb friction of :mod:`hopper_core.dynamics.flight_kernel`) plus the
contact point's rows. Sticking: the point is held where it is (x and z rows, multipliers Ft
and Fn). Sliding in direction σ: the z row only, the friction −σ μd Fn on the x row
(the unsymmetric index-1 form, as the takeoff's sliding heel). It ends (events located by
bisection on the step) when Fn reaches 0 (the toe leaves the ground), or another outline
point reaches the ground; stick → slide when |Ft| = μs Fn, slide → stick when the slip
stops and the static bound holds. RK4, then the projection onto the loop and gear
constraints (the takeoff kernel's), then the contact rows: the position by translating the
whole mechanism (H), which leaves every internal constraint as it is, the velocity by the
mass-weighted (kinetic-energy) projection, which never adds energy.

ROS-free, no clock reads, no randomness.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hopper_core.dynamics import flight_kernel, kernel
from hopper_core.dynamics.model import ContactMode, HopperDynamics
from hopper_core.errors import DynamicsError
from hopper_core.mechanism.linkage import NQ

__all__ = [
    "StanceRun",
    "Takeover",
    "contact_acceleration",
    "contact_acceleration_numpy",
    "run_stance",
    "toe_takeover",
]

FloatArray = npt.NDArray[np.float64]

#: How closely a stance event (toe-off, slip, re-stick, a strike) is located in time (s).
EVENT_TOL_S = 1e-9
#: Longest stance the model steps before it gives up (s): a stance that does not end is a
#: robot standing on its toe, which this model cannot rest on.
MAX_STANCE_S = 0.5


@dataclass(frozen=True)
class StanceRun:
    """A stance on outline point ``corner`` from ``t0`` to ``t``: the state at its end, the
    samples (``ts``, ``qs``, and the contact forces ``fn``/``ft`` N), the joints' friction work
    and the sliding friction's work (J, ≥ 0), and why it ended (``toe_off``, ``strike``,
    ``time``). ``vs`` are the samples' velocities and ``sigmas`` the contact mode each sample
    was computed in (0 sticking, ±1 sliding forward/backward)."""

    t0: float
    t: float
    q: FloatArray
    v: FloatArray
    ts: FloatArray
    qs: FloatArray
    fn: FloatArray
    ft: FloatArray
    joint_work_j: float
    slide_work_j: float
    slid_m: float
    reason: str
    corner: int
    vs: FloatArray = field(default_factory=lambda: np.zeros((0, NQ)))
    sigmas: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass(frozen=True)
class _Mode:
    stick: bool
    sigma: int  # slip direction while sliding (+1 forward)
    x0: float  # where the point is held while sticking (m)


class _Point:
    """One outline corner as rows of the point table (amp, phase): position, Jacobian and the
    velocity-product term of its acceleration."""

    def __init__(self, amp: FloatArray, phase: FloatArray) -> None:
        self.amp = np.ascontiguousarray(amp, dtype=np.float64)
        self.phase = np.ascontiguousarray(phase, dtype=np.float64)

    def xz(self, q: FloatArray) -> FloatArray:
        ang = q[:6] + self.phase
        return np.array(
            [q[6] + float(self.amp @ np.cos(ang)), q[7] + float(self.amp @ np.sin(ang))]
        )

    def jacobian(self, q: FloatArray) -> FloatArray:
        ang = q[:6] + self.phase
        J = np.zeros((2, NQ))
        J[0, :6] = -self.amp * np.sin(ang)
        J[1, :6] = self.amp * np.cos(ang)
        J[0, 6] = J[1, 7] = 1.0
        return J

    def jdot_v(self, q: FloatArray, v: FloatArray) -> FloatArray:
        ang = q[:6] + self.phase
        w2 = v[:6] * v[:6]
        return np.array([-float(self.amp * np.cos(ang) @ w2), -float(self.amp * np.sin(ang) @ w2)])


class _Free:
    """The free mechanism's accelerations with joint friction, compiled (flight_kernel)."""

    def __init__(
        self, dyn: HopperDynamics, tables: flight_kernel.FrictionTables, tau: float, w_eps: float
    ) -> None:
        self.dyn, self.t, self.tau, self.w_eps = dyn, tables, float(tau), float(w_eps)

    def accelerate(self, q: FloatArray, v: FloatArray) -> tuple[FloatArray, float]:
        t = self.t
        a, power, ok = flight_kernel.accelerate(q, v, self.dyn.packed, t.args, self.tau, self.w_eps)
        if not ok:
            raise DynamicsError("singular mechanism in the stance")
        return a, float(power)

    def mass_and_constraints(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = self.t
        M = flight_kernel.mass_matrix(q, t.amp6, t.phase6, t.mass, t.inertia)
        C = flight_kernel.constraint_matrix(q, t.loop_amp, t.loop_phase, t.gear)
        return M, C


def contact_acceleration(  # noqa: PLR0917
    free: _Free, point: _Point, mode: _Mode, mu_d: float, q: FloatArray, v: FloatArray
) -> tuple[FloatArray, float, float, float]:
    """(q̈, Fn, Ft, joint friction power) with the point on the ground in ``mode``: the compiled
    :func:`~hopper_core.dynamics.flight_kernel.contact_accelerate` (the readable form of the
    same equations is :func:`contact_acceleration_numpy`; tests hold them equal)."""
    t = free.t
    a, fn, ft, power, ok = flight_kernel.contact_accelerate(
        q,
        v,
        free.dyn.packed,
        t.args,
        free.tau,
        free.w_eps,
        point.amp,
        point.phase,
        mode.stick,
        float(mode.sigma),
        mu_d,
    )
    if not ok:
        raise DynamicsError("singular mechanism in the stance")
    return a, float(fn), float(ft), float(power)


def contact_acceleration_numpy(  # noqa: PLR0917
    free: _Free, point: _Point, mode: _Mode, mu_d: float, q: FloatArray, v: FloatArray
) -> tuple[FloatArray, float, float, float]:
    """(q̈, Fn, Ft, joint friction power) with the point on the ground in ``mode``.

    The contact adds its constrained response to the free q̈ (the index-1 system is linear in
    the applied force): [M −Cᵀ −Fᵀ; C 0 0; J 0 0] [Δq̈; μ; λ] = [0; 0; −(J q̈_free + J̇q̇)],
    F = J when sticking (λ = [Ft, Fn]), F = Jz − σ μd Jx when sliding (λ = Fn).
    """
    a0, power = free.accelerate(q, v)
    M, C = free.mass_and_constraints(q)
    J = point.jacobian(q)
    jd = point.jdot_v(q, v)
    if mode.stick:
        rows, force = J, J
        rhs_c = -(J @ a0 + jd)
    else:
        rows = J[1:2]
        force = (J[1] - mode.sigma * mu_d * J[0])[None, :]
        rhs_c = np.array([-(float(J[1] @ a0) + jd[1])])
    nc = rows.shape[0]
    n = NQ + 4 + nc
    K = np.zeros((n, n))
    K[:NQ, :NQ] = M
    K[:NQ, NQ : NQ + 4] = -C.T
    K[:NQ, NQ + 4 :] = -force.T
    K[NQ : NQ + 4, :NQ] = C
    K[NQ + 4 :, :NQ] = rows
    rhs = np.zeros(n)
    rhs[NQ + 4 :] = rhs_c
    sol = np.linalg.solve(K, rhs)
    a = a0 + sol[:NQ]
    if mode.stick:
        ft, fn = float(sol[NQ + 4]), float(sol[NQ + 5])
    else:
        fn = float(sol[NQ + 4])
        ft = -mode.sigma * mu_d * fn
    return a, fn, ft, power


def _project(
    free: _Free, point: _Point, mode: _Mode, q: FloatArray, v: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Back onto the loop and gear constraints, then onto the contact's rows (see the module
    docstring)."""
    qp, vp, r = kernel.project_kernel(q, v, free.dyn.packed, kernel.AIRBORNE, 1e-14)
    if r < 0.0:
        raise DynamicsError("the stance's projection did not converge")
    p = point.xz(qp)
    qp[7] -= p[1]
    if mode.stick:
        qp[6] -= p[0] - mode.x0
    M, C = free.mass_and_constraints(qp)
    J = point.jacobian(qp)
    rows = J if mode.stick else J[1:2]
    # Kinetic-energy projection onto C v = 0, rows v = 0: v − M⁻¹Aᵀ(A M⁻¹ Aᵀ)⁻¹ A v.
    A = np.vstack([C, rows])
    MiAt = np.linalg.solve(M, A.T)
    vp = vp - MiAt @ np.linalg.solve(A @ MiAt, A @ vp)
    return qp, vp


def _rk4(  # noqa: PLR0917
    free: _Free, point: _Point, mode: _Mode, mu_d: float, q: FloatArray, v: FloatArray, h: float
) -> tuple[FloatArray, FloatArray]:
    a1 = contact_acceleration(free, point, mode, mu_d, q, v)[0]
    q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
    a2 = contact_acceleration(free, point, mode, mu_d, q2, v2)[0]
    q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
    a3 = contact_acceleration(free, point, mode, mu_d, q3, v3)[0]
    q4, v4 = q + h * v3, v + h * a3
    a4 = contact_acceleration(free, point, mode, mu_d, q4, v4)[0]
    qn = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
    vn = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return _project(free, point, mode, qn, vn)


def start_mode(  # noqa: PLR0917
    free: _Free, point: _Point, mu_s: float, mu_d: float, q: FloatArray, v: FloatArray
) -> _Mode | None:
    """The contact mode the point on the ground takes at (q, v) (its normal velocity 0), or
    None if it leaves the ground at once (Fn ≤ 0: the free motion lifts it)."""
    p = point.xz(q)
    slip = float(point.jacobian(q)[0] @ v)
    if abs(slip) > 1e-9:
        mode = _Mode(False, 1 if slip > 0.0 else -1, float(p[0]))
        fn = contact_acceleration(free, point, mode, mu_d, q, v)[1]
        return mode if fn > 0.0 else None
    stick = _Mode(True, 0, float(p[0]))
    _, fn, ft, _ = contact_acceleration(free, point, stick, mu_d, q, v)
    if fn <= 0.0:
        return None
    if abs(ft) <= mu_s * fn:
        return stick
    # Saturated at once: it slides against the force it cannot hold.
    mode = _Mode(False, -1 if ft > 0.0 else 1, float(p[0]))
    fn = contact_acceleration(free, point, mode, mu_d, q, v)[1]
    return mode if fn > 0.0 else None


def run_stance(  # noqa: PLR0917
    dyn: HopperDynamics,
    tables: flight_kernel.FrictionTables,
    outline_amp: FloatArray,
    outline_phase: FloatArray,
    corner: int,
    t0: float,
    q0: FloatArray,
    v0: FloatArray,
    tau: float,
    w_eps: float,
    step_s: float,
) -> StanceRun:
    """Step the stance on outline corner ``corner`` (rows ``outline_amp``/``outline_phase`` of
    the outline's point table) from (t0, q0, v0) until the point leaves the ground or another
    outline point reaches it. The point must be on the ground with zero normal velocity."""
    free = _Free(dyn, tables, tau, w_eps)
    point = _Point(outline_amp[corner], outline_phase[corner])
    others = np.array([k for k in range(outline_amp.shape[0]) if k != corner], dtype=np.int64)
    o_amp, o_phase = outline_amp[others], outline_phase[others]
    mu_s, mu_d = dyn.mu_s, dyn.mu_d

    def lowest_other(q: FloatArray) -> float:
        ang = q[None, :6] + o_phase
        return float(q[7] + (o_amp * np.sin(ang)).sum(axis=1).min())

    mode = start_mode(free, point, mu_s, mu_d, q0, v0)
    t, q, v = t0, q0.copy(), v0.copy()
    f_start = (0.0, 0.0)
    if mode is not None:
        f_start = contact_acceleration(free, point, mode, mu_d, q, v)[1:3]
    ts, qs, fns, fts = [t], [q.copy()], [f_start[0]], [f_start[1]]
    vs, sigmas = [v.copy()], [0 if mode is None or mode.stick else mode.sigma]
    joint_work = slide_work = slid = 0.0
    reason = "toe_off" if mode is None else "time"
    while mode is not None and t - t0 < MAX_STANCE_S:
        _, _, ft0, p0 = contact_acceleration(free, point, mode, mu_d, q, v)
        slip0 = float(point.jacobian(q)[0] @ v)

        def event(qn: FloatArray, vn: FloatArray, m: _Mode = mode) -> str:
            _, fn, ft, _ = contact_acceleration(free, point, m, mu_d, qn, vn)
            if fn <= 0.0:
                return "toe_off"
            if lowest_other(qn) < 0.0:
                return "strike"
            if m.stick and abs(ft) > mu_s * fn:
                return "slip"
            if not m.stick and float(point.jacobian(qn)[0] @ vn) * m.sigma <= 0.0:
                return "stop"
            return ""

        h = step_s
        qn, vn = _rk4(free, point, mode, mu_d, q, v, h)
        kind = event(qn, vn)
        if kind:
            lo, hi = 0.0, h
            while hi - lo > EVENT_TOL_S:
                mid = 0.5 * (lo + hi)
                qm, vm = _rk4(free, point, mode, mu_d, q, v, mid)
                if event(qm, vm):
                    hi = mid
                else:
                    lo = mid
            # The state at the event: just before it (toe-off: Fn ~ 0; strike: just above).
            h = lo if kind == "strike" else hi
            qn, vn = _rk4(free, point, mode, mu_d, q, v, h) if h > 0.0 else (q, v)
        _, fn1, ft1, p1 = contact_acceleration(free, point, mode, mu_d, qn, vn)
        joint_work -= 0.5 * h * (p0 + p1)
        if not mode.stick:
            slip1 = float(point.jacobian(qn)[0] @ vn)
            slide_work += 0.5 * h * abs(ft0 * slip0 + ft1 * slip1)
            slid += 0.5 * h * abs(slip0 + slip1)
        t, q, v = t + h, qn, vn
        ts.append(t)
        qs.append(q.copy())
        fns.append(fn1)
        fts.append(ft1)
        vs.append(v.copy())
        sigmas.append(0 if mode.stick else mode.sigma)
        if kind in ("toe_off", "strike"):
            reason = kind
            break
        if kind == "slip":
            mode = _Mode(False, -1 if ft1 > 0.0 else 1, float(point.xz(q)[0]))
        elif kind == "stop":
            # The slip has stopped: it sticks if the static bound holds there, else slides back.
            q, v = _project(free, point, _Mode(True, 0, float(point.xz(q)[0])), q, v)
            mode = start_mode(free, point, mu_s, mu_d, q, v)
            if mode is None:
                reason = "toe_off"
                break
    return StanceRun(
        t0=t0,
        t=t,
        q=q,
        v=v,
        ts=np.array(ts),
        qs=np.array(qs),
        fn=np.array(fns),
        ft=np.array(fts),
        joint_work_j=joint_work,
        slide_work_j=slide_work,
        slid_m=slid,
        reason=reason,
        corner=corner,
        vs=np.array(vs),
        sigmas=np.array(sigmas, dtype=np.int64),
    )


@dataclass(frozen=True)
class Takeover:
    """Where the toe stance takes the takeoff over: the moment ``t_s`` its centre of pressure
    reaches the toe (s1 = the sole's length, foot flat), the state there, and the takeoff's
    s1 at its own liftoff (m) and the largest s1 it reached (both beyond the toe)."""

    t_s: float
    q: FloatArray
    v: FloatArray
    sliding: bool
    s1_max_m: float


def toe_takeover(  # noqa: PLR0917
    dyn: HopperDynamics,
    t: FloatArray,
    q: FloatArray,
    v: FloatArray,
    forces: FloatArray,
    modes: list[ContactMode],
    sole_m: float,
) -> Takeover | None:
    """The takeoff's stance records (t, q, v, ground forces [Fn, Ft, τ], modes) where the flat
    foot's centre of pressure s1 = τ/Fn first reaches the toe (``sole_m`` ahead of H), the
    state interpolated to the crossing and put back on the constraints; None if it never
    does (the foot then tilts about the heel or leaves the ground flat, as the paper's)."""
    beyond = np.array(
        [
            (not m.airborne) and m.flat and f[0] > 0.0 and f[2] >= sole_m * f[0]
            for m, f in zip(modes, forces, strict=True)
        ]
    )
    if not beyond.any():
        return None
    i = int(np.argmax(beyond))
    if i == 0:
        raise DynamicsError("the centre of pressure is beyond the toe at release")
    g0 = forces[i - 1, 2] - sole_m * forces[i - 1, 0]
    g1 = forces[i, 2] - sole_m * forces[i, 0]
    s = float(g0 / (g0 - g1)) if g1 != g0 else 1.0
    qc = q[i - 1] + s * (q[i] - q[i - 1])
    vc = v[i - 1] + s * (v[i] - v[i - 1])
    mode = modes[i - 1]
    qc, vc = dyn.project(qc, vc, mode)
    s1 = [f[2] / f[0] for m, f in zip(modes, forces, strict=True) if not m.airborne and f[0] > 0]
    return Takeover(
        t_s=float(t[i - 1] + s * (t[i] - t[i - 1])),
        q=qc,
        v=vc,
        sliding=not mode.stick,
        s1_max_m=float(max(s1)),
    )
