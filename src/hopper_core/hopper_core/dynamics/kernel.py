"""Fused, compiled hot path of the index-1 model and of one Newmark step (numba, ``cache=True``).

:meth:`HopperDynamics.solve_numpy` is the readable reference of the equations; the kernels
here evaluate exactly the same ones (tests hold them equal to round-off) in one compiled call,
so a single evaluation costs about a microsecond instead of ~40 small numpy calls. Everything a
kernel needs is packed once per model into one float vector (layout ``P_*`` below), and the
contact mode is passed as one small tuple of numbers (:data:`Mode`), because unboxing
arguments is what a call from Python costs. Each computation is one function: the hot loop
inlines it with its scratch space allocated once per phase; a call from Python passes fresh
scratch (or goes through a wrapper that only allocates).

The Newmark step solves its implicit equation for q̈₊ by a modified Newton iteration: the
Jacobians ∂a/∂q and ∂a/∂q̇ (forward differences, 12 evaluations) are kept in a workspace and
reused across steps, step sizes and event re-steps of the same mode, and refreshed only when
the contraction rate shows they went stale. The iteration matrix for a step of size h is then
W = I − h²/4 ∂a/∂q − h/2 ∂a/∂q̇ (an 8 × 8 LU, refactored when h changes).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = [
    "AIRBORNE",
    "NEWTON_META",
    "STATUS_DIVERGED",
    "STATUS_OK",
    "STATUS_PROJECTION",
    "STATUS_SINGULAR",
    "ballistic_shift",
    "constraint_residual_max",
    "index1",
    "newmark_step_kernel",
    "project_kernel",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
F = TypeVar("F", bound=Callable[..., Any])
#: Scratch space of one index-1 evaluation (see :func:`_eval_ws`).
EvalWorkspace = tuple[
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    npt.NDArray[np.bool_],
    IntArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
]
#: Scratch vectors of one Newmark step (see :func:`_newton_ws`).
NewtonWorkspaceT = tuple[
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
]
#: The compiled contact mode: (airborne, flat, stick, sigma, x_stick) as 0/1, 0/1, 0/1, −1/0/+1
#: and the x (m) H is held at while sticking (:attr:`ContactMode.code
#: <hopper_core.dynamics.model.ContactMode.code>`). Every kernel takes the mode as this one
#: argument, whichever of its entries it reads, so their argument lists stay short and alike.
Mode = tuple[int, int, int, int, float]
#: The free mechanism's mode (no ground rows), for the flight and stance kernels.
AIRBORNE: Mode = (1, 1, 1, 0, 0.0)
#: The reused state of the modified Newton iteration: ∂a/∂q, ∂a/∂q̇, the LU of the iteration
#: matrix, its pivots and ``meta`` (``M_*``); :class:`~hopper_core.dynamics.newmark.NewtonWorkspace`
#: holds it across steps and phases.
NewtonState = tuple[FloatArray, FloatArray, FloatArray, IntArray, FloatArray]
#: Scratch space of one projection (see :func:`_proj_ws`).
ProjWorkspace = tuple[
    IntArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    IntArray,
    FloatArray,
    FloatArray,
]


def _jit(fn: F) -> F:
    """``numba.njit(cache=True)``; no fastmath, so results equal the numpy reference to round-off."""
    return cast(F, njit(cache=True, nogil=True, error_model="numpy")(fn))


def _jit_inline(fn: F) -> F:
    """:func:`_jit`, inlined into its callers (small wrappers: no call, no reference counts)."""
    return cast(F, njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn))


NQ = 8
N_ROWS = 10  #: point-table rows packed: the six COMs, B, P, loop, toe
R_B, R_P, R_LOOP, R_TOE = 6, 7, 8, 9

# Layout of the packed parameter vector: each point-table term A e^{i(γ_k + φ)} is stored as
# (A cos φ, A sin φ), so an evaluation needs 6 cos/sin pairs instead of one per term.
P_CA = 0
P_SA = P_CA + N_ROWS * 6
P_MASS = P_SA + N_ROWS * 6
P_IDIAG = P_MASS + 6
P_GEAR = P_IDIAG + NQ
P_GEAR_RHS = P_GEAR + 2 * NQ
P_K = P_GEAR_RHS + 2
P_L0 = P_K + 1
P_GRAV = P_L0 + 1
P_MU_D = P_GRAV + 1
P_MTOT = P_MU_D + 1
P_SIZE = P_MTOT + 1

STATUS_OK = 0
STATUS_SINGULAR = 1  #: singular index-1 matrix
STATUS_DIVERGED = 2  #: the Newmark iteration did not converge
STATUS_PROJECTION = 3  #: the position projection did not converge

#: Newton workspace ``meta`` entries: Jacobians valid, their mode code, h of the LU, statistics.
NEWTON_META = 6
M_VALID, M_MODE, M_H, M_REFRESH, M_THETA, M_ITER = 0, 1, 2, 3, 4, 5


def pack_parameters(  # noqa: PLR0917
    amp: FloatArray,
    phase: FloatArray,
    mass: FloatArray,
    inertia: FloatArray,
    gear_rows: FloatArray,
    gear_rhs: FloatArray,
    spring_k: float,
    spring_l0: float,
    gravity: float,
    mu_d: float,
) -> FloatArray:
    """The packed parameter vector of one model (SI units); ``amp``/``phase`` are (≥10, 6)."""
    P = np.zeros(P_SIZE)
    P[P_CA:P_SA] = (amp[:N_ROWS] * np.cos(phase[:N_ROWS])).ravel()
    P[P_SA:P_MASS] = (amp[:N_ROWS] * np.sin(phase[:N_ROWS])).ravel()
    P[P_MASS:P_IDIAG] = mass
    P[P_IDIAG : P_IDIAG + 6] = inertia
    P[P_GEAR:P_GEAR_RHS] = gear_rows.ravel()
    P[P_GEAR_RHS:P_K] = gear_rhs
    P[P_K] = spring_k
    P[P_L0] = spring_l0
    P[P_GRAV] = gravity
    P[P_MU_D] = mu_d
    P[P_MTOT] = float(np.sum(mass))
    return P


# --- small dense linear algebra ------------------------------------------------------------
@_jit_inline
def _eliminate(A: FloatArray, k: int, n: int) -> int:
    """Step k of Gaussian elimination with partial pivoting on A[:n, :n], shared by both
    solves: the row of the largest |A[i, k]| (i ≥ k) is swapped into row k, the rows below
    lose their column-k part and keep its multiplier in A[i, k]. Returns the pivot row, −1 if
    the column is zero or not finite (singular)."""
    p = k
    big = abs(A[k, k])
    for i in range(k + 1, n):
        if abs(A[i, k]) > big:
            big = abs(A[i, k])
            p = i
    if not big > 0.0 or not math.isfinite(big):
        return -1
    if p != k:
        for j in range(n):
            A[k, j], A[p, j] = A[p, j], A[k, j]
    inv = 1.0 / A[k, k]
    for i in range(k + 1, n):
        A[i, k] *= inv
        f = A[i, k]
        if f != 0.0:
            for j in range(k + 1, n):
                A[i, j] -= f * A[k, j]
    return p


@_jit_inline
def _back_substitute(A: FloatArray, b: FloatArray, n: int) -> None:
    """Solve the upper triangle of A[:n, :n] in place of b (the last step of both solves)."""
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


@_jit_inline
def _solve_inplace(A: FloatArray, b: FloatArray, n: int) -> bool:
    """Gaussian elimination with partial pivoting on A[:n, :n] x = b[:n]; x overwrites b
    (each step's row operations applied to b as they are made; A is scratch)."""
    for k in range(n):
        p = _eliminate(A, k, n)
        if p < 0:
            return False
        if p != k:
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = A[i, k]
            if f != 0.0:
                b[i] -= f * b[k]
    _back_substitute(A, b, n)
    return True


@_jit
def _lu_factor(A: FloatArray, piv: IntArray, n: int) -> bool:
    """In-place LU with partial pivoting (row swaps recorded in ``piv``)."""
    for k in range(n):
        p = _eliminate(A, k, n)
        if p < 0:
            return False
        piv[k] = p
    return True


@_jit_inline
def _lu_solve(A: FloatArray, piv: IntArray, b: FloatArray, n: int) -> None:
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    _back_substitute(A, b, n)


# --- the index-1 evaluation ----------------------------------------------------------------
@_jit_inline
def _term(angle: float, P: FloatArray, row: int, k: int) -> tuple[float, float]:
    """(x, z) of the bar-k term of point-table row ``row`` at γ_k = ``angle``."""
    ca = P[P_CA + 6 * row + k]
    sa = P[P_SA + 6 * row + k]
    c = math.cos(angle)
    s = math.sin(angle)
    return ca * c - sa * s, sa * c + ca * s


@_jit_inline
def _ground_rows(airborne: int, flat: int, stick: int, rows: IntArray) -> int:
    """Coordinates held by the ground in multiplier order (zH, xH, γ1); returns their count."""
    if airborne:
        return 0
    n = 0
    rows[n] = 7
    n += 1
    if stick:
        rows[n] = 6
        n += 1
    if flat:
        rows[n] = 0
        n += 1
    return n


@_jit
def _index1_core(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    P: FloatArray,
    mode: Mode,
    cq: FloatArray,
    sq: FloatArray,
    acc: FloatArray,
    forces: FloatArray,
    ew: EvalWorkspace,
) -> bool:
    """Accelerations (8) and ground forces [Fn, Ft, τ] at (q, q̇): the fused index-1 solve.

    The ground rows are selectors (q̈_r = 0 for each held coordinate r), so they are condensed
    out before the solve: the unknowns are the free accelerations and the four internal
    multipliers (9 to 12 of them instead of 12 to 15), and each ground force is read back
    from its held coordinate's equation. With sliding friction the xH equation carries
    σ μd Fn, and Fn is substituted from the zH equation. The result equals the full
    :meth:`HopperDynamics.solve_numpy` system to round-off. ``ew`` is the scratch space
    of :func:`_eval_ws` (no allocation per evaluation); every entry read is written first.
    ``cq``, ``sq`` are cos γ_k, sin γ_k (k < 6), computed by the caller.
    """
    airborne, flat, stick, sigma = mode[0], mode[1], mode[2], mode[3]
    C, S, M, Qf, Ci, gam, w2, held, free, K, rhs = ew[:11]
    for k in range(6):
        ck = cq[k]
        sk = sq[k]
        for r in range(9):
            ca = P[P_CA + 6 * r + k]
            sa = P[P_SA + 6 * r + k]
            C[r, k] = ca * ck - sa * sk
            S[r, k] = sa * ck + ca * sk
    for r in range(4):
        for k in range(NQ):
            Ci[r, k] = 0.0
    for k in range(6):
        w2[k] = v[k] * v[k]
    g = P[P_GRAV]
    mtot = P[P_MTOT]
    # Mass matrix Σ m (Jxᵀ Jx + Jzᵀ Jz) + I, with Jx = [−S, 1, 0] and Jz = [C, 0, 1].
    for j in range(6):
        for k in range(j, 6):
            s = 0.0
            for i in range(6):
                m = P[P_MASS + i]
                s += m * (S[i, j] * S[i, k] + C[i, j] * C[i, k])
            M[j, k] = s
            M[k, j] = s
        M[j, j] += P[P_IDIAG + j]
    for k in range(6):
        cx = 0.0
        cz = 0.0
        for i in range(6):
            m = P[P_MASS + i]
            cx -= m * S[i, k]
            cz += m * C[i, k]
        M[k, 6] = cx
        M[6, k] = cx
        M[k, 7] = cz
        M[7, k] = cz
        Qf[k] = -g * cz
    M[6, 6] = mtot + P[P_IDIAG + 6]
    M[7, 7] = mtot + P[P_IDIAG + 7]
    M[6, 7] = 0.0
    M[7, 6] = 0.0
    # Velocity-product accelerations of the COMs, b = −Σ_k (C, S)[:, k] γ̇_k², as forces.
    sx = 0.0
    sz = 0.0
    for i in range(6):
        bx = 0.0
        bz = 0.0
        for k in range(6):
            bx -= C[i, k] * w2[k]
            bz -= S[i, k] * w2[k]
        m = P[P_MASS + i]
        mbx = m * bx
        mbz = m * bz
        sx += mbx
        sz += mbz
        for j in range(6):
            Qf[j] += S[i, j] * mbx - C[i, j] * mbz
    Qf[6] = -sx
    Qf[7] = -sz - g * mtot
    # Springs between B and P (tension only).
    dx = 0.0
    dz = 0.0
    for k in range(6):
        dx += C[R_B, k] - C[R_P, k]
        dz += S[R_B, k] - S[R_P, k]
    length = math.sqrt(dx * dx + dz * dz)
    stretch = length - P[P_L0]
    if stretch > 0.0:
        force = P[P_K] * stretch
        for k in range(6):
            dL = (dx * (S[R_P, k] - S[R_B, k]) + dz * (C[R_B, k] - C[R_P, k])) / length
            Qf[k] -= force * dL
    # Internal constraint rows (loop closure, gears) and their velocity-product terms.
    cl_w2 = 0.0
    sl_w2 = 0.0
    for k in range(6):
        Ci[0, k] = -S[R_LOOP, k]
        Ci[1, k] = C[R_LOOP, k]
        cl_w2 += C[R_LOOP, k] * w2[k]
        sl_w2 += S[R_LOOP, k] * w2[k]
    for r in range(2):
        for k in range(NQ):
            Ci[2 + r, k] = P[P_GEAR + NQ * r + k]
    gam[0] = cl_w2
    gam[1] = sl_w2
    gam[2] = 0.0
    gam[3] = 0.0
    # Condense the ground rows: held coordinates have q̈ = 0.
    for k in range(NQ):
        held[k] = False
    if not airborne:
        held[7] = True
        if stick:
            held[6] = True
        if flat:
            held[0] = True
    nf = 0
    for k in range(NQ):
        if not held[k]:
            free[nf] = k
            nf += 1
    mu_d = P[P_MU_D]
    slide = (not airborne) and (not stick)
    fr = sigma * mu_d  # xH row gains fr × (zH row) while sliding
    n = nf + 4
    for a in range(nf):
        j = free[a]
        for b in range(nf):
            K[a, b] = M[j, free[b]]
        for i in range(4):
            K[a, nf + i] = -Ci[i, j]
        rhs[a] = Qf[j]
        if slide and j == 6:
            for b in range(nf):
                K[a, b] += fr * M[7, free[b]]
            for i in range(4):
                K[a, nf + i] -= fr * Ci[i, 7]
            rhs[a] += fr * Qf[7]
    for i in range(4):
        for b in range(nf):
            K[nf + i, b] = Ci[i, free[b]]
        for b in range(4):
            K[nf + i, nf + b] = 0.0
        rhs[nf + i] = gam[i]
    if not _solve_inplace(K, rhs, n):
        return False
    for k in range(NQ):
        acc[k] = 0.0
    for a in range(nf):
        acc[free[a]] = rhs[a]
    forces[0] = 0.0
    forces[1] = 0.0
    forces[2] = 0.0
    if not airborne:
        # A held coordinate's equation gives its ground force: λ_r = (M q̈ − Ciᵀ λ − Q)_r.
        for r in range(NQ):
            if not held[r]:
                continue
            s = -Qf[r]
            for a in range(nf):
                s += M[r, free[a]] * rhs[a]
            for i in range(4):
                s -= Ci[i, r] * rhs[nf + i]
            if r == 7:
                forces[0] = s
            elif r == 6:
                forces[1] = s
            else:
                forces[2] = s
        if slide:
            forces[1] = -sigma * mu_d * forces[0]
    ok = True
    for k in range(NQ):
        ok = ok and math.isfinite(acc[k])
    return ok


@_jit_inline
def _index1_ws(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    P: FloatArray,
    mode: Mode,
    acc: FloatArray,
    forces: FloatArray,
    ew: EvalWorkspace,
) -> bool:
    """:func:`_index1_core` with cos/sin of the angles computed here (into ``ew``)."""
    cq, sq = ew[11], ew[12]
    for k in range(6):
        cq[k] = math.cos(q[k])
        sq[k] = math.sin(q[k])
    return _index1_core(q, v, P, mode, cq, sq, acc, forces, ew)


@_jit
def _eval_ws() -> EvalWorkspace:
    """Scratch of one index-1 evaluation: C, S, M, Qf, Ci, γ, γ̇², held, free, K, rhs, cos, sin."""
    return (
        np.empty((9, 6)),
        np.empty((9, 6)),
        np.empty((NQ, NQ)),
        np.empty(NQ),
        np.zeros((4, NQ)),
        np.empty(4),
        np.empty(6),
        np.zeros(NQ, dtype=np.bool_),
        np.empty(NQ, dtype=np.int64),
        np.empty((NQ + 4, NQ + 4)),
        np.empty(NQ + 4),
        np.empty(6),
        np.empty(6),
    )


@_jit
def index1(
    q: FloatArray, v: FloatArray, P: FloatArray, mode: Mode
) -> tuple[FloatArray, FloatArray, bool]:
    """(q̈, [Fn, Ft, τ], ok) at (q, q̇) in the given contact mode."""
    acc = np.empty(NQ)
    forces = np.empty(3)
    ok = _index1_ws(q, v, P, mode, acc, forces, _eval_ws())
    return acc, forces, ok


# --- constraints and projection ------------------------------------------------------------
@_jit_inline
def _constraints(  # noqa: PLR0917
    q: FloatArray,
    P: FloatArray,
    rows: IntArray,
    ng: int,
    x_stick: float,
    res: FloatArray,
    Cm: FloatArray,
    cq: FloatArray,
    sq: FloatArray,
) -> float:
    """Residual [Φ, Ψ, ground − target] into ``res``, rows into ``Cm``; returns max |res|.

    cos γ_k, sin γ_k (k < 6) go into ``cq``, ``sq`` for an evaluation at the same q.
    """
    px = 0.0
    pz = 0.0
    for k in range(NQ):
        Cm[0, k] = 0.0
        Cm[1, k] = 0.0
    for k in range(6):
        ck = math.cos(q[k])
        sk = math.sin(q[k])
        cq[k] = ck
        sq[k] = sk
        ca = P[P_CA + 6 * R_LOOP + k]
        sa = P[P_SA + 6 * R_LOOP + k]
        c = ca * ck - sa * sk
        s = sa * ck + ca * sk
        px += c
        pz += s
        Cm[0, k] = -s
        Cm[1, k] = c
    res[0] = px
    res[1] = pz
    for r in range(2):
        s = 0.0
        for k in range(NQ):
            gv = P[P_GEAR + NQ * r + k]
            s += gv * q[k]
            Cm[2 + r, k] = gv
        res[2 + r] = s - P[P_GEAR_RHS + r]
    for i in range(ng):
        idx = rows[i]
        for k in range(NQ):
            Cm[4 + i, k] = 0.0
        Cm[4 + i, idx] = 1.0
        target = x_stick if idx == 6 else 0.0
        res[4 + i] = q[idx] - target
    big = 0.0
    for i in range(4 + ng):
        big = max(big, abs(res[i]))
    return big


@_jit_inline
def _min_norm_held(  # noqa: PLR0917
    Cm: FloatArray,
    r: FloatArray,
    rows: IntArray,
    ng: int,
    out: FloatArray,
    A: FloatArray,
    b: FloatArray,
    free: IntArray,
) -> bool:
    """out = Cmᵀ (Cm Cmᵀ)⁻¹ r for Cm = [4 internal rows; ``ng`` selector rows].

    A selector row (coordinate ``rows[i]``) pins that coordinate's correction to its residual
    r[4 + i]; the internal rows then take the minimum-norm correction of the free coordinates
    alone: out_f = Ci_fᵀ (Ci_f Ci_fᵀ)⁻¹ (r_i − Ci_h r_h). The same correction as the full
    (4 + ng)-row formula, with a 4 × 4 solve instead of up to 7 × 7.
    """
    for k in range(NQ):
        out[k] = 0.0
        free[k] = 1
    for g in range(ng):
        out[rows[g]] = r[4 + g]
        free[rows[g]] = 0
    for i in range(4):
        s = r[i]
        for g in range(ng):
            s -= Cm[i, rows[g]] * r[4 + g]
        b[i] = s
        for j in range(i, 4):
            t = 0.0
            for k in range(NQ):
                if free[k]:
                    t += Cm[i, k] * Cm[j, k]
            A[i, j] = t
            A[j, i] = t
    if not _solve_inplace(A, b, 4):
        return False
    for k in range(NQ):
        if free[k]:
            t = 0.0
            for i in range(4):
                t += Cm[i, k] * b[i]
            out[k] = t
    return True


@_jit
def _proj_ws() -> ProjWorkspace:
    """Scratch of one projection: rows, residual, rows Cm, dq, Cm q̇, A, b, free, cos, sin."""
    return (
        np.empty(3, dtype=np.int64),
        np.empty(7),
        np.empty((7, NQ)),
        np.empty(NQ),
        np.empty(7),
        np.empty((7, 7)),
        np.empty(7),
        np.empty(NQ, dtype=np.int64),
        np.empty(6),
        np.empty(6),
    )


@_jit_inline
def _project_ws(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    P: FloatArray,
    mode: Mode,
    tol: float,
    qp: FloatArray,
    vp: FloatArray,
    pw: ProjWorkspace,
) -> float:
    """Project q onto Φ = Ψ = ground = 0 and q̇ onto the tangent space; returns the residual.

    The residual is max |[Φ, Ψ, ground − target]| at the projected q (what
    :func:`constraint_residual_max` gives there). A negative return value means the
    projection failed. ``pw`` is the scratch space of :func:`_proj_ws`; on success its
    ``cos``/``sin`` entries hold those of the projected angles.
    """
    rows, res, Cm, dq, cv, A, b, free, cq, sq = pw
    x_stick = mode[4]
    ng = _ground_rows(mode[0], mode[1], mode[2], rows)
    nc = 4 + ng
    for k in range(NQ):
        qp[k] = q[k]
    big = 0.0
    converged = False
    for _ in range(8):
        big = _constraints(qp, P, rows, ng, x_stick, res, Cm, cq, sq)
        if big <= tol:
            converged = True
            break
        if not _min_norm_held(Cm, res, rows, ng, dq, A, b, free):
            return -1.0
        for k in range(NQ):
            qp[k] -= dq[k]
    if not converged:
        big = _constraints(qp, P, rows, ng, x_stick, res, Cm, cq, sq)
        if big > 1e-9 or not math.isfinite(big):
            return -1.0
    # ``big`` and ``Cm`` now belong to the final qp (evaluating them again gives the same bits).
    for i in range(nc):
        s = 0.0
        for k in range(NQ):
            s += Cm[i, k] * v[k]
        cv[i] = s
    if not _min_norm_held(Cm, cv, rows, ng, dq, A, b, free):
        return -1.0
    for k in range(NQ):
        vp[k] = v[k] - dq[k]
    return big


@_jit
def project_kernel(
    q: FloatArray, v: FloatArray, P: FloatArray, mode: Mode, tol: float
) -> tuple[FloatArray, FloatArray, float]:
    """(q, q̇ projected, residual after projection); residual < 0 means failure."""
    qp = np.empty(NQ)
    vp = np.empty(NQ)
    r = _project_ws(q, v, P, mode, tol, qp, vp, _proj_ws())
    return qp, vp, r


@_jit
def constraint_residual_max(q: FloatArray, P: FloatArray, mode: Mode) -> float:
    """max |[Φ, Ψ, ground − target]| (m and rad)."""
    rows = np.empty(3, dtype=np.int64)
    ng = _ground_rows(mode[0], mode[1], mode[2], rows)
    res = np.empty(7)
    Cm = np.empty((7, NQ))
    return _constraints(q, P, rows, ng, mode[4], res, Cm, np.empty(6), np.empty(6))


# --- one Newmark step ----------------------------------------------------------------------
@_jit
def _refresh_ws(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    f0: FloatArray,
    P: FloatArray,
    mode: Mode,
    jq: FloatArray,
    jv: FloatArray,
    ew: EvalWorkspace,
    nw: NewtonWorkspaceT,
) -> bool:
    """Forward-difference ∂a/∂q and ∂a/∂q̇ at (q, q̇), where a(q, q̇) = ``f0``.

    a does not depend on xH, zH or their rates (the index-1 equations are invariant under a
    translation of the mechanism, and gravity is a constant force), so those four columns are
    exactly zero: a difference there would evaluate the same inputs and give 0.0 to the bit.
    12 evaluations instead of 16.
    """
    acc, frc, x, y = nw[7], nw[8], nw[9], nw[10]
    for k in range(NQ):
        x[k] = q[k]
        y[k] = v[k]
    eps = math.sqrt(2.220446049250313e-16)
    for i in range(NQ):
        for j in range(6, NQ):
            jq[i, j] = 0.0
            jv[i, j] = 0.0
    # One loop for both Jacobians: the pass perturbs x (a copy of q) into jq, then y (of q̇)
    # into jv; the other copy holds its base values, so each evaluation is at the same point.
    for side in range(2):
        base = q if side == 0 else v
        z = x if side == 0 else y
        jac = jq if side == 0 else jv
        for j in range(6):
            d = eps * max(1.0, abs(base[j]))
            z[j] = base[j] + d
            d = z[j] - base[j]
            if not _index1_ws(x, y, P, mode, acc, frc, ew):
                return False
            for i in range(NQ):
                jac[i, j] = (acc[i] - f0[i]) / d
            z[j] = base[j]
    return True


@_jit
def _build_iteration_matrix(  # noqa: PLR0917
    jq: FloatArray, jv: FloatArray, hh4: float, h2: float, W: FloatArray, piv: IntArray
) -> bool:
    for i in range(NQ):
        for j in range(NQ):
            W[i, j] = -hh4 * jq[i, j] - h2 * jv[i, j]
        W[i, i] += 1.0
    return _lu_factor(W, piv, NQ)


@_jit
def _newton_ws() -> NewtonWorkspaceT:
    """Scratch vectors of one Newmark step: (q_b, q̇_b, q̈ iterate, q, q̇, a, Δ, acc, forces, x, y)."""
    return (
        np.empty(NQ),
        np.empty(NQ),
        np.empty(NQ),
        np.empty(NQ),
        np.empty(NQ),
        np.empty(NQ),
        np.empty(NQ),
        np.empty(NQ),
        np.empty(3),
        np.empty(NQ),
        np.empty(NQ),
    )


@_jit_inline
def newmark_step_kernel(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    a_guess: FloatArray,
    h: float,
    P: FloatArray,
    mode: Mode,
    tol: float,
    max_iter: int,
    theta_refresh: float,
    ns: NewtonState,
    ew: EvalWorkspace,
    pw: ProjWorkspace,
    nw: NewtonWorkspaceT,
    q1: FloatArray,
    v1: FloatArray,
    a1: FloatArray,
    f1: FloatArray,
) -> tuple[int, int, float]:
    """One Newmark step (α = ½, β = ¼) solved by modified Newton, projected, re-evaluated.

    Solves a₊ = a(q_b + h²/4 a₊, q̇_b + h/2 a₊) to ``tol`` relative on q̈, with
    q_b = q + h q̇ + h²/4 q̈ and q̇_b = q̇ + h/2 q̈, into ``q1, v1, a1, f1`` (q₊, q̇₊, q̈₊,
    forces₊). Returns (evaluations, status, constraint residual after projection). ``ns`` is
    the caller's Newton state, reused across calls; ``ew``, ``pw``, ``nw`` its scratch
    (:func:`_eval_ws`, :func:`_proj_ws`, :func:`_newton_ws`). One function for the phase loop
    (inlined there) and for a single step from Python (which passes fresh scratch).
    """
    jq, jv, W, piv, meta = ns
    sigma = mode[3]
    hh4 = 0.25 * h * h
    h2 = 0.5 * h
    qb, vb, an, qt, vt, f, dx = nw[0], nw[1], nw[2], nw[3], nw[4], nw[5], nw[6]
    frc = nw[8]
    for k in range(NQ):
        qb[k] = q[k] + h * v[k] + hh4 * a[k]
        vb[k] = v[k] + h2 * a[k]
        an[k] = a_guess[k]
    mode_code = float(mode[0] + 2 * mode[1] + 4 * mode[2] + 8 * (sigma + 1))
    n_eval = 0
    fresh = False
    converged = False
    norm_prev = 0.0
    it = 0
    while it < max_iter:
        for k in range(NQ):
            qt[k] = qb[k] + hh4 * an[k]
            vt[k] = vb[k] + h2 * an[k]
        if not _index1_ws(qt, vt, P, mode, f, frc, ew):
            return n_eval, STATUS_SINGULAR, 0.0
        n_eval += 1
        if meta[M_VALID] == 0.0 or meta[M_MODE] != mode_code:
            # _refresh_ws uses nw[7:] as scratch (f, nw[5], is its base value).
            if not _refresh_ws(qt, vt, f, P, mode, jq, jv, ew, nw):
                return n_eval, STATUS_SINGULAR, 0.0
            n_eval += 12
            meta[M_VALID] = 1.0
            meta[M_MODE] = mode_code
            meta[M_H] = -1.0
            meta[M_REFRESH] += 1.0
            fresh = True
        if meta[M_H] != h:
            if not _build_iteration_matrix(jq, jv, hh4, h2, W, piv):
                return n_eval, STATUS_SINGULAR, 0.0
            meta[M_H] = h
        scale = 0.0
        for k in range(NQ):
            dx[k] = f[k] - an[k]
            scale = max(scale, abs(f[k]))
        scale = tol * (1.0 + scale)
        _lu_solve(W, piv, dx, NQ)
        norm = 0.0
        for k in range(NQ):
            an[k] += dx[k]
            norm = max(norm, abs(dx[k]))
        if not math.isfinite(norm):
            break
        if norm <= scale:
            converged = True
            break
        if it > 0:
            theta = norm / norm_prev
            meta[M_THETA] = theta
            if theta < 1.0 and theta / (1.0 - theta) * norm <= scale:
                converged = True
                break
            if theta > theta_refresh and not fresh:
                # The reused Jacobians went stale: refresh at the next iterate.
                meta[M_VALID] = 0.0
        norm_prev = norm
        it += 1
    meta[M_ITER] += it + 1
    if not converged:
        return n_eval, STATUS_DIVERGED, 0.0
    for k in range(NQ):
        qt[k] = qb[k] + hh4 * an[k]
        vt[k] = vb[k] + h2 * an[k]
    r = _project_ws(qt, vt, P, mode, 1e-14, q1, v1, pw)
    if r < 0.0:
        return n_eval, STATUS_PROJECTION, 0.0
    # The projection's last constraint evaluation was at q1: reuse its cos/sin.
    if not _index1_core(q1, v1, P, mode, pw[8], pw[9], a1, f1, ew):
        return n_eval, STATUS_SINGULAR, r
    return n_eval + 1, STATUS_OK, r


# --- flight --------------------------------------------------------------------------------
@_jit
def ballistic_shift(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    P: FloatArray,
    c0: FloatArray,
    v0: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """Translate the mechanism (H) so its COM sits on the closed-form ballistic path at ``dt``."""
    g = P[P_GRAV]
    mtot = P[P_MTOT]
    qs = q.copy()
    vs = v.copy()
    # cos/sin of each angle once (γ1..γ6 are not shifted; _term would recompute them per term).
    cq = np.empty(6)
    sq = np.empty(6)
    for k in range(6):
        cq[k] = math.cos(q[k])
        sq[k] = math.sin(q[k])
    cx = 0.0
    cz = 0.0
    for i in range(6):
        m = P[P_MASS + i]
        xi = 0.0
        zi = 0.0
        for k in range(6):
            ca = P[P_CA + 6 * i + k]
            sa = P[P_SA + 6 * i + k]
            xi += ca * cq[k] - sa * sq[k]
            zi += sa * cq[k] + ca * sq[k]
        cx += m * (q[6] + xi)
        cz += m * (q[7] + zi)
    qs[6] += c0[0] + v0[0] * dt - cx / mtot
    qs[7] += c0[1] + v0[1] * dt - 0.5 * g * dt * dt - cz / mtot
    vx = mtot * v[6]
    vz = mtot * v[7]
    for k in range(6):
        jx = 0.0
        jz = 0.0
        for i in range(6):
            ca = P[P_CA + 6 * i + k]
            sa = P[P_SA + 6 * i + k]
            m = P[P_MASS + i]
            jx -= m * (sa * cq[k] + ca * sq[k])
            jz += m * (ca * cq[k] - sa * sq[k])
        vx += jx * v[k]
        vz += jz * v[k]
    vs[6] += v0[0] - vx / mtot
    vs[7] += v0[1] - g * dt - vz / mtot
    return qs, vs


@_jit
def toe_height(q: FloatArray, P: FloatArray) -> float:
    """z of the toe (m)."""
    z = float(q[7])
    for k in range(6):
        z += _term(q[k], P, R_TOE, k)[1]
    return z


# --- one phase: steps, event detection and location ----------------------------------------
EV_LIFTOFF, EV_TILT, EV_TOE_DOWN, EV_SLIP, EV_STICK, EV_TOUCHDOWN, EV_TOE = 0, 1, 2, 3, 4, 5, 6
#: Event names by code. ``toe``: the flat foot's centre of pressure reaches the toe
#: (s1 = τ/Fn = the sole's length), monitored only when ``mode[5]`` is set.
EVENT_NAMES = ("liftoff", "tilt", "toe_down", "slip", "stick", "touchdown", "toe")
#: Most event functions one mode monitors (liftoff, tilt, toe, slip or stick).
N_EVENTS = 4

PHASE_EVENT = 0  #: a crossing was located; the last stored row is the record at the event
PHASE_TIMEOUT = 1  #: reached t_max; the last stored row is the final record
PHASE_FULL = 2  #: the output buffer is full; continue from its last row
PHASE_MAX_STEPS = 3
PHASE_NONFINITE = 4
PHASE_RESIDUAL = 5  #: the constraint residual exceeded its limit at the last stored row
PHASE_STEP_ERROR = 6  #: newmark_step_kernel failed; its status is returned in ``kind``

#: Integer settings of :func:`advance_phase` (``mode``): airborne, flat, stick, sigma, ballistic,
#: toe (monitor the flat foot's centre of pressure reaching the toe).
MODE_SIZE = 6
#: Float settings (``setting``): x_stick, h, t_max, mu_s, event_tol, iteration tol,
#: residual limit, the ballistic path (c0 (2), v0 (2), its start time), Newton refresh rate.
SET_SIZE = 13


@_jit_inline
def _event_functions(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    forces: FloatArray,
    P: FloatArray,
    mode: IntArray,
    mu_s: float,
    g: FloatArray,
    codes: IntArray,
) -> int:
    """Event functions (> 0 while the mode is valid) into ``g``, their codes into ``codes``."""
    airborne, flat, stick, sigma = mode[0], mode[1], mode[2], mode[3]
    if airborne:
        g[0] = min(q[7], toe_height(q, P))
        codes[0] = EV_TOUCHDOWN
        return 1
    g[0] = forces[0]
    codes[0] = EV_LIFTOFF
    n = 1
    if flat:
        g[n] = forces[2]
        codes[n] = EV_TILT
    else:
        g[n] = q[0]
        codes[n] = EV_TOE_DOWN
    n += 1
    if flat and mode[5]:
        # The centre of pressure reaches the toe: τ = (x_toe − xH) Fn, the toe's lead on H
        # being the sole's length while the foot is flat.
        lead = 0.0
        for k in range(6):
            lead += _term(q[k], P, R_TOE, k)[0]
        g[n] = lead * forces[0] - forces[2]
        codes[n] = EV_TOE
        n += 1
    if stick:
        g[n] = mu_s * forces[0] - abs(forces[1])
        codes[n] = EV_SLIP
        n += 1
    elif mu_s > 0.0 or P[P_MU_D] > 0.0:
        g[n] = sigma * v[6]
        codes[n] = EV_STICK
        n += 1
    return n


@_jit_inline
def _trial_step(  # noqa: PLR0917
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    guess: FloatArray,
    h: float,
    t_start: float,
    P: FloatArray,
    mode: IntArray,
    setting: FloatArray,
    max_iter: int,
    ns: NewtonState,
    ew: EvalWorkspace,
    pw: ProjWorkspace,
    nw: NewtonWorkspaceT,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int, int, float]:
    """A Newmark step, then the flight's ballistic translation when ``mode[4]`` is set.

    Returns (q₊, q̇₊, q̈₊, forces₊, evaluations, status, constraint residual at q₊).
    """
    q1 = np.empty(NQ)
    v1 = np.empty(NQ)
    a1 = np.empty(NQ)
    f1 = np.empty(3)
    step_mode = (mode[0], mode[1], mode[2], mode[3], setting[0])
    n_eval, status, r = newmark_step_kernel(
        q,
        v,
        a,
        guess,
        h,
        P,
        step_mode,
        setting[5],
        max_iter,
        setting[12],
        ns,
        ew,
        pw,
        nw,
        q1,
        v1,
        a1,
        f1,
    )
    if status == STATUS_OK and mode[4]:
        q1, v1 = ballistic_shift(q1, v1, P, setting[7:9], setting[9:11], t_start + h - setting[11])
        r = constraint_residual_max(q1, P, step_mode)
    return q1, v1, a1, f1, n_eval, status, r


@_jit_inline
def _extrapolate(a: FloatArray, hist: FloatArray, n_hist: int, s: float, out: FloatArray) -> None:
    """Newton start for a step of s × h: q̈ extrapolated from a and ``n_hist`` past steps.

    The Lagrange polynomial through q̈ at τ = 0, −1, −2, −3 (units of h, newest first),
    evaluated at τ = s; at s = 1 this is the main step's predictor.
    """
    if n_hist >= 3:
        w0 = (s + 1.0) * (s + 2.0) * (s + 3.0) / 6.0
        w1 = -s * (s + 2.0) * (s + 3.0) / 2.0
        w2 = s * (s + 1.0) * (s + 3.0) / 2.0
        w3 = -s * (s + 1.0) * (s + 2.0) / 6.0
        for k in range(NQ):
            out[k] = w0 * a[k] + w1 * hist[0, k] + w2 * hist[1, k] + w3 * hist[2, k]
    elif n_hist == 2:
        w0 = (s + 1.0) * (s + 2.0) / 2.0
        w1 = -s * (s + 2.0)
        w2 = s * (s + 1.0) / 2.0
        for k in range(NQ):
            out[k] = w0 * a[k] + w1 * hist[0, k] + w2 * hist[1, k]
    elif n_hist == 1:
        for k in range(NQ):
            out[k] = (1.0 + s) * a[k] - s * hist[0, k]
    else:
        for k in range(NQ):
            out[k] = a[k]


@_jit
def advance_phase(  # noqa: PLR0917
    t0: float,
    q0: FloatArray,
    v0: FloatArray,
    a0: FloatArray,
    f0: FloatArray,
    hist: FloatArray,
    n_hist: int,
    P: FloatArray,
    mode: IntArray,
    setting: FloatArray,
    max_iter: int,
    max_steps: int,
    ns: NewtonState,
    T: FloatArray,
    Q: FloatArray,
    V: FloatArray,
    A: FloatArray,
    Fo: FloatArray,
    stats: FloatArray,
) -> tuple[int, int, int, int]:
    """Step one contact mode from (t0, q0, q̇0, q̈0, forces0) until a mode event.

    Accepted steps go into rows of T, Q, V, A, Fo (the start record is not stored). On a
    crossing the earliest event is located by Illinois regula falsi on the step size, to
    ``setting[4]`` seconds, and its record is stored last. ``hist`` (rows ≤ 3) holds q̈ of the
    ``n_hist`` (0 to its rows) steps before the start, newest first, for the Newton predictor
    (linear, quadratic or cubic extrapolation), and is updated in place. Returns (rows stored, status, event code or step
    status, the new ``n_hist``). ``stats`` accumulates [evaluations, steps, max residual, event re-steps].
    """
    h = setting[1]
    t_max = setting[2]
    mu_s = setting[3]
    ev_tol = setting[4]
    res_limit = setting[6]
    cap = T.shape[0]
    g_prev = np.empty(N_EVENTS)
    codes = np.empty(N_EVENTS, dtype=np.int64)
    g_new = np.empty(N_EVENTS)
    codes_new = np.empty(N_EVENTS, dtype=np.int64)
    g_try = np.empty(N_EVENTS)
    codes_try = np.empty(N_EVENTS, dtype=np.int64)
    n_ev = _event_functions(q0, v0, f0, P, mode, mu_s, g_prev, codes)
    t = t0
    q = q0.copy()
    v = v0.copy()
    a = a0.copy()
    guess = np.empty(NQ)
    ew = _eval_ws()
    pw = _proj_ws()
    nw = _newton_ws()
    n_hist_max = hist.shape[0]
    n = 0
    for _ in range(max_steps):
        if t >= t_max:
            return n, PHASE_TIMEOUT, 0, n_hist
        if n >= cap - 1:
            return n, PHASE_FULL, 0, n_hist
        for k in range(NQ):
            if n_hist >= 3:
                guess[k] = 4.0 * a[k] - 6.0 * hist[0, k] + 4.0 * hist[1, k] - hist[2, k]
            elif n_hist == 2:
                guess[k] = 3.0 * (a[k] - hist[0, k]) + hist[1, k]
            elif n_hist == 1:
                guess[k] = 2.0 * a[k] - hist[0, k]
            else:
                guess[k] = a[k]
        q1, v1, a1, f1, n_eval, status, r = _trial_step(
            q, v, a, guess, h, t, P, mode, setting, max_iter, ns, ew, pw, nw
        )
        stats[0] += n_eval
        stats[1] += 1.0
        if status != STATUS_OK:
            return n, PHASE_STEP_ERROR, status, n_hist
        finite = True
        for k in range(NQ):
            if not (math.isfinite(q1[k]) and math.isfinite(v1[k])):
                finite = False
        if not finite:
            return n, PHASE_NONFINITE, 0, n_hist
        _event_functions(q1, v1, f1, P, mode, mu_s, g_new, codes_new)
        any_cross = False
        for i in range(n_ev):
            if g_prev[i] > 0.0 and g_new[i] < 0.0:
                any_cross = True
        if any_cross:
            best_h = h
            best_kind = -1
            best_is_new = True
            bq, bv, ba, bf, br = q1, v1, a1, f1, r
            for i in range(n_ev):
                if not (g_prev[i] > 0.0 and g_new[i] < 0.0):
                    continue
                if best_kind < 0:
                    best_kind = codes[i]
                lo = 0.0
                hi = h
                g_lo = g_prev[i]
                g_hi = g_new[i]
                hq, hv, ha, hf, hr = q1, v1, a1, f1, r
                side = 0
                while hi - lo > ev_tol:
                    hs = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
                    if not lo < hs < hi:
                        hs = 0.5 * (lo + hi)
                    _extrapolate(a, hist, n_hist, hs / h, guess)
                    tq, tv, ta, tf, n_eval, status, tr = _trial_step(
                        q, v, a, guess, hs, t, P, mode, setting, max_iter, ns, ew, pw, nw
                    )
                    stats[0] += n_eval
                    stats[3] += 1.0
                    if status != STATUS_OK:
                        return n, PHASE_STEP_ERROR, status, n_hist
                    _event_functions(tq, tv, tf, P, mode, mu_s, g_try, codes_try)
                    gv = g_try[i]
                    if gv < 0.0:
                        hi, g_hi = hs, gv
                        hq, hv, ha, hf, hr = tq, tv, ta, tf, tr
                        if side == -1:
                            g_lo *= 0.5
                        side = -1
                    else:
                        lo, g_lo = hs, gv
                        if side == 1:
                            g_hi *= 0.5
                        side = 1
                    if gv == 0.0 or abs(gv) < 1e-13:
                        hi = hs
                        hq, hv, ha, hf, hr = tq, tv, ta, tf, tr
                        break
                close = abs(hi - best_h) <= 1e-9 * max(abs(hi), abs(best_h))
                if hi < best_h or (close and best_is_new):
                    best_h, best_kind, best_is_new = hi, codes[i], False
                    bq, bv, ba, bf, br = hq, hv, ha, hf, hr
            T[n] = t + best_h
            Q[n] = bq
            V[n] = bv
            A[n] = ba
            Fo[n] = bf
            stats[2] = max(stats[2], br)
            n += 1
            if not br <= res_limit:
                return n, PHASE_RESIDUAL, 0, 0
            return n, PHASE_EVENT, best_kind, 0
        for k in range(NQ):
            for j in range(n_hist_max - 1, 0, -1):
                hist[j, k] = hist[j - 1, k]
            hist[0, k] = a[k]
        n_hist = min(n_hist + 1, n_hist_max)
        t = t + h
        q, v, a = q1, v1, a1
        T[n] = t
        Q[n] = q1
        V[n] = v1
        A[n] = a1
        Fo[n] = f1
        n += 1
        stats[2] = max(stats[2], r)
        if not r <= res_limit:
            return n, PHASE_RESIDUAL, 0, n_hist
        for i in range(n_ev):
            g_prev[i] = g_new[i]
    return n, PHASE_MAX_STEPS, 0, n_hist
