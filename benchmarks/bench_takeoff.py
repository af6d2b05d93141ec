"""Benchmark: one takeoff + flight + landing, and our Newmark vs SciPy Radau side by side.

Prints, with best and median of repeated runs (the machine is shared, so both matter):

- the first-call cost of the compiled kernels: with an empty numba cache (compile) and with
  the on-disk cache warm (load), each measured in a fresh interpreter;
- wall time of one hop (takeoff + flight + landing) with the default options, and with the
  flight step at which the touchdown is converged (see the flight-convergence table);
- takeoff cost per step and per index-1 evaluation;
- the ratio to ``solve_ivp(Radau)`` on the same equations at equal accuracy: the takeoff
  (release → liftoff, same start record, same event logic) integrated by both, timings
  interleaved in one run. Accuracy is the takeoff COM velocity against a DOP853 run at
  rtol 1e-12. Radau gets the fastest of its half-decade tolerances 1e-2 … 1e-9 that is at
  least as accurate as ours, so the ratio is never flattered by an over-tight Radau;
- a work-precision table: ours at h = 1, 0.5, 0.25 and 0.125 ms and Radau at every rtol
  1e-2 … 1e-9 (error, best/median wall time), and for each of our step sizes the ratio to the
  fastest Radau run at least as accurate; then whether the 5x goal is met at the default step.

Both sides evaluate the same fused index-1 kernel (``HopperDynamics.solve`` →
``kernel.index1``); Radau reaches it through ``index1_rhs`` from Python, as SciPy requires.

Run with the project venv: ``.venv/bin/python benchmarks/bench_takeoff.py``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable

import numpy as np
from _timing import timed

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics import IntegratorOptions, simulate_hop
from hopper_core.dynamics.hop import build_dynamics, initial_record
from hopper_core.dynamics.newmark import run_phase
from hopper_core.dynamics.reference import ReferenceResult, reference_takeoff
from hopper_core.params import load_params

REPEATS = 7
HEADLINE_REPEATS = 11
GOAL = 5.0  #: the issue's goal for Radau / ours at equal accuracy
#: Our step sizes in the work-precision table (the default is 2.5e-4 s).
OUR_STEPS = (1e-3, 5e-4, 2.5e-4, 1.25e-4)
FIRST_CALL = (
    "import time; t0 = time.perf_counter();"
    "from hopper_core.dynamics import simulate_hop; from hopper_core.params import load_params;"
    "p = load_params(); t1 = time.perf_counter(); simulate_hop(p); t2 = time.perf_counter();"
    "simulate_hop(p); t3 = time.perf_counter();"
    "print(t1 - t0, t2 - t1, t3 - t2)"
)


def first_call(cache_dir: str | None) -> tuple[float, float, float]:
    """(import s, first hop s, second hop s) in a fresh interpreter."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run(
        [sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True
    )
    a, b, c = (float(x) for x in out.stdout.split())
    return a, b, c


def ms(pair: tuple[float, float]) -> str:
    return f"best {pair[0] * 1e3:.1f} ms, median {pair[1] * 1e3:.1f} ms"


def main() -> None:
    print(f"load average: {os.getloadavg()[0]:.2f} (2-core machine, shared)")
    with tempfile.TemporaryDirectory() as cold:
        imp, first, second = first_call(cold)
        print(
            f"first call, empty numba cache (compile): import {imp * 1e3:.0f} ms, "
            f"first hop {first * 1e3:.0f} ms (second {second * 1e3:.0f} ms)"
        )
    first_call(None)  # make sure the default cache is populated
    imp, first, second = first_call(None)
    print(
        f"first call, warm on-disk cache (load):  import {imp * 1e3:.0f} ms, "
        f"first hop {first * 1e3:.0f} ms (second {second * 1e3:.0f} ms)"
    )

    p = load_params()
    dyn = build_dynamics(p, 1.0, EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D)
    start = initial_record(dyn, p, 1.0)
    ref = reference_takeoff(dyn, start, method="DOP853", rtol=1e-12, atol=1e-14)
    v_ref = dyn.linkage.com_jacobian(ref.liftoff.q) @ ref.liftoff.v

    def rel_err(q: np.ndarray, v: np.ndarray) -> float:
        vc = dyn.linkage.com_jacobian(q) @ v
        return float(np.linalg.norm(vc - v_ref) / np.linalg.norm(v_ref))

    # Flight convergence: where does the touchdown settle as the flight step shrinks?
    print("flight step -> touchdown t, landing x, impact normal impulse:")
    rows = []
    for hf in (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5):
        r = simulate_hop(p, options=IntegratorOptions(flight_step_s=hf))
        assert r.landing is not None
        rows.append((hf, r.landing.touchdown_time_s, r.landing_x_m, r.landing.impact_normal_ns))
    x_best = rows[-1][2]
    for hf, td, x, pn in rows:
        print(
            f"  {hf * 1e3:7.4f} ms: {td * 1e3:8.3f} ms, {x:.6f} m (vs finest {x - x_best:+.1e} m),"
            f" {pn:.4f} N s"
        )
    converged_flight = 6.25e-5

    opts = IntegratorOptions()
    conv = IntegratorOptions(flight_step_s=converged_flight)
    full = simulate_hop(p, options=opts)
    t_full = timed(REPEATS, lambda: simulate_hop(p, options=opts))
    t_conv = timed(REPEATS, lambda: simulate_hop(p, options=conv))
    t_take = timed(REPEATS, lambda: simulate_hop(p, flight=False, options=opts))
    print(
        f"takeoff+flight+landing, h={opts.step_s * 1e3:g} ms, flight {opts.flight_step_s * 1e3:g}"
        f" ms (default): {ms(t_full)}"
    )
    print(
        f"takeoff+flight+landing, h={opts.step_s * 1e3:g} ms, flight "
        f"{converged_flight * 1e3:g} ms (touchdown converged): {ms(t_conv)}"
    )

    def ours() -> object:
        return run_phase(dyn, start, opts, lambda k: k == "liftoff", t_max_s=2.0)

    lift_ours, _, traj = run_phase(dyn, start, opts, lambda k: k == "liftoff", t_max_s=2.0)
    e_ours = rel_err(lift_ours.q, lift_ours.v)
    n_steps = len(traj)
    n_eval = traj.evaluations
    print(
        f"takeoff (simulate_hop, incl. setup and stance series): {ms(t_take)}; "
        f"{full.steps} steps, {full.evaluations} evaluations"
    )

    # Work-precision: ours at four step sizes, Radau at every tolerance, same start and events.
    radau_rtols = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7, 1e-8, 1e-9)
    # Every configuration is timed once per round, round-robin, so slow drifts of the shared
    # machine's speed hit all of them alike.
    runs: list[Callable[[], object]] = []
    ours_info: list[tuple[float, float, int, int]] = []
    for h in OUR_STEPS:
        o_h = IntegratorOptions(step_s=h)

        def run_h(o_h: IntegratorOptions = o_h) -> object:
            return run_phase(dyn, start, o_h, lambda k: k == "liftoff", t_max_s=2.0)

        lift_h, _, traj_h = run_phase(dyn, start, o_h, lambda k: k == "liftoff", t_max_s=2.0)
        ours_info.append((h, rel_err(lift_h.q, lift_h.v), len(traj_h), traj_h.evaluations))
        runs.append(run_h)
    radau_info: list[tuple[float, float, int]] = []
    for rtol in radau_rtols:

        def run_r(rtol: float = rtol) -> ReferenceResult:
            return reference_takeoff(dyn, start, method="Radau", rtol=rtol, atol=rtol * 1e-2)

        rr = run_r()
        radau_info.append((rtol, rel_err(rr.liftoff.q, rr.liftoff.v), rr.rhs_evaluations))
        runs.append(run_r)
    samples: list[list[float]] = [[] for _ in runs]
    for _ in range(REPEATS):
        for i, fn in enumerate(runs):
            samples[i].append(timed(1, fn)[0])
    stat = [(min(x), statistics.median(x)) for x in samples]
    ours_rows = [(h, e, stat[i], n_st, n_ev) for i, (h, e, n_st, n_ev) in enumerate(ours_info)]
    radau_rows = [
        (rtol, e, stat[len(OUR_STEPS) + i], nfev) for i, (rtol, e, nfev) in enumerate(radau_info)
    ]

    def fastest_radau(err: float) -> tuple[float, float, tuple[float, float], int] | None:
        """The fastest (best time) Radau run at least as accurate as ``err``."""
        ok = [row for row in radau_rows if row[1] <= err]
        return min(ok, key=lambda row: row[2][0]) if ok else None

    print(
        "work-precision (takeoff release -> liftoff; error = takeoff COM velocity vs DOP853;"
        f" {REPEATS} round-robin rounds):"
    )
    print("  Radau (same compiled rhs, same start and events):")
    for rtol, e, t_row, nfev in radau_rows:
        print(
            f"    rtol {rtol:7.0e}: error {e:.2e}, best {t_row[0] * 1e3:7.2f} ms, "
            f"median {t_row[1] * 1e3:7.2f} ms, {nfev} rhs calls"
        )
    print("  ours (Newmark), with the fastest Radau at least as accurate and the ratio of times:")
    for h, e, t_h, n_st, n_ev in ours_rows:
        match = fastest_radau(e)
        head = (
            f"    h {h * 1e3:6.4f} ms: error {e:.2e}, best {t_h[0] * 1e3:6.2f} ms, "
            f"median {t_h[1] * 1e3:6.2f} ms, {n_st} steps, {n_ev / n_st:.2f} evals/step"
        )
        if match is None:
            print(head + "; no Radau tolerance tried is this accurate")
            continue
        print(
            head + f"; Radau rtol {match[0]:.0e} (error {match[1]:.2e}): "
            f"ratio best {match[2][0] / t_h[0]:.1f}x, median {match[2][1] / t_h[1]:.1f}x"
        )

    # Headline: our default step vs the fastest Radau at least as accurate, interleaved.
    best = fastest_radau(e_ours)
    assert best is not None, "no Radau tolerance reached our accuracy"
    rtol, e_radau, _, nfev = best

    def radau() -> object:
        return reference_takeoff(dyn, start, method="Radau", rtol=rtol, atol=rtol * 1e-2)

    # Side by side, interleaved, so both see the same machine load.
    times_o: list[float] = []
    times_r: list[float] = []
    for _ in range(HEADLINE_REPEATS):
        times_o.append(timed(1, ours)[0])
        times_r.append(timed(1, radau)[0])
    o = (min(times_o), statistics.median(times_o))
    rt = (min(times_r), statistics.median(times_r))
    print(
        f"takeoff integration, ours (Newmark h={opts.step_s * 1e3:g} ms): {ms(o)}; "
        f"error {e_ours:.2e}; {n_steps} steps, {n_eval} evaluations "
        f"({n_eval / n_steps:.2f}/step incl. {traj.event_steps} event re-steps), "
        f"{o[0] / n_steps * 1e6:.1f} us/step, {o[0] / n_eval * 1e6:.2f} us/evaluation"
    )
    print(
        f"takeoff integration, Radau rtol={rtol:g}: {ms(rt)}; error {e_radau:.2e}; "
        f"{nfev} rhs calls, {rt[0] / nfev * 1e6:.1f} us/rhs call"
    )
    ratio_best, ratio_median = rt[0] / o[0], rt[1] / o[1]
    print(
        f"ratio Radau / ours (takeoff, equal accuracy, default step): best {ratio_best:.1f}x, "
        f"median {ratio_median:.1f}x"
    )
    verdict = (
        "MET"
        if min(ratio_best, ratio_median) >= GOAL
        else ("met on best times only" if ratio_best >= GOAL else "NOT MET")
    )
    print(f"goal >= {GOAL:g}x at the default accuracy: {verdict}")
    print(f"load average: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
