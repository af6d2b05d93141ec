"""Compiled RK4 step of the free mechanism with Coulomb joint friction (the landing's flight).

The frictionless accelerations and the projection onto the constraints are the takeoff
kernel's own (:func:`hopper_core.dynamics.kernel.index1`, ``project_kernel``, airborne mode);
this module adds the joints' friction as the constrained response to its generalized force,
``[M −Cᵀ; C 0] [Δq̈; μ] = [Q_f; 0]`` (the index-1 system is linear in the applied force), and
the legs' internal kinetic energy (total minus that of the rigid motion with the same
momentum and angular momentum). numba, ``cache=True``; the readable numpy form of the same
equations is :func:`hopper_core.dynamics.landing.reference_acceleration`, and tests hold the
two equal.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from hopper_core.dynamics import kernel
from hopper_core.mechanism.linkage import ROW_LOOP, Linkage

__all__ = [
    "JOINTS",
    "FrictionTables",
    "accelerate",
    "constraint_matrix",
    "contact_accelerate",
    "internal_energy",
    "mass_matrix",
    "rk4_step",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
#: :attr:`FrictionTables.args`: amp6, phase6, mass, inertia, loop_amp, loop_phase, gear, joints.
Tables = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray
]
NQ = 8
#: The six revolute joints as (bar, bar) index pairs of γ1..γ6: A (foot-shank), B
#: (shank-thigh), C (thigh-trunk), D (trunk-bar 5), E (bar 5-bar 6), G (foot-bar 6).
JOINTS: tuple[tuple[int, int], ...] = ((0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (0, 5))


class FrictionTables:
    """The arrays the compiled functions need, from a :class:`~hopper_core.mechanism.linkage.
    Linkage`: body-COM terms (6, 6), loop-closure terms (6), masses, inertias, gear rows and
    the joints (:data:`JOINTS`) whose friction acts. Built here from the linkage, so the
    takeoff's toe pivot, the landing and the tests take them from one place."""

    def __init__(self, link: Linkage) -> None:
        amp, phase = link.amp, link.phase
        self.amp6 = np.ascontiguousarray(amp[:6], dtype=np.float64)
        self.phase6 = np.ascontiguousarray(phase[:6], dtype=np.float64)
        self.loop_amp = np.ascontiguousarray(amp[ROW_LOOP], dtype=np.float64)
        self.loop_phase = np.ascontiguousarray(phase[ROW_LOOP], dtype=np.float64)
        self.mass = np.ascontiguousarray(link.mass, dtype=np.float64)
        self.inertia = np.ascontiguousarray(link.inertia, dtype=np.float64)
        self.gear = np.ascontiguousarray(link.gear_rows, dtype=np.float64)
        self.joints = np.array(JOINTS, dtype=np.int64)

    @property
    def args(self) -> Tables:
        """The tables as the one argument every compiled function of this module takes them in
        (after q, v, the step and the packed dynamics): amp6, phase6, mass, inertia,
        loop_amp, loop_phase, gear, joints."""
        return (
            self.amp6,
            self.phase6,
            self.mass,
            self.inertia,
            self.loop_amp,
            self.loop_phase,
            self.gear,
            self.joints,
        )


@numba.njit(cache=True, error_model="numpy")
def _mass_matrix(
    q: FloatArray, amp6: FloatArray, phase6: FloatArray, mass: FloatArray, inertia: FloatArray
) -> FloatArray:
    """M(q) (8, 8): Σ m (Jxᵀ Jx + Jzᵀ Jz) + diag(I), Jx = [−S, 1, 0], Jz = [C, 0, 1]."""
    S = np.empty((6, 6))
    Cc = np.empty((6, 6))
    for i in range(6):
        for k in range(6):
            ang = q[k] + phase6[i, k]
            S[i, k] = amp6[i, k] * math.sin(ang)
            Cc[i, k] = amp6[i, k] * math.cos(ang)
    M = np.zeros((NQ, NQ))
    for i in range(6):
        m = mass[i]
        for a in range(6):
            M[a, 6] -= m * S[i, a]
            M[a, 7] += m * Cc[i, a]
            for b in range(6):
                M[a, b] += m * (S[i, a] * S[i, b] + Cc[i, a] * Cc[i, b])
        M[6, 6] += m
        M[7, 7] += m
    for a in range(6):
        M[6, a] = M[a, 6]
        M[7, a] = M[a, 7]
        M[a, a] += inertia[a]
    return M


@numba.njit(cache=True, error_model="numpy")
def _constraint_matrix(
    q: FloatArray, loop_amp: FloatArray, loop_phase: FloatArray, gear: FloatArray
) -> FloatArray:
    """[Φq; Ψq] (4, 8) of the free mechanism."""
    C = np.zeros((4, NQ))
    for k in range(6):
        ang = q[k] + loop_phase[k]
        C[0, k] = -loop_amp[k] * math.sin(ang)
        C[1, k] = loop_amp[k] * math.cos(ang)
    for r in range(2):
        for k in range(NQ):
            C[2 + r, k] = gear[r, k]
    return C


@numba.njit(cache=True, error_model="numpy")
def accelerate(  # noqa: PLR0917
    q: FloatArray, v: FloatArray, packed: FloatArray, tables: Tables, tau: float, w_eps: float
) -> tuple[FloatArray, float, bool]:
    """(q̈, friction power W ≤ 0, ok) of the airborne mechanism with joint friction ``tau``."""
    amp6, phase6, mass, inertia, loop_amp, loop_phase, gear, joints = tables
    a0, _, ok = kernel.index1(q, v, packed, kernel.AIRBORNE)
    if tau == 0.0 or not ok:
        return a0, 0.0, ok
    Q = np.zeros(NQ + 4)
    for j in range(joints.shape[0]):
        a = joints[j, 0]
        b = joints[j, 1]
        f = tau * math.tanh((v[b] - v[a]) / w_eps)
        Q[b] -= f
        Q[a] += f
    power = 0.0
    for k in range(NQ):
        power += Q[k] * v[k]
    M = _mass_matrix(q, amp6, phase6, mass, inertia)
    C = _constraint_matrix(q, loop_amp, loop_phase, gear)
    K = np.zeros((NQ + 4, NQ + 4))
    K[:NQ, :NQ] = M
    for r in range(4):
        for k in range(NQ):
            K[k, NQ + r] = -C[r, k]
            K[NQ + r, k] = C[r, k]
    da = np.linalg.solve(K, Q)
    out = a0.copy()
    for k in range(NQ):
        out[k] += da[k]
    return out, power, ok


@numba.njit(cache=True, error_model="numpy")
def internal_energy(q: FloatArray, v: FloatArray, tables: Tables) -> float:
    """The legs' own kinetic energy (J): ½vᵀMv − ½(Rᵀ M v)ᵀ (Rᵀ M R)⁻¹ (Rᵀ M v), R the rigid
    motions (all bars at one rate; the translations of H)."""
    M = _mass_matrix(q, tables[0], tables[1], tables[2], tables[3])
    Mv = M @ v
    R = np.zeros((NQ, 3))
    for k in range(6):
        R[k, 0] = 1.0
    R[6, 1] = 1.0
    R[7, 2] = 1.0
    RtM = R.T @ M
    p = RtM @ v
    y = np.linalg.solve(RtM @ R, p)
    ke = 0.5 * float(v @ Mv) - 0.5 * float(p @ y)
    return ke


@numba.njit(cache=True, error_model="numpy")
def rk4_step(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    h: float,
    packed: FloatArray,
    tables: Tables,
    tau: float,
    w_eps: float,
) -> tuple[FloatArray, FloatArray, float, bool]:
    """One classical RK4 step, then the projection onto Φ = Ψ = 0 (positions and velocities);
    returns (q, q̇, friction power at the new state, ok)."""
    a1, _, ok1 = accelerate(q, v, packed, tables, tau, w_eps)
    q2 = q + 0.5 * h * v
    v2 = v + 0.5 * h * a1
    a2, _, ok2 = accelerate(q2, v2, packed, tables, tau, w_eps)
    q3 = q + 0.5 * h * v2
    v3 = v + 0.5 * h * a2
    a3, _, ok3 = accelerate(q3, v3, packed, tables, tau, w_eps)
    q4 = q + h * v3
    v4 = v + h * a3
    a4, _, ok4 = accelerate(q4, v4, packed, tables, tau, w_eps)
    qn = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
    vn = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    qp, vp, r = kernel.project_kernel(qn, vn, packed, kernel.AIRBORNE, 1e-14)
    _, p_new, ok5 = accelerate(qp, vp, packed, tables, tau, w_eps)
    ok = ok1 and ok2 and ok3 and ok4 and ok5 and r >= 0.0
    return qp, vp, p_new, ok


#: M(q) (8, 8) and [Φq; Ψq] (4, 8) of the free mechanism, compiled (the toe stance's too).
mass_matrix = _mass_matrix
constraint_matrix = _constraint_matrix


@numba.njit(cache=True, error_model="numpy")
def contact_accelerate(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    packed: FloatArray,
    tables: Tables,
    tau: float,
    w_eps: float,
    point_amp: FloatArray,
    point_phase: FloatArray,
    stick: bool,
    sigma: float,
    mu_d: float,
) -> tuple[FloatArray, float, float, float, bool]:
    """(q̈, Fn, Ft, joint friction power, ok) with one outline point on the ground, sticking
    (``stick``) or sliding in direction ``sigma``: the compiled form of
    :func:`hopper_core.dynamics.toe_stance.contact_acceleration` (see there)."""
    a0, power, ok = accelerate(q, v, packed, tables, tau, w_eps)
    amp6, phase6, mass, inertia, loop_amp, loop_phase, gear, _ = tables
    fn = 0.0
    ft = 0.0
    if not ok:
        return a0, fn, ft, power, ok
    M = _mass_matrix(q, amp6, phase6, mass, inertia)
    C = _constraint_matrix(q, loop_amp, loop_phase, gear)
    J = np.zeros((2, NQ))
    jd = np.zeros(2)
    for k in range(6):
        ang = q[k] + point_phase[k]
        c = point_amp[k] * math.cos(ang)
        s = point_amp[k] * math.sin(ang)
        J[0, k] = -s
        J[1, k] = c
        jd[0] -= c * v[k] * v[k]
        jd[1] -= s * v[k] * v[k]
    J[0, 6] = 1.0
    J[1, 7] = 1.0
    nc = 2 if stick else 1
    n = NQ + 4 + nc
    K = np.zeros((n, n))
    rhs = np.zeros(n)
    for i in range(NQ):
        for j in range(NQ):
            K[i, j] = M[i, j]
        for r in range(4):
            K[i, NQ + r] = -C[r, i]
            K[NQ + r, i] = C[r, i]
    if stick:
        for r in range(2):
            acc = jd[r]
            for i in range(NQ):
                K[i, NQ + 4 + r] = -J[r, i]
                K[NQ + 4 + r, i] = J[r, i]
                acc += J[r, i] * a0[i]
            rhs[NQ + 4 + r] = -acc
    else:
        acc = jd[1]
        for i in range(NQ):
            K[i, NQ + 4] = -(J[1, i] - sigma * mu_d * J[0, i])
            K[NQ + 4, i] = J[1, i]
            acc += J[1, i] * a0[i]
        rhs[NQ + 4] = -acc
    sol = np.linalg.solve(K, rhs)
    out = a0.copy()
    for i in range(NQ):
        out[i] += sol[i]
    if stick:
        ft = sol[NQ + 4]
        fn = sol[NQ + 5]
    else:
        fn = sol[NQ + 4]
        ft = -sigma * mu_d * fn
    return out, fn, ft, power, ok
