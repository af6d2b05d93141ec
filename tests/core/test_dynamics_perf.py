"""The speed-ups of the compiled integrator change no result (issue 3, benchmark)."""

from __future__ import annotations

import numpy as np
from _dynamics_helpers import MODES, params

from hopper_core.dynamics import IntegratorOptions, kernel
from hopper_core.dynamics.hop import build_dynamics, initial_record
from hopper_core.dynamics.newmark import run_phase
from hopper_core.params import default_params_path, load_params

#: The file these figures were recorded on: the issue-3 reconstruction, the packaged file until
#: issue 11 shipped a fitted one (the regression is about the integrator, not the parameters).
RECONSTRUCTION = default_params_path().parent / "reconstruction.yaml"

#: Liftoff of the default takeoff before the speed-ups (allocating kernel, quadratic predictor).
LIFTOFF_T_BEFORE = 0.06808858412213302
LIFTOFF_V_BEFORE = np.array(
    [
        5.667170337413504,
        24.591526402510326,
        -50.30660898315979,
        6.438966118803569,
        25.354157819458027,
        -51.10595463100192,
        -0.45480692369530573,
        0.0,
    ]
)
EVENTS_BEFORE = ((0.04683790285750308, "tilt"), (0.06149355238932248, "slip"))


def test_lu_reuse_equals_numpy_solve() -> None:
    rng = np.random.default_rng(11)
    for _ in range(50):
        A = np.eye(8) + 0.3 * rng.normal(size=(8, 8))
        lu = A.copy()
        piv = np.zeros(8, dtype=np.int64)
        assert kernel._lu_factor(lu, piv, 8)
        for _ in range(3):  # one factorisation, several right-hand sides
            b = rng.normal(size=8)
            x = b.copy()
            kernel._lu_solve(lu, piv, x, 8)
            ref = np.linalg.solve(A, b)
            assert np.max(np.abs(x - ref)) <= 1e-12 * (1.0 + np.max(np.abs(ref)))


def test_condensed_min_norm_correction_equals_full_formula() -> None:
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    q0 = initial_record(dyn, p, 1.0).q
    rng = np.random.default_rng(5)
    pw = kernel._proj_ws()
    rows, res, Cm = pw[0], pw[1], pw[2]
    for _ in range(20):
        q = q0 + rng.normal(0.0, 1e-2, 8)
        r = rng.normal(size=7)
        for mode in MODES:
            ng = kernel._ground_rows(int(mode.airborne), int(mode.flat), int(mode.stick), rows)
            kernel._constraints(q, dyn.packed, rows, ng, 0.01, res, Cm, pw[8], pw[9])
            nc = 4 + ng
            out = np.empty(8)
            assert kernel._min_norm_held(Cm, r, rows, ng, out, pw[5], pw[6], pw[7])
            C = Cm[:nc]
            ref = C.T @ np.linalg.solve(C @ C.T, r[:nc])
            assert np.max(np.abs(out - ref)) <= 1e-12 * (1.0 + np.max(np.abs(ref)))


def test_accelerations_do_not_depend_on_the_translation_of_h() -> None:
    """Why the Jacobian refresh skips the xH, zH columns: they are exactly zero."""
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    q0 = initial_record(dyn, p, 1.0).q
    rng = np.random.default_rng(2)
    for mode in MODES:
        q = q0 + rng.normal(0.0, 0.1, 8)
        v = rng.normal(0.0, 10.0, 8)
        a, f = dyn.solve(q, v, mode)
        for j in (6, 7):
            dq = np.zeros(8)
            dq[j] = 0.37
            a2, f2 = dyn.solve(q + dq, v + dq, mode)
            assert np.array_equal(a, a2)
            assert np.array_equal(f, f2)


def test_predictor_extrapolates_cubics_exactly() -> None:
    hist = np.empty((3, 8))
    coeff = np.random.default_rng(1).normal(size=(4, 8))

    def poly(t: float) -> np.ndarray:
        return coeff[0] + t * (coeff[1] + t * (coeff[2] + t * coeff[3]))  # type: ignore[no-any-return]

    for k in range(3):
        hist[k] = poly(-(k + 1.0))
    out = np.empty(8)
    for s in (1.0, 0.5, 0.013):
        kernel._extrapolate(poly(0.0), hist, 3, s, out)
        assert np.max(np.abs(out - poly(s))) < 1e-12


def test_takeoff_equals_the_result_before_the_speedups() -> None:
    p = load_params(RECONSTRUCTION)
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    start = initial_record(dyn, p, 1.0)
    opts = IntegratorOptions()
    lift, kind, traj = run_phase(dyn, start, opts, lambda k: k == "liftoff", t_max_s=2.0)
    assert kind == "liftoff"
    assert abs(lift.t - LIFTOFF_T_BEFORE) < 1e-12
    assert np.max(np.abs(lift.v - LIFTOFF_V_BEFORE)) < 1e-9 * np.max(np.abs(LIFTOFF_V_BEFORE))
    assert [e.kind for e in traj.events] == [k for _, k in EVENTS_BEFORE]
    for e, (t, _) in zip(traj.events, EVENTS_BEFORE, strict=True):
        assert abs(e.t - t) < 1e-12
    assert len(traj) == 277
    # Cheaper steps: 4.0 evaluations per step before (16 per Jacobian refresh, quadratic
    # predictor, constant start for event re-steps), 3.6 now.
    assert traj.evaluations / len(traj) < 3.7
