"""The index-1 equations of motion of the hopper with unilateral ground contact (paper §3-4).

The paper's Lagrange equations with multipliers, differentiated twice (index reduction):

    [ M    −Cᵀ − f ] [ q̈ ]   [ Q ]
    [ C     0      ] [ λ ] = [ γ ]

``C`` stacks the loop closure Φq (2 rows), the gear rows Ψq (2 rows) and the ground rows of
the contact mode: zH = 0 (multiplier Fn, N), xH = s0 fixed while sticking (Ft, N) and γ1 = 0
while the foot is flat (τ, N·m, the moment of the normal-force distribution about H, so that
s1 = τ/Fn, the centre of pressure ahead of the heel H). While sliding, friction Ft = −σ μd Fn enters through the column ``f`` coupled to
Fn, which makes the matrix unsymmetric. ``Q`` holds gravity, the springs and the
velocity-product terms; ``γ`` the velocity-product terms of Φ̈ = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics import kernel
from hopper_core.errors import ConfigError, DynamicsError
from hopper_core.mechanism.linkage import (
    FLAT_FOOT_ANGLE,
    N_HOT,
    NQ,
    ROW_B,
    ROW_LOOP,
    ROW_P,
    Linkage,
)

__all__ = [
    "ContactMode",
    "GroundForces",
    "HopperDynamics",
    "index1_rhs",
]

FloatArray = npt.NDArray[np.float64]

IX_G1, IX_X, IX_Z = 0, 6, 7


@dataclass(frozen=True)
class ContactMode:
    """Which ground constraints hold.

    ``airborne``: no contact. ``flat``: foot flat (γ1 = 0), else tilting about the heel H.
    ``stick``: H held at ``x_stick_m``, else sliding in direction ``sigma`` (+1 forward).
    ``toe``: the foot pivots on its toe (the contact is the toe, not H; ``flat`` False): the
    takeoff's toe pivot, stepped by :func:`hopper_core.dynamics.toe_stance.run_stance`, never
    by the compiled index-1 kernel (which knows only H's rows).
    """

    airborne: bool
    flat: bool = True
    stick: bool = True
    sigma: int = 0
    x_stick_m: float = 0.0
    toe: bool = False

    @property
    def name(self) -> str:
        """Short label, e.g. ``flat-stick``, ``tilt-slide-``, ``flight``."""
        if self.airborne:
            return "flight"
        slide = "stick" if self.stick else ("slide+" if self.sigma > 0 else "slide-")
        if self.toe:
            return "toe-" + slide
        return ("flat-" if self.flat else "tilt-") + slide

    @property
    def code(self) -> kernel.Mode:
        """The mode as the compiled kernels take it: (airborne, flat, stick, sigma, x_stick)."""
        return (
            int(self.airborne),
            int(self.flat),
            int(self.stick),
            int(self.sigma),
            float(self.x_stick_m),
        )

    def ground_rows(self) -> tuple[int, ...]:
        """Coordinate indices held by the ground, in multiplier order (zH, xH, γ1)."""
        if self.airborne:
            return ()
        rows = [IX_Z]
        if self.stick:
            rows.append(IX_X)
        if self.flat:
            rows.append(IX_G1)
        return tuple(rows)

    def ground_targets(self) -> FloatArray:
        """Values the ground rows hold (m, m, rad)."""
        table = {IX_Z: 0.0, IX_X: self.x_stick_m, IX_G1: FLAT_FOOT_ANGLE}
        return np.array([table[i] for i in self.ground_rows()])


FLIGHT = ContactMode(airborne=True)


def _floats(x: FloatArray) -> FloatArray:
    """``x`` as the float64 array the compiled kernels take (no copy if it is one)."""
    return np.asarray(x, dtype=np.float64)


@dataclass(frozen=True)
class GroundForces:
    """Ground reaction on the foot: normal Fn (N, up), tangential Ft (N, +x), moment τ (N·m)."""

    normal_n: float
    tangential_n: float
    moment_nm: float

    @property
    def s1_m(self) -> float:
        """Where the normal force acts, measured forward from the heel H (m); 0 without contact."""
        return self.moment_nm / self.normal_n if self.normal_n > 0.0 else 0.0


class HopperDynamics:
    """The hopper's index-1 equations for one charge state, gravity and friction pair.

    ``solve(q, v, mode)`` returns (q̈, [Fn, Ft, τ]) and is the hot path of every integrator
    (and of the SciPy reference): one call of the fused compiled kernel
    (:mod:`hopper_core.dynamics.kernel`). ``solve_numpy`` is the same equations written
    readably in numpy, kept as the reference the kernel is tested against.
    """

    def __init__(
        self,
        linkage: Linkage,
        gravity_mps2: float = EARTH_GRAVITY_MPS2,
        mu_s: float = DEFAULT_MU_S,
        mu_d: float = DEFAULT_MU_D,
    ) -> None:
        if not (math.isfinite(gravity_mps2) and gravity_mps2 >= 0.0):
            raise ConfigError(f"gravity must be finite and >= 0 m/s^2, got {gravity_mps2!r}")
        if not (0.0 <= mu_d <= mu_s) or not math.isfinite(mu_s):
            raise ConfigError(f"need 0 <= mu_d <= mu_s, got mu_s={mu_s!r}, mu_d={mu_d!r}")
        self.linkage = linkage
        self.gravity = float(gravity_mps2)
        self.mu_s = float(mu_s)
        self.mu_d = float(mu_d)
        self._amp = linkage.amp[:N_HOT].copy()
        self._phase = linkage.phase[:N_HOT].copy()
        self._m = linkage.mass.copy()
        self._mtot = linkage.total_mass
        self._idiag = np.zeros(NQ)
        self._idiag[:6] = linkage.inertia
        self._gear = linkage.gear_rows
        self._k = linkage.spring_k_npm
        self._l0 = linkage.spring_l0_m
        self._rows_cache: dict[tuple[int, ...], FloatArray] = {}
        #: Every parameter of the fused kernels, packed once (layout in ``kernel.P_*``).
        self.packed: FloatArray = kernel.pack_parameters(
            linkage.amp,
            linkage.phase,
            linkage.mass,
            linkage.inertia,
            linkage.gear_rows,
            linkage.gear_rhs,
            self._k,
            self._l0,
            self.gravity,
            self.mu_d,
        )

    # --- the hot path ----------------------------------------------------------------------
    def _ground_matrix(self, rows: tuple[int, ...]) -> FloatArray:
        mat = self._rows_cache.get(rows)
        if mat is None:
            mat = np.zeros((len(rows), NQ))
            for i, r in enumerate(rows):
                mat[i, r] = 1.0
            self._rows_cache[rows] = mat
        return mat

    def solve(
        self, q: FloatArray, v: FloatArray, mode: ContactMode
    ) -> tuple[FloatArray, FloatArray]:
        """Accelerations q̈ (8) and ground forces [Fn, Ft, τ] (N, N, N·m) at (q, v)."""
        acc, forces, ok = kernel.index1(_floats(q), _floats(v), self.packed, mode.code)
        if not ok:
            raise DynamicsError(f"singular index-1 system in mode {mode.name}")
        return acc, forces

    def solve_numpy(
        self, q: FloatArray, v: FloatArray, mode: ContactMode
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`solve` written in plain numpy: the readable reference of the kernel."""
        sol = self._solve_full_numpy(q, v, mode)
        rows = mode.ground_rows()
        forces = np.zeros(3)
        if rows:
            lam = sol[NQ + 4 :]
            forces[0] = lam[0]
            if mode.stick:
                forces[1] = lam[1]
            else:
                forces[1] = -mode.sigma * self.mu_d * lam[0]
            if mode.flat:
                forces[2] = lam[-1]
        acc: FloatArray = np.asarray(sol[:NQ], dtype=np.float64)
        return acc, forces

    def internal_multipliers(self, q: FloatArray, v: FloatArray, mode: ContactMode) -> FloatArray:
        """[λ1, λ2, ρ1, ρ2]: loop-closure forces (N) and the gear torques (N·m).

        ρ1 is the torque the mesh 2'-6' puts on bar 2 (and i1·ρ1 on bar 6), ρ2 the torque of
        the mesh 3'-5' on bar 3 (and i2·ρ2 on bar 5), from the rows of Ψ (generalized force
        Cᵀλ); numpy, off the hot path (design checks).
        """
        return np.asarray(self._solve_full_numpy(q, v, mode)[NQ : NQ + 4], dtype=np.float64)

    def _solve_full_numpy(self, q: FloatArray, v: FloatArray, mode: ContactMode) -> FloatArray:
        ang = q[:6] + self._phase
        C = self._amp * np.cos(ang)
        S = self._amp * np.sin(ang)
        w2 = v[:6] * v[:6]
        m = self._m
        Sb = S[:6]
        Cb = C[:6]
        mS = Sb * m[:, None]
        mC = Cb * m[:, None]
        rows = mode.ground_rows()
        ng = len(rows)
        n = NQ + 4 + ng
        K = np.zeros((n, n))
        # Mass matrix: Σ m (Jxᵀ Jx + Jzᵀ Jz) + I, with Jx = [−S, 1, 0], Jz = [C, 0, 1].
        K[:6, :6] = Sb.T @ mS + Cb.T @ mC
        K[:NQ, :NQ] += np.diag(self._idiag)
        colx = -mS.sum(axis=0)
        colz = mC.sum(axis=0)
        K[:6, 6] = colx
        K[6, :6] = colx
        K[:6, 7] = colz
        K[7, :6] = colz
        K[6, 6] = K[7, 7] = self._mtot
        # Velocity-product accelerations of the COMs: b = −Σ_k (C, S)[:, k] γ̇_k².
        bx = -(Cb @ w2)
        bz = -(Sb @ w2)
        mbx = m * bx
        mbz = m * bz
        rhs = np.zeros(n)
        g = self.gravity
        rhs[:6] = -(Sb.T @ (-mbx) + Cb.T @ mbz) - g * colz
        rhs[6] = -mbx.sum()
        rhs[7] = -mbz.sum() - g * self._mtot
        # Springs between B and P.
        dx = C[ROW_B].sum() - C[ROW_P].sum()
        dz = S[ROW_B].sum() - S[ROW_P].sum()
        length = math.sqrt(dx * dx + dz * dz)
        stretch = length - self._l0
        if stretch > 0.0:
            force = self._k * stretch
            dL = (dx * (S[ROW_P] - S[ROW_B]) + dz * (C[ROW_B] - C[ROW_P])) / length
            rhs[:6] -= force * dL
        # Constraint rows: loop closure, gears, ground.
        SL = S[ROW_LOOP]
        CL = C[ROW_LOOP]
        K[NQ, :6] = -SL
        K[NQ + 1, :6] = CL
        K[NQ + 2 : NQ + 4, :NQ] = self._gear
        rhs[NQ] = CL @ w2
        rhs[NQ + 1] = SL @ w2
        for i, r in enumerate(rows):
            K[NQ + 4 + i, r] = 1.0
        K[:NQ, NQ:] = -K[NQ:, :NQ].T
        if not mode.airborne and not mode.stick:
            # Sliding friction Ft = −σ μd Fn on the xH equation, Fn being the zH multiplier.
            K[IX_X, NQ + 4] += mode.sigma * self.mu_d
        try:
            sol = np.asarray(np.linalg.solve(K, rhs), dtype=np.float64)
        except np.linalg.LinAlgError as e:
            raise DynamicsError(f"singular index-1 system in mode {mode.name}") from e
        return sol

    # --- constraints and projection --------------------------------------------------------
    def constraint_matrix(self, q: FloatArray, mode: ContactMode) -> FloatArray:
        """All active constraint rows [Φq; Ψq; ground], shape (4 + ng, 8)."""
        rows = mode.ground_rows()
        return np.vstack([self.linkage.internal_jacobian(q), self._ground_matrix(rows)])

    def constraint_residual(self, q: FloatArray, mode: ContactMode) -> FloatArray:
        """[Φ, Ψ, ground − target] (m and rad)."""
        rows = mode.ground_rows()
        ground = q[list(rows)] - mode.ground_targets() if rows else np.zeros(0)
        return np.concatenate([self.linkage.internal_residual(q), ground])

    def project(
        self, q: FloatArray, v: FloatArray, mode: ContactMode, tol: float = 1e-14
    ) -> tuple[FloatArray, FloatArray]:
        """Project positions onto Φ = Ψ = ground = 0 and velocities onto their derivative."""
        qp, vp, r = kernel.project_kernel(_floats(q), _floats(v), self.packed, mode.code, tol)
        if r < 0.0:
            raise DynamicsError("position projection did not converge")
        return qp, vp

    def residual_max(self, q: FloatArray, mode: ContactMode) -> float:
        """max |:meth:`constraint_residual`| (m and rad), compiled."""
        return float(kernel.constraint_residual_max(_floats(q), self.packed, mode.code))

    def project_numpy(
        self, q: FloatArray, v: FloatArray, mode: ContactMode, tol: float = 1e-14
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`project` in plain numpy (the reference of the compiled projection)."""
        qp = q.copy()
        for _ in range(8):
            r = self.constraint_residual(qp, mode)
            if float(np.max(np.abs(r))) <= tol:
                break
            Cm = self.constraint_matrix(qp, mode)
            qp -= Cm.T @ np.linalg.solve(Cm @ Cm.T, r)
        else:
            r = self.constraint_residual(qp, mode)
            if float(np.max(np.abs(r))) > 1e-9:
                raise DynamicsError("position projection did not converge")
        Cm = self.constraint_matrix(qp, mode)
        vp = v - Cm.T @ np.linalg.solve(Cm @ Cm.T, Cm @ v)
        return qp, vp

    # --- energy and derived quantities -----------------------------------------------------
    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """M(q), shape (8, 8)."""
        Jx, Jz = self.linkage.body_jacobians(q)
        m = self._m[:, None]
        return Jx.T @ (m * Jx) + Jz.T @ (m * Jz) + np.diag(self._idiag)

    def energy(self, q: FloatArray, v: FloatArray) -> tuple[float, float, float]:
        """Kinetic, gravitational and spring energy (J); gravity's zero at z = 0."""
        kinetic = 0.5 * float(v @ self.mass_matrix(q) @ v)
        grav = self.gravity * self._mtot * float(self.linkage.com(q)[1])
        return kinetic, grav, self.linkage.spring_energy(q)

    def impact(
        self, q: FloatArray, v: FloatArray, extra_rows: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Plastic impact: v⁺ with M (v⁺ − v⁻) = Cᵀ Λ and [Φq; Ψq; extra] v⁺ = 0.

        Returns (v⁺, Λ of the extra rows) — impulses in N·s (or N·m·s).
        """
        M = self.mass_matrix(q)
        Cm = np.vstack([self.linkage.internal_jacobian(q), extra_rows])
        nc = Cm.shape[0]
        K = np.zeros((NQ + nc, NQ + nc))
        K[:NQ, :NQ] = M
        K[:NQ, NQ:] = -Cm.T
        K[NQ:, :NQ] = Cm
        rhs = np.concatenate([M @ v, np.zeros(nc)])
        sol = np.linalg.solve(K, rhs)
        return sol[:NQ], sol[NQ + 4 :]

    def strike(
        self, q: FloatArray, v: FloatArray, Jc: FloatArray
    ) -> tuple[FloatArray, float, float, bool]:
        """A point's strike on the ground (``Jc``: its Jacobian, rows x, z): plastic in the
        normal, sticking if the impulse lies inside the static cone, else sliding at μd against
        the point's velocity. Returns (v⁺, normal and tangential impulse (N·s), slid); the
        takeoff's foot strikes and the landing's outline strikes both come here."""
        v_plus, imp = self.impact(q, v, Jc)
        pt, pn = float(imp[0]), float(imp[1])
        if not abs(pt) > self.mu_s * pn:
            return v_plus, pn, pt, False
        sigma = 1.0 if float(Jc[0] @ v) > 0.0 else -1.0
        M = self.mass_matrix(q)
        Ci = self.linkage.internal_jacobian(q)
        n = NQ + 5
        K = np.zeros((n, n))
        K[:NQ, :NQ] = M
        K[:NQ, NQ : NQ + 4] = -Ci.T
        K[:NQ, NQ + 4] = -(Jc[1] - sigma * self.mu_d * Jc[0])
        K[NQ : NQ + 4, :NQ] = Ci
        K[NQ + 4, :NQ] = Jc[1]
        sol = np.linalg.solve(K, np.concatenate([M @ v, np.zeros(5)]))
        pn = float(sol[-1])
        return sol[:NQ], pn, -sigma * self.mu_d * pn, True


def index1_rhs(t: float, x: FloatArray, u: ContactMode, params: HopperDynamics) -> FloatArray:
    """The ``f(t, x, u, params)`` contract: x = [q, q̇] (16), u the contact mode; returns ẋ."""
    del t  # autonomous
    q = x[:NQ]
    v = x[NQ:]
    a, _ = params.solve(q, v, u)
    out = np.empty(2 * NQ)
    out[:NQ] = v
    out[NQ:] = a
    return out
