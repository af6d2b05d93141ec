"""The compiled kernels equal the numpy reference, and the Newton iteration behaves as claimed."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _dynamics_helpers import MODES, params

from hopper_core.dynamics import IntegratorOptions, kernel
from hopper_core.dynamics.hop import build_dynamics, initial_record
from hopper_core.dynamics.model import ContactMode, HopperDynamics
from hopper_core.dynamics.newmark import NewtonWorkspace, newmark_step


def _model() -> tuple[HopperDynamics, np.ndarray]:
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    return dyn, initial_record(dyn, p, 1.0).q


def test_fused_evaluation_equals_numpy_reference_on_random_states() -> None:
    dyn, q0 = _model()
    rng = np.random.default_rng(7)
    for _ in range(100):
        q = q0 + rng.normal(0.0, 0.3, 8)
        v = rng.normal(0.0, 20.0, 8)
        for mode in MODES:
            a_fast, f_fast = dyn.solve(q, v, mode)
            a_ref, f_ref = dyn.solve_numpy(q, v, mode)
            scale_a = 1.0 + np.max(np.abs(a_ref))
            scale_f = 1.0 + np.max(np.abs(f_ref))
            assert np.max(np.abs(a_fast - a_ref)) <= 1e-12 * scale_a
            assert np.max(np.abs(f_fast - f_ref)) <= 1e-12 * scale_f


def test_compiled_projection_equals_numpy_reference() -> None:
    dyn, q0 = _model()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = q0 + rng.normal(0.0, 1e-3, 8)
        v = rng.normal(0.0, 5.0, 8)
        for mode in MODES:
            qf, vf = dyn.project(q, v, mode)
            qr, vr = dyn.project_numpy(q, v, mode)
            assert np.max(np.abs(qf - qr)) < 1e-13
            assert np.max(np.abs(vf - vr)) < 1e-11 * (1.0 + np.max(np.abs(vr)))
            assert dyn.residual_max(qf, mode) < 1e-13


def test_newton_step_equals_fixed_point_solution() -> None:
    """Newton converges to the same implicit solution the fixed-point iteration defines."""
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    rec = initial_record(dyn, p, 1.0)
    h = 2.5e-4
    opts = IntegratorOptions()
    q1, v1, _, _, _ = newmark_step(dyn, rec.q, rec.v, rec.a, h, rec.mode, opts)
    # Reference: fixed point on q̈₊ to round-off, then the same projection.
    qb = rec.q + h * rec.v + 0.25 * h * h * rec.a
    vb = rec.v + 0.5 * h * rec.a
    a = rec.a.copy()
    for _ in range(200):
        a_next, _ = dyn.solve_numpy(qb + 0.25 * h * h * a, vb + 0.5 * h * a, rec.mode)
        done = np.max(np.abs(a_next - a)) < 1e-15 * np.max(np.abs(a_next))
        a = a_next
        if done:
            break
    qr, vr = dyn.project_numpy(qb + 0.25 * h * h * a, vb + 0.5 * h * a, rec.mode)
    assert np.max(np.abs(q1 - qr)) < 1e-14
    assert np.max(np.abs(v1 - vr)) < 1e-10 * np.max(np.abs(vr) + 1.0)


def test_newton_converges_quadratically() -> None:
    """Full Newton (fresh Jacobians every iterate) on a 4 ms flight step: e₊ ≤ C e²."""
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    rec = initial_record(dyn, p, 1.0)
    mode = ContactMode(airborne=True)
    v = np.array([5.7, 24.6, -50.3, 6.4, 25.4, -51.1, -0.45, 1.0])  # liftoff-like rates
    q, v = dyn.project(rec.q, v, mode)
    a0, _ = dyn.solve(q, v, mode)
    h = 4e-3
    hh4, h2 = 0.25 * h * h, 0.5 * h
    qb, vb = q + h * v + hh4 * a0, v + h2 * a0

    def f(a: np.ndarray) -> np.ndarray:
        return dyn.solve(qb + hh4 * a, vb + h2 * a, mode)[0]

    # Newton with the kernel's Jacobians.
    jq, jv = np.zeros((8, 8)), np.zeros((8, 8))
    a = np.zeros(8)  # a poor start
    errors = []
    for _ in range(8):
        fa = f(a)
        r = fa - a
        errors.append(float(np.max(np.abs(r))))
        if errors[-1] < 1e-9 * np.max(np.abs(fa)):
            break
        ok = kernel._refresh_ws(
            qb + hh4 * a,
            vb + h2 * a,
            fa,
            dyn.packed,
            mode.code,
            jq,
            jv,
            kernel._eval_ws(),
            kernel._newton_ws(),
        )
        assert ok
        W = np.eye(8) - hh4 * jq - h2 * jv
        a = a + np.linalg.solve(W, r)
    assert errors[-1] < 1e-9 * np.max(np.abs(f(a)))
    assert len(errors) <= 7
    # Quadratic: each error is bounded by C × (previous error)², C fixed by the first pair.
    ratios = [e1 / e0**2 for e0, e1 in itertools.pairwise(errors) if e1 > 1e-6]
    assert ratios, errors
    assert max(ratios) < 10.0 * ratios[0] + 1e-300


def test_reused_jacobians_cut_iterations_and_refresh_on_mode_change() -> None:
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    rec = initial_record(dyn, p, 1.0)
    opts = IntegratorOptions()
    ws = NewtonWorkspace()
    q, v, a = rec.q, rec.v, rec.a
    for _ in range(20):
        q, v, a, _, _ = newmark_step(dyn, q, v, a, opts.step_s, rec.mode, opts, workspace=ws)
    assert ws.refreshes == 1
    assert ws.iterations <= 3 * 20  # fixed point needed 3-4 per step with a better guess
    tilt = ContactMode(airborne=False, flat=False, stick=True, x_stick_m=rec.mode.x_stick_m)
    newmark_step(dyn, q, v, a, opts.step_s, tilt, opts, workspace=ws)
    assert ws.refreshes == 2


def test_toe_height_and_ballistic_shift() -> None:
    dyn, q0 = _model()
    link = dyn.linkage
    assert kernel.toe_height(q0, dyn.packed) == pytest.approx(
        float(link.point_xy(q0, 9)[1]), abs=1e-15
    )
    rng = np.random.default_rng(5)
    v = rng.normal(0.0, 3.0, 8)
    c0 = np.array([0.1, 0.2])
    v0 = np.array([1.5, 2.5])
    qs, vs = kernel.ballistic_shift(q0, v, dyn.packed, c0, v0, 0.1)
    assert link.com(qs) == pytest.approx(c0 + 0.1 * v0 + [0.0, -0.5 * 9.81 * 0.01], abs=1e-15)
    assert link.com_jacobian(qs) @ vs == pytest.approx(v0 - [0.0, 0.981], abs=1e-13)
    assert dyn.residual_max(qs, ContactMode(airborne=True)) == pytest.approx(
        dyn.residual_max(q0, ContactMode(airborne=True)), abs=1e-15
    )
