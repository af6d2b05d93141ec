"""Newmark-β (α = 0.5, β = 0.25) on the index-1 equations, with projection and events.

The paper's "immediate integration": average-acceleration Newmark,

    q₊ = q + h q̇ + h²/4 (q̈ + q̈₊),   q̇₊ = q̇ + h/2 (q̈ + q̈₊),   q̈₊ = a(q₊, q̇₊),

solved by fixed-point iteration on q̈₊ (the index-1 system is not stiff at these step sizes).
Index-3 Newmark on the same problem oscillates and diverges, so after every step the
positions are projected back onto Φ = Ψ = ground = 0 and the velocities onto the tangent
space. Contact-mode changes are events: their functions are monitored at every step end and
the step is shortened by regula falsi (Illinois) until the crossing is located to ``event_tol_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hopper_core.dynamics.model import FLIGHT, IX_G1, IX_X, IX_Z, ContactMode, HopperDynamics
from hopper_core.errors import DivergenceError, DynamicsError
from hopper_core.mechanism.linkage import FLAT_FOOT_ANGLE, NQ, ROW_TOE

__all__ = [
    "EventRecord",
    "IntegratorOptions",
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
    """Step size (s), iteration tolerance (relative on q̈), event tolerance (s), limits."""

    step_s: float = 2.5e-4
    flight_step_s: float = 1e-3
    iteration_tol: float = 1e-12
    max_iterations: int = 40
    event_tol_s: float = 1e-11
    max_steps: int = 200_000
    residual_limit: float = 1e-8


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


@dataclass
class Trajectory:
    """Accepted steps of one phase, its events and the largest constraint residual."""

    steps: list[StepRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    residual_max: float = 0.0
    iterations: int = 0
    evaluations: int = 0


def newmark_step(  # noqa: PLR0917
    dyn: HopperDynamics,
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    h: float,
    mode: ContactMode,
    options: IntegratorOptions,
    a_guess: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """One Newmark step of size ``h``: returns (q₊, q̇₊, q̈₊, forces₊, evaluations)."""
    hh4 = 0.25 * h * h
    h2 = 0.5 * h
    q_base = q + h * v + hh4 * a
    v_base = v + h2 * a
    a_new = a if a_guess is None else a_guess
    evaluations = 0
    for _ in range(options.max_iterations):
        a_next, _ = dyn.solve(q_base + hh4 * a_new, v_base + h2 * a_new, mode)
        evaluations += 1
        change = float(np.max(np.abs(a_next - a_new)))
        a_new = a_next
        if change <= options.iteration_tol * (1.0 + float(np.max(np.abs(a_next)))):
            break
    else:
        raise DivergenceError(f"Newmark iteration did not converge (h={h:g} s, {mode.name})")
    q1, v1 = dyn.project(q_base + hh4 * a_new, v_base + h2 * a_new, mode)
    a1, f1 = dyn.solve(q1, v1, mode)
    return q1, v1, a1, f1, evaluations + 1


def event_values(dyn: HopperDynamics, rec: StepRecord) -> dict[str, float]:
    """Event functions of the record's mode; each is > 0 while the mode is valid."""
    mode = rec.mode
    if mode.airborne:
        toe_z = float(dyn.linkage.point_xy(rec.q, ROW_TOE)[1])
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
    raise DynamicsError(f"unknown event {kind!r}")


def run_phase(  # noqa: PLR0917
    dyn: HopperDynamics,
    start: StepRecord,
    options: IntegratorOptions,
    stop: Callable[[str], bool],
    t_max_s: float,
    trajectory: Trajectory | None = None,
    correct: Callable[[StepRecord], StepRecord] | None = None,
) -> tuple[StepRecord, str, Trajectory]:
    """Integrate from ``start`` through mode changes until ``stop(event_kind)`` is true.

    Returns the record at the stopping event (before any transition), its kind and the
    trajectory. Raises :class:`DivergenceError` on non-finite state or residual growth.
    """
    traj = trajectory if trajectory is not None else Trajectory()
    rec = start
    traj.steps.append(rec)
    g_prev = event_values(dyn, rec)
    a_prev: FloatArray | None = None
    for _ in range(options.max_steps):
        if rec.t >= t_max_s:
            return rec, "timeout", traj
        h = options.flight_step_s if rec.mode.airborne else options.step_s
        guess = None if a_prev is None else 2.0 * rec.a - a_prev
        q1, v1, a1, f1, n_eval = newmark_step(dyn, rec.q, rec.v, rec.a, h, rec.mode, options, guess)
        traj.evaluations += n_eval
        new = StepRecord(rec.t + h, q1, v1, a1, f1, rec.mode)
        if correct is not None:
            new = correct(new)
        g_new = event_values(dyn, new)
        crossed = [k for k, g in g_new.items() if g_prev.get(k, 0.0) > 0.0 and g < 0.0]
        if not np.all(np.isfinite(q1)) or not np.all(np.isfinite(v1)):
            raise DivergenceError(f"non-finite state at t={new.t:.6f} s")
        if crossed:
            new, kind = _locate(dyn, rec, new, g_prev, crossed, options, traj, correct)
            traj.steps.append(new)
            _update_residual(dyn, new, traj, options)
            if stop(kind):
                return new, kind, traj
            mode, v_plus = _transition(dyn, new, kind)
            q_plus, v_plus = dyn.project(new.q, v_plus, mode)
            a_plus, f_plus = dyn.solve(q_plus, v_plus, mode)
            traj.events.append(EventRecord(new.t, kind, new.mode.name, mode.name))
            rec = StepRecord(new.t, q_plus, v_plus, a_plus, f_plus, mode)
            traj.steps.append(rec)
            g_prev = event_values(dyn, rec)
            a_prev = None
            if mode.airborne and stop("liftoff"):
                return rec, "liftoff", traj
            continue
        a_prev = rec.a
        rec = new
        traj.steps.append(rec)
        _update_residual(dyn, rec, traj, options)
        g_prev = g_new
    raise DivergenceError(f"no stop event within {options.max_steps} steps")


def _update_residual(
    dyn: HopperDynamics, rec: StepRecord, traj: Trajectory, options: IntegratorOptions
) -> None:
    r = float(np.max(np.abs(dyn.constraint_residual(rec.q, rec.mode))))
    traj.residual_max = max(traj.residual_max, r)
    if not r <= options.residual_limit:
        raise DivergenceError(f"constraint residual {r:.3e} at t={rec.t:.6f} s")


def _locate(  # noqa: PLR0917
    dyn: HopperDynamics,
    rec: StepRecord,
    new: StepRecord,
    g0: dict[str, float],
    crossed: list[str],
    options: IntegratorOptions,
    traj: Trajectory,
    correct: Callable[[StepRecord], StepRecord] | None = None,
) -> tuple[StepRecord, str]:
    """Shorten the step until the earliest crossing is bracketed to ``event_tol_s``."""
    h_full = new.t - rec.t
    best_h = h_full
    best_kind = crossed[0]
    best_rec = new
    for kind in crossed:
        lo, hi = 0.0, h_full
        g_lo, g_hi = g0[kind], event_values(dyn, new)[kind]
        hi_rec = new
        side = 0
        while hi - lo > options.event_tol_s:
            h = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
            if not lo < h < hi:
                h = 0.5 * (lo + hi)
            q1, v1, a1, f1, n_eval = newmark_step(dyn, rec.q, rec.v, rec.a, h, rec.mode, options)
            traj.evaluations += n_eval
            trial = StepRecord(rec.t + h, q1, v1, a1, f1, rec.mode)
            if correct is not None:
                trial = correct(trial)
            g = event_values(dyn, trial)[kind]
            if g < 0.0:
                hi, g_hi, hi_rec = h, g, trial
                if side == -1:
                    g_lo *= 0.5
                side = -1
            else:
                lo, g_lo = h, g
                if side == 1:
                    g_hi *= 0.5
                side = 1
            if g == 0.0 or abs(g) < 1e-13:
                hi, hi_rec = h, trial
                break
        if hi < best_h or (math.isclose(hi, best_h) and best_rec is new):
            best_h, best_kind, best_rec = hi, kind, hi_rec
    return best_rec, best_kind
