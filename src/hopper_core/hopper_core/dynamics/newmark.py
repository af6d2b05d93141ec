"""Newmark-β (α = 0.5, β = 0.25) on the index-1 equations, with projection and events.

The paper's "immediate integration": average-acceleration Newmark,

    q₊ = q + h q̇ + h²/4 (q̈ + q̈₊),   q̇₊ = q̇ + h/2 (q̈ + q̈₊),   q̈₊ = a(q₊, q̇₊),

solved for q̈₊ by modified Newton with reused Jacobians (fixed-point iteration, used before,
fails to converge at flight steps of 2 ms). The stepping, event detection and location of each
contact mode run compiled in :func:`kernel.advance_phase`; transitions run here. Index-3 Newmark on the same problem oscillates and diverges, so after every step the
positions are projected back onto Φ = Ψ = ground = 0 and the velocities onto the tangent
space. Contact-mode changes are events: their functions are monitored at every step end and
the step is shortened by regula falsi (Illinois) until the crossing is located to ``event_tol_s``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hopper_core.dynamics import kernel
from hopper_core.dynamics.model import FLIGHT, IX_G1, IX_X, IX_Z, ContactMode, HopperDynamics
from hopper_core.errors import DivergenceError, DynamicsError
from hopper_core.mechanism.linkage import FLAT_FOOT_ANGLE, NQ, ROW_TOE

__all__ = [
    "BallisticPath",
    "EventRecord",
    "IntegratorOptions",
    "NewtonWorkspace",
    "StepRecord",
    "Trajectory",
    "event_values",
    "newmark_step",
    "run_phase",
    "select_mode",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class IntegratorOptions:
    """Step size (s), iteration tolerance (relative on q̈), event tolerance (s), limits.

    ``newton_refresh_theta``: the modified Newton iteration recomputes its reused Jacobians
    when its measured contraction rate exceeds this.

    ``toe_pivot``: monitor the flat foot's centre of pressure reaching the toe (event
    ``toe``), where :func:`hopper_core.dynamics.hop.simulate_takeoff` lets the foot pivot on
    its toe. False is the model before it (the flat foot held flat whatever its centre of
    pressure, which then runs past the toe at charges 0.1-0.825): kept for comparison.
    """

    step_s: float = 2.5e-4
    # The legs leave the ground swinging at ~50 rad/s: touchdown (landing x) converges to
    # 1e-5 m only at 62.5 us; 1 ms steps are stable but land 82 mm short (docs/dynamics.md).
    flight_step_s: float = 6.25e-5
    iteration_tol: float = 1e-12
    max_iterations: int = 40
    event_tol_s: float = 1e-11
    max_steps: int = 200_000
    residual_limit: float = 1e-8
    newton_refresh_theta: float = 1e-2
    toe_pivot: bool = True


@dataclass
class StepRecord:
    """State at one step end: time (s), q, q̇, q̈, [Fn, Ft, τ] and the mode."""

    t: float
    q: FloatArray
    v: FloatArray
    a: FloatArray
    forces: FloatArray
    mode: ContactMode


@dataclass(frozen=True)
class EventRecord:
    """A located mode change: time (s), kind, modes before and after."""

    t: float
    kind: str
    before: str
    after: str


@dataclass(frozen=True)
class BallisticPath:
    """The flight COM's closed form: c(t) = c0 + v0 (t − t0) + ½ g (t − t0)², g = (0, −g)."""

    c0: FloatArray
    v0: FloatArray
    t0: float


class Trajectory:
    """Accepted steps of one phase (stored as arrays), its events and the largest residual.

    Rows are the start record, every accepted step, each located event record and the record
    after each transition, in time order. ``steps`` builds :class:`StepRecord` objects on
    demand; the array properties are what the hot paths use.
    """

    def __init__(self) -> None:
        self.events: list[EventRecord] = []
        self.residual_max = 0.0
        self.iterations = 0
        self.evaluations = 0
        self.event_steps = 0
        self._chunks: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] = []
        self._chunk_modes: list[ContactMode] = []
        self._cache: tuple[FloatArray, ...] | None = None
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def append(self, rec: StepRecord) -> None:
        """Add one record."""
        self.extend(
            np.array([rec.t]),
            rec.q[None, :],
            rec.v[None, :],
            rec.a[None, :],
            rec.forces[None, :],
            rec.mode,
        )

    def extend(  # noqa: PLR0917
        self,
        t: FloatArray,
        q: FloatArray,
        v: FloatArray,
        a: FloatArray,
        forces: FloatArray,
        mode: ContactMode,
    ) -> None:
        """Add rows (copied) that share one contact mode."""
        self._chunks.append((t.copy(), q.copy(), v.copy(), a.copy(), forces.copy()))
        self._chunk_modes.append(mode)
        self._n += len(t)
        self._cache = None

    def _arrays(self) -> tuple[FloatArray, ...]:
        if self._cache is None:
            if self._chunks:
                self._cache = tuple(np.concatenate([c[i] for c in self._chunks]) for i in range(5))
            else:
                self._cache = (np.zeros(0), *(np.zeros((0, n)) for n in (NQ, NQ, NQ, 3)))
        return self._cache

    @property
    def t(self) -> FloatArray:
        """Times (s), shape (n,)."""
        return self._arrays()[0]

    @property
    def q(self) -> FloatArray:
        """Coordinates, shape (n, 8)."""
        return self._arrays()[1]

    @property
    def v(self) -> FloatArray:
        """Velocities, shape (n, 8)."""
        return self._arrays()[2]

    @property
    def a(self) -> FloatArray:
        """Accelerations, shape (n, 8)."""
        return self._arrays()[3]

    @property
    def forces(self) -> FloatArray:
        """Ground forces [Fn, Ft, τ] (N, N, N·m), shape (n, 3)."""
        return self._arrays()[4]

    @property
    def modes(self) -> list[ContactMode]:
        """The contact mode of each row."""
        out: list[ContactMode] = []
        for chunk, mode in zip(self._chunks, self._chunk_modes, strict=True):
            out += [mode] * len(chunk[0])
        return out

    @property
    def steps(self) -> list[StepRecord]:
        """Every row as a :class:`StepRecord` (built on demand)."""
        t, q, v, a, f = self._arrays()
        return [
            StepRecord(float(t[i]), q[i], v[i], a[i], f[i], m) for i, m in enumerate(self.modes)
        ]


class NewtonWorkspace:
    """The reused state of the modified Newton iteration of one phase (see ``kernel``).

    Holds ∂a/∂q, ∂a/∂q̇, the LU of the iteration matrix and counters; a fresh workspace
    computes its Jacobians on first use. Statistics: ``refreshes`` (Jacobian evaluations),
    ``iterations`` (Newton iterations summed over steps).
    """

    def __init__(self) -> None:
        self.jq: FloatArray = np.zeros((NQ, NQ))
        self.jv: FloatArray = np.zeros((NQ, NQ))
        self.lu: FloatArray = np.zeros((NQ, NQ))
        self.piv: npt.NDArray[np.int64] = np.zeros(NQ, dtype=np.int64)
        self.meta: FloatArray = np.zeros(kernel.NEWTON_META)
        #: The five arrays as the one argument the kernels take them in.
        self.state: kernel.NewtonState = (self.jq, self.jv, self.lu, self.piv, self.meta)

    @property
    def refreshes(self) -> int:
        """How many times the Jacobians were (re)computed."""
        return int(self.meta[kernel.M_REFRESH])

    @property
    def iterations(self) -> int:
        """Newton iterations so far (all steps)."""
        return int(self.meta[kernel.M_ITER])


def newmark_step(  # noqa: PLR0917
    dyn: HopperDynamics,
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    h: float,
    mode: ContactMode,
    options: IntegratorOptions,
    a_guess: FloatArray | None = None,
    workspace: NewtonWorkspace | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """One Newmark step of size ``h``: returns (q₊, q̇₊, q̈₊, forces₊, evaluations).

    The implicit equation for q̈₊ is solved by modified Newton to ``options.iteration_tol``
    (relative on q̈), with the Jacobians of ``workspace`` reused (a fresh one if ``None``).
    Evaluations count every index-1 solve, including the 12 of each Jacobian refresh.
    """
    ws = workspace if workspace is not None else NewtonWorkspace()
    q1, v1, a1, f1 = np.empty(NQ), np.empty(NQ), np.empty(NQ), np.empty(3)
    n_eval, status, _ = kernel.newmark_step_kernel(
        q,
        v,
        a,
        a if a_guess is None else a_guess,
        float(h),
        dyn.packed,
        mode.code,
        options.iteration_tol,
        options.max_iterations,
        options.newton_refresh_theta,
        ws.state,
        kernel._eval_ws(),
        kernel._proj_ws(),
        kernel._newton_ws(),
        q1,
        v1,
        a1,
        f1,
    )
    if status == kernel.STATUS_DIVERGED:
        raise DivergenceError(f"Newmark iteration did not converge (h={h:g} s, {mode.name})")
    if status == kernel.STATUS_PROJECTION:
        raise DynamicsError("position projection did not converge")
    if status != kernel.STATUS_OK:
        raise DynamicsError(f"singular index-1 system in mode {mode.name}")
    return q1, v1, a1, f1, int(n_eval)


def event_values(dyn: HopperDynamics, rec: StepRecord) -> dict[str, float]:
    """Event functions of the record's mode; each is > 0 while the mode is valid."""
    mode = rec.mode
    if mode.airborne:
        toe_z = float(kernel.toe_height(rec.q, dyn.packed))
        return {"touchdown": min(float(rec.q[IX_Z]), toe_z)}
    fn, ft, tau = (float(x) for x in rec.forces)
    out = {"liftoff": fn}
    if mode.flat:
        out["tilt"] = tau
    else:
        out["toe_down"] = float(rec.q[IX_G1]) - FLAT_FOOT_ANGLE
    if mode.stick:
        out["slip"] = dyn.mu_s * fn - abs(ft)
    elif dyn.mu_s > 0.0 or dyn.mu_d > 0.0:
        out["stick"] = mode.sigma * float(rec.v[IX_X])
    return out


def _with(mode: ContactMode, **changes: object) -> ContactMode:
    data: dict[str, object] = {
        "airborne": mode.airborne,
        "flat": mode.flat,
        "stick": mode.stick,
        "sigma": mode.sigma,
        "x_stick_m": mode.x_stick_m,
    }
    data.update(changes)
    return ContactMode(**data)  # type: ignore[arg-type]


def select_mode(
    dyn: HopperDynamics,
    q: FloatArray,
    v: FloatArray,
    proposal: ContactMode,
    frozen: set[str] | None = None,
) -> ContactMode:
    """The consistent contact mode nearest ``proposal`` at (q, q̇) (Coulomb + unilateral)."""
    mode = proposal
    # A flag flipped once is not flipped back: at an event both sides are consistent to
    # round-off and re-testing them would cycle.
    flipped: set[str] = set(frozen or ())
    for _ in range(8):
        if mode.airborne:
            return mode
        if mode.stick:
            mode = _with(mode, x_stick_m=float(q[IX_X]), sigma=0)
        a, f = dyn.solve(q, v, mode)
        fn, ft, tau = (float(x) for x in f)
        if fn < 0.0:
            mode = FLIGHT
            continue
        if "flat" not in flipped:
            if mode.flat and tau < 0.0:
                mode = _with(mode, flat=False)
                flipped.add("flat")
                continue
            if not mode.flat and float(q[IX_G1]) <= FLAT_FOOT_ANGLE and a[IX_G1] < 0.0:
                mode = _with(mode, flat=True)
                flipped.add("flat")
                continue
        if "stick" not in flipped:
            if mode.stick and abs(ft) > dyn.mu_s * fn:
                mode = _with(mode, stick=False, sigma=-1 if ft > 0.0 else 1)
                flipped.add("stick")
                continue
            if not mode.stick and mode.sigma * float(v[IX_X]) <= 0.0:
                # At rest tangentially: sticking wins if the static bound holds.
                trial = _with(mode, stick=True, sigma=0, x_stick_m=float(q[IX_X]))
                _, ft_trial = dyn.solve(q, v, trial)
                flipped.add("stick")
                if abs(float(ft_trial[1])) <= dyn.mu_s * float(ft_trial[0]):
                    mode = trial
                    continue
                sigma = -1 if ft_trial[1] > 0.0 else 1
                if sigma != mode.sigma:
                    mode = _with(mode, sigma=sigma)
                    continue
        return mode
    raise DynamicsError(f"no consistent contact mode near {proposal.name}")


def _transition(dyn: HopperDynamics, rec: StepRecord, kind: str) -> tuple[ContactMode, FloatArray]:
    """The mode after event ``kind`` and the velocities after any impact."""
    mode = rec.mode
    v = rec.v
    if kind == "liftoff":
        return FLIGHT, v
    if kind == "tilt":
        return select_mode(dyn, rec.q, v, _with(mode, flat=False), frozen={"flat"}), v
    if kind == "slip":
        sigma = -1 if rec.forces[1] > 0.0 else 1
        proposal = _with(mode, stick=False, sigma=sigma)
        return select_mode(dyn, rec.q, v, proposal, frozen={"stick"}), v
    if kind == "stick":
        return select_mode(dyn, rec.q, v, _with(mode, stick=True, sigma=0)), v
    if kind == "toe_down":
        flat = _with(mode, flat=True)
        rows = np.zeros((1, NQ))
        rows[0, IX_G1] = 1.0
        held = [IX_Z] + ([IX_X] if mode.stick else [])
        extra = np.zeros((len(held), NQ))
        for i, r in enumerate(held):
            extra[i, r] = 1.0
        v_plus, _ = dyn.impact(rec.q, v, np.vstack([extra, rows]))
        return select_mode(dyn, rec.q, v_plus, flat, frozen={"flat"}), v_plus
    if kind == "toe":
        raise DynamicsError(
            "the centre of pressure reached the toe: the toe pivot is the takeoff's "
            "(hop.simulate_takeoff stops on this event)"
        )
    raise DynamicsError(f"unknown event {kind!r}")


_BUFFER_ROWS = 4096


def _past_toe(dyn: HopperDynamics, rec: StepRecord) -> bool:
    """The flat foot's centre of pressure at or past its toe (τ ≥ (x_toe − xH) Fn, Fn > 0)."""
    mode = rec.mode
    if mode.airborne or not mode.flat:
        return False
    fn, _, tau = (float(x) for x in rec.forces)
    lead = float(dyn.linkage.point_xy(rec.q, ROW_TOE)[0]) - float(rec.q[IX_X])
    return fn > 0.0 and tau >= lead * fn


def run_phase(  # noqa: PLR0917
    dyn: HopperDynamics,
    start: StepRecord,
    options: IntegratorOptions,
    stop: Callable[[str], bool],
    t_max_s: float,
    trajectory: Trajectory | None = None,
    ballistic: BallisticPath | None = None,
) -> tuple[StepRecord, str, Trajectory]:
    """Integrate from ``start`` through mode changes until ``stop(event_kind)`` is true.

    The steps, event detection and location of each contact mode run in one compiled call
    (:func:`kernel.advance_phase`); mode transitions run here. With ``ballistic``, every
    airborne step is translated so the COM stays on that closed form. Returns the record at
    the stopping event (before any transition), its kind and the trajectory. Raises
    :class:`DivergenceError` on non-finite state or residual growth.
    """
    traj = trajectory if trajectory is not None else Trajectory()
    rec = start
    traj.append(rec)
    ws = NewtonWorkspace()
    rows = min(_BUFFER_ROWS, options.max_steps + 2)
    T = np.empty(rows)
    Q = np.empty((rows, NQ))
    V = np.empty((rows, NQ))
    A = np.empty((rows, NQ))
    F = np.empty((rows, 3))
    stats = np.zeros(4)
    stats[2] = traj.residual_max
    stats[3] = traj.event_steps
    iterations_before = traj.iterations
    hist = np.zeros((3, NQ))  # q̈ of the last three steps: cubic predictor
    n_hist = 0
    path = (
        np.zeros(5)
        if ballistic is None
        else np.concatenate([ballistic.c0, ballistic.v0, [ballistic.t0]])
    )
    while True:
        mode = rec.mode
        h = options.flight_step_s if mode.airborne else options.step_s
        flags = np.array(
            [
                mode.airborne,
                mode.flat,
                mode.stick,
                mode.sigma,
                ballistic is not None,
                options.toe_pivot,
            ],
            dtype=np.int64,
        )
        setting = np.empty(kernel.SET_SIZE)
        setting[:7] = (
            mode.x_stick_m,
            h,
            t_max_s,
            dyn.mu_s,
            options.event_tol_s,
            options.iteration_tol,
            options.residual_limit,
        )
        setting[7:12] = path
        setting[12] = options.newton_refresh_theta
        evals_before = stats[0]
        n, status, code, n_hist = kernel.advance_phase(
            rec.t,
            rec.q,
            rec.v,
            rec.a,
            rec.forces,
            hist,
            n_hist,
            dyn.packed,
            flags,
            setting,
            options.max_iterations,
            max(options.max_steps - int(stats[1]), 0),
            ws.state,
            T,
            Q,
            V,
            A,
            F,
            stats,
        )
        traj.evaluations += int(stats[0] - evals_before)
        traj.iterations = iterations_before + ws.iterations
        traj.residual_max = float(stats[2])
        traj.event_steps = int(stats[3])
        if n:
            traj.extend(T[:n], Q[:n], V[:n], A[:n], F[:n], mode)
            rec = StepRecord(
                float(T[n - 1]),
                Q[n - 1].copy(),
                V[n - 1].copy(),
                A[n - 1].copy(),
                F[n - 1].copy(),
                mode,
            )
        if status == kernel.PHASE_FULL:
            continue
        if status == kernel.PHASE_TIMEOUT:
            return rec, "timeout", traj
        if status != kernel.PHASE_EVENT:
            raise _phase_error(status, code, rec, h, options)
        kind = kernel.EVENT_NAMES[code]
        if stop(kind):
            return rec, kind, traj
        new_mode, v_plus = _transition(dyn, rec, kind)
        q_plus, v_plus = dyn.project(rec.q, v_plus, new_mode)
        a_plus, f_plus = dyn.solve(q_plus, v_plus, new_mode)
        traj.events.append(EventRecord(rec.t, kind, mode.name, new_mode.name))
        rec = StepRecord(rec.t, q_plus, v_plus, a_plus, f_plus, new_mode)
        if options.toe_pivot and stop("toe") and _past_toe(dyn, rec):
            # A mode change (a re-stick, the foot slapping flat) can move the flat foot's centre
            # of pressure past its toe at once, with no crossing for the event to see: the
            # record (not stored: its forces are the impossible ones) is where the pivot starts.
            return rec, "toe_past", traj
        traj.append(rec)
        n_hist = 0
        if new_mode.airborne and stop("liftoff"):
            return rec, "liftoff", traj


def _phase_error(
    status: int, code: int, rec: StepRecord, h: float, options: IntegratorOptions
) -> DynamicsError:
    if status == kernel.PHASE_NONFINITE:
        return DivergenceError(f"non-finite state after t={rec.t:.6f} s")
    if status == kernel.PHASE_RESIDUAL:
        return DivergenceError(
            f"constraint residual above {options.residual_limit:g} at t={rec.t:.6f} s"
        )
    if status == kernel.PHASE_MAX_STEPS:
        return DivergenceError(f"no stop event within {options.max_steps} steps")
    if code == kernel.STATUS_DIVERGED:
        return DivergenceError(f"Newmark iteration did not converge (h={h:g} s, {rec.mode.name})")
    if code == kernel.STATUS_PROJECTION:
        return DynamicsError("position projection did not converge")
    return DynamicsError(f"singular index-1 system in mode {rec.mode.name}")
