"""Benchmark: one landing-to-rest beside the takeoff it starts from (issue 25).

Prints best and median wall time of repeated runs (the machine is shared) of:

- the takeoff alone (release → liftoff, ``simulate_hop(flight=False)``);
- the takeoff with the paper model's flight and landing impact (``to_rest=False``): what
  ``simulate_hop`` cost before the landing model;
- the landing model from the liftoff state (``simulate_landing``): the flight with joint
  friction, the tumble to rest, and the self-righting from there; and its parts: the
  flexible flight, the rigid tumble (``contact_model.tumble``) and the righting alone;
- the whole of ``simulate_hop`` as the simulator and the cycle now call it;
- the landing without the toe stance (``LandingOptions(toe_stance=False)``, session 9's) and
  the stance's own share (the takeoff run again to find the takeover, and the stance);
- planning by the rest point (:mod:`hopper_core.dynamics.rest_plan`): building the table over
  the planner's charges once (cold, in this process), and one plan with the table built;
- the first call in a fresh interpreter (numba cache warm: load; the cold compile is printed
  when ``--cold`` is given, with an empty cache directory);
- the onboard prediction as the cycle makes it (:class:`~hopper_core.dynamics.worker.
  PredictionWorker`): the child started when the hop begins, the retract and the charge
  (their time in the simulated world with the packaged servo table, slept in wall time),
  the prediction asked once the spring is locked: how long the release waits for it; the
  same with a child that only imported the model (the warm-up before session 12); and the
  prediction asked at once (a child that has not finished loading: the cold path).
  ``--prediction`` runs this part alone.

at charges 0.3, 0.6 and 1.0 (Earth, the default friction pair).

Run with the project venv: ``.venv/bin/python benchmarks/bench_landing.py [--cold]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

import bench_takeoff
from bench_takeoff import timed

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics import simulate_hop
from hopper_core.dynamics.contact_model import tumble
from hopper_core.dynamics.landing import LandingOptions, simulate_landing
from hopper_core.dynamics.rest_plan import clear_rest_tables, plan_rest_point, rest_table
from hopper_core.dynamics.righting import self_right
from hopper_core.dynamics.worker import PredictionWorker, child_pool, predict
from hopper_core.params import HopperParams, load_params
from hopper_core.robot import MODE_WHEEL, NO_LOAD_SPEED_RAD_S, ServoSetpoint, load_servo_table
from hopper_core.world import HopperWorld, StandInServos, WorldParams

REPEATS = 9
CHARGES = (0.3, 0.6, 1.0)


def row(name: str, best_median: tuple[float, float]) -> None:
    best, median = best_median
    print(f"  {name:<44s} best {best * 1e3:8.1f} ms   median {median * 1e3:8.1f} ms")


def first_call(cold: bool) -> None:
    with tempfile.TemporaryDirectory() as cache:
        imp, first, second = bench_takeoff.first_call(cache if cold else None)
    label = "cold numba cache (compile)" if cold else "warm numba cache (load)"
    print(
        f"first call, {label}: import {imp:.2f} s, first hop {first:.2f} s, "
        f"second {second * 1e3:.0f} ms"
    )


def main() -> None:
    p = load_params()
    load = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if "--prediction" in sys.argv:
        for c in CHARGES:
            bench_prediction(p, c)
        return
    first_call("--cold" in sys.argv)
    simulate_hop(p)  # warm every kernel in this process
    for c in CHARGES:
        bench_charge(p, c)
    bench_plan(p)
    for c in CHARGES:
        bench_prediction(p, c)


def retract_and_charge_s(charge: float, dt_s: float = 0.01) -> tuple[float, float]:
    """(retract s, charge s) of the simulated world with the packaged servo table: the screw
    at full speed back until the pawl engages, then forward to ``charge``."""
    table = load_servo_table()
    servos = StandInServos(table)
    world = HopperWorld(table, servos, params=WorldParams())
    servos.command(ServoSetpoint(id=1, mode=MODE_WHEEL, goal=-NO_LOAD_SPEED_RAD_S))
    while not world.pawl_engaged:
        world.step(dt_s)
    retract = world.time_s
    servos.command(ServoSetpoint(id=1, mode=MODE_WHEEL, goal=NO_LOAD_SPEED_RAD_S))
    while world.nut < charge:
        world.step(dt_s)
    return retract, world.time_s - retract


def bench_prediction(p: HopperParams, c: float, repeats: int = 3) -> None:
    """The cycle's prediction: the child warmed at the hop's start, asked once locked (best
    and median of ``repeats`` hops, each with a new child as the cycle's)."""
    g, mu_s, mu_d = EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D
    retract, charge = retract_and_charge_s(c)
    waits: list[float] = []
    import_only: list[float] = []
    cold: list[float] = []
    worker = PredictionWorker()
    for _ in range(repeats):
        worker.warm()
        time.sleep(retract + charge)  # the child loads the kernel while the spring charges
        t0 = time.perf_counter()
        result = worker.submit(p, c, g, mu_s, mu_d).result()
        waits.append(time.perf_counter() - t0)
        worker.stop()
        # The warm-up before: the import alone (numba then loads each function at its first
        # call, in the prediction).
        with child_pool() as pool:
            pool.submit(exec, "import hopper_core.dynamics.hop").result()
            time.sleep(retract + charge)
            t0 = time.perf_counter()
            pool.submit(predict, p, c, g, mu_s, mu_d).result()
            import_only.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        worker.warm()
        worker.submit(p, c, g, mu_s, mu_d).result()
        cold.append(time.perf_counter() - t0)
        worker.stop()
    assert result.rest is not None
    print(
        f"prediction at charge {c:.1f} (rest {result.rest.rest_x_m:.3f} m "
        f"{result.rest.pose.value}): retract {retract:.1f} s + charge {charge:.1f} s in the "
        f"simulated world, then"
    )
    row("  the release waits (warmed child)", (min(waits), statistics.median(waits)))
    row("  with an import-only warm-up", (min(import_only), statistics.median(import_only)))
    row("  asked at once in a new child", (min(cold), statistics.median(cold)))


def bench_plan(p: HopperParams) -> None:
    """The rest table's build and one plan on it."""
    g, mu_s, mu_d = EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D
    clear_rest_tables()
    t0 = time.perf_counter()
    table = rest_table(p, g, mu_s, mu_d)
    build = time.perf_counter() - t0
    print(
        f"rest table: {len(table.points)} charges in {build:.2f} s "
        f"({build / len(table.points) * 1e3:.0f} ms each), branches {table.branches()}, "
        f"reachable {table.reachable()[0]:.3f} .. {table.reachable()[1]:.3f} m"
    )
    lo, _ = table.branches()[0]
    wanted = 0.5 * (table.points[lo].end_x_m + table.points[lo + 1].end_x_m)
    row(
        f"plan_rest_point({wanted:.3f} m), table built",
        timed(REPEATS, lambda: plan_rest_point(p, wanted, g, mu_s, mu_d, table=table)),
    )
    row(
        "plan_rest_point out of reach (refusal)",
        timed(REPEATS, lambda: plan_rest_point(p, 5.0, g, mu_s, mu_d, table=table)),
    )


def bench_charge(p: HopperParams, c: float) -> None:
    """The rows of one charge."""
    g, mu_s, mu_d = EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D
    takeoff = simulate_hop(p, c, g, mu_s, mu_d, to_rest=False)
    run = simulate_landing(p, takeoff, LandingOptions())
    rest = run.rest
    print(
        f"charge {c:.1f}: {rest.pose.value}, rest {rest.rest_x_m:.3f} m, legs lock "
        f"{run.lock_reason} at {rest.lock_time_s:.3f} s after {len(run.flex_t) - 1} flight "
        f"steps, {run.tumble.steps} contact steps, righting "
        f"{'ok' if rest.righting and rest.righting.success else rest.righting}; "
        f"toe stances {[(round(st.t0, 4), round(st.t, 4)) for st in run.stances]}"
    )
    row(
        "takeoff (release -> liftoff)",
        timed(REPEATS, lambda: simulate_hop(p, c, g, mu_s, mu_d, flight=False)),
    )
    row(
        "takeoff + paper flight/impact (to_rest=False)",
        timed(REPEATS, lambda: simulate_hop(p, c, g, mu_s, mu_d, to_rest=False)),
    )
    row(
        "landing to rest + righting (simulate_landing)",
        timed(REPEATS, lambda: simulate_landing(p, takeoff, LandingOptions())),
    )
    row(
        "  of it: without the righting",
        timed(REPEATS, lambda: simulate_landing(p, takeoff, LandingOptions(righting=False))),
    )
    row(
        "  without the righting and the toe stance",
        timed(
            REPEATS,
            lambda: simulate_landing(p, takeoff, LandingOptions(righting=False, toe_stance=False)),
        ),
    )
    row(
        "  of it: the tumble alone",
        timed(
            REPEATS,
            lambda: tumble(
                run.body, run.lock_state, gravity=g, mu_s=mu_s, mu_d=mu_d, restitution=0.2
            ),
        ),
    )
    if rest.righting is not None:
        row(
            "  of it: the righting alone",
            timed(
                REPEATS,
                lambda: self_right(
                    run.body, run.tumble.state, gravity=g, mu_s=mu_s, mu_d=mu_d, restitution=0.2
                ),
            ),
        )
    row(
        "simulate_hop as the sim and cycle call it",
        timed(REPEATS, lambda: simulate_hop(p, c, g, mu_s, mu_d)),
    )


if __name__ == "__main__":
    main()
