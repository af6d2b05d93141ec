"""Benchmark: one takeoff + flight + landing, and our Newmark vs SciPy Radau side by side.

Prints wall times (best of N), per-step cost, and the speed ratio to ``solve_ivp(Radau)`` on
the same index-1 equations at equal accuracy (takeoff velocity error against a tight
DOP853 reference). Run with the project venv: ``.venv/bin/python benchmarks/bench_takeoff.py``.
"""

from __future__ import annotations

import time

import numpy as np

from hopper_core.dynamics import IntegratorOptions, simulate_hop
from hopper_core.dynamics.hop import build_dynamics, initial_record
from hopper_core.dynamics.reference import reference_takeoff
from hopper_core.params import load_params


def best_of(n: int, fn: object) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    p = load_params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    start = initial_record(dyn, p, 1.0)
    ref = reference_takeoff(dyn, start, method="DOP853", rtol=1e-12, atol=1e-14)
    v_ref = dyn.linkage.com_jacobian(ref.liftoff.q) @ ref.liftoff.v

    def err_ours(h: float) -> float:
        r = simulate_hop(p, flight=False, options=IntegratorOptions(step_s=h))
        v = dyn.linkage.com_jacobian(r.liftoff_q) @ r.liftoff_v
        return float(np.linalg.norm(v - v_ref) / np.linalg.norm(v_ref))

    opts = IntegratorOptions()
    full = simulate_hop(p, options=opts)
    t_full = best_of(3, lambda: simulate_hop(p, options=opts))
    t_take = best_of(3, lambda: simulate_hop(p, flight=False, options=opts))
    steps = full.steps
    print(
        f"takeoff+flight+landing (h={opts.step_s:g} s, flight {opts.flight_step_s:g} s): "
        f"{t_full * 1e3:.1f} ms"
    )
    print(
        f"takeoff only: {t_take * 1e3:.1f} ms, {steps} steps, {full.evaluations} evaluations, "
        f"{t_take / steps * 1e6:.0f} us/step, {t_take / full.evaluations * 1e6:.0f} us/eval"
    )
    e_ours = err_ours(opts.step_s)
    print(f"takeoff-velocity error of ours at h={opts.step_s:g}: {e_ours:.2e}")
    # Radau at the loosest tolerance that reaches the same accuracy.
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        rr = reference_takeoff(dyn, start, method="Radau", rtol=rtol, atol=rtol * 1e-2)
        v = dyn.linkage.com_jacobian(rr.liftoff.q) @ rr.liftoff.v
        e_radau = float(np.linalg.norm(v - v_ref) / np.linalg.norm(v_ref))
        if e_radau <= e_ours:
            break
    t_radau = best_of(
        1, lambda: reference_takeoff(dyn, start, method="Radau", rtol=rtol, atol=rtol * 1e-2)
    )
    print(
        f"Radau rtol={rtol:g}: error {e_radau:.2e}, {t_radau * 1e3:.1f} ms, "
        f"{rr.rhs_evaluations} rhs calls"
    )
    print(f"ratio Radau / ours (takeoff, equal accuracy): {t_radau / t_take:.1f}x")


if __name__ == "__main__":
    main()
