"""Benchmark: one 3-D lock-to-rest (MuJoCo, :mod:`hopper_core.dynamics.tumble3d`) beside the
planar tumble (:func:`hopper_core.dynamics.contact_model.tumble`) from the same lock (issue 25).

For each charge the planar landing is run once for its lock; then, in this one process, the
best and median wall time of repeated runs (the machine is shared) of:

- the planar tumble from the lock (the numba kernel, as ``simulate_landing`` calls it);
- the 3-D tumble from the same lock: the MJCF built and compiled, the stepping to rest;
- its parts: building and compiling the MuJoCo model alone, and the stepping per step;

and the ratio 3-D / planar. Also the cost of the lock itself (the hop and the planar landing,
which the 3-D model starts from) for scale.

Run with the project venv: ``.venv/bin/python benchmarks/bench_tumble3d.py``.
"""

from __future__ import annotations

import os
import time

from _timing import row, timed

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics.contact_model import tumble
from hopper_core.dynamics.landing import REST_HOLD_S, LandingOptions
from hopper_core.dynamics.tumble3d import Lock, Tumble3DOptions, lock_for_hop, model_for, tumble3d
from hopper_core.params import load_params

REPEATS = 7
CHARGES = (0.3, 0.6, 1.0)


def planar(lock: Lock) -> object:
    return tumble(
        lock.body,
        lock.state,
        t0_s=lock.t_lock_s,
        gravity=lock.gravity_mps2,
        mu_s=lock.mu_s,
        mu_d=lock.mu_d,
        restitution=lock.restitution,
        step_s=LandingOptions().contact_step_s,
        t_max_s=LandingOptions().max_tumble_time_s,
        rest_hold_s=REST_HOLD_S,
    )


def main() -> None:
    p = load_params()
    load = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    opts = Tumble3DOptions()
    g, mu_s, mu_d = EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D
    lock_for_hop(p, 1.0, g, mu_s, mu_d)  # warm the numba kernels in this process
    for c in CHARGES:
        t0 = time.perf_counter()
        lock = lock_for_hop(p, c, g, mu_s, mu_d)
        lock_s = time.perf_counter() - t0
        flat = planar(lock)  # warm
        r = tumble3d(lock, None, opts)
        print(
            f"charge {c:.1f}: planar rest {lock.planar_rest_x_m:.3f} m "
            f"{lock.planar_pose.value if lock.planar_pose else '-'} "
            f"({getattr(flat, 'steps', 0)} steps), 3-D rest {r.x_m:.3f} m {r.pose.value} "
            f"({r.steps} steps of {opts.step_s * 1e3:.2f} ms, {opts.integrator})"
        )
        print(f"  the lock (hop + planar landing, once)       {lock_s * 1e3:8.1f} ms")
        tp = timed(REPEATS, lambda lock=lock: planar(lock))
        t3 = timed(REPEATS, lambda lock=lock: tumble3d(lock, None, opts))
        tm = timed(REPEATS, lambda lock=lock: model_for(lock, opts))
        row("planar tumble (contact_model.tumble)", tp)
        row("3-D tumble (tumble3d, model + stepping)", t3)
        row("  of it: MJCF built and compiled", tm)
        per_step = ((t3[0] - tm[0]) / r.steps, (t3[1] - tm[1]) / r.steps)
        print(
            f"  {'  of it: per step (stepping + rest check)':<44s} best "
            f"{per_step[0] * 1e6:8.2f} µs   median {per_step[1] * 1e6:8.2f} µs"
        )
        print(f"  ratio 3-D / planar: best {t3[0] / tp[0]:.0f}x, median {t3[1] / tp[1]:.0f}x")


if __name__ == "__main__":
    main()
