"""Parameter sweeps (the paper's Fig. 8 μs/μd map and any grid), run on any Executor.

``sweep`` takes any :class:`concurrent.futures.Executor`: the default is a local process pool;
a ``dask.distributed`` client's ``client.get_executor()`` runs the same grid on a cluster.
Points travel in batches (:func:`batched_map`), one task per batch, so that the fixed cost of
a task (pickling, scheduling, a round trip: about 1-3 ms on a local cluster) stays a small
fraction of the work it carries (a hop is 3-10 ms): by default each task carries at least
:data:`MIN_BATCH` points and there are about :data:`TASKS_PER_WORKER` tasks per worker, so the
slowest batch does not hold the rest up for long. The fit
(:mod:`hopper_core.dynamics.fit`) evaluates its candidates through the same function.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import fields
from typing import Any, TypeVar

from tqdm import tqdm

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics.hop import simulate_hop
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.errors import ConfigError, HopperError
from hopper_core.params import HopperParams

__all__ = [
    "MIN_BATCH",
    "REPORT_KEYS",
    "SWEEP_KEYS",
    "TASKS_PER_WORKER",
    "batch_sizes",
    "batched_map",
    "friction_grid",
    "grid",
    "run_batch",
    "sweep",
    "sweep_point",
]

T = TypeVar("T")
R = TypeVar("R")

#: Fewest points per task: 8 hops of >= 3 ms against a task overhead of <= 2 ms keeps the
#: overhead below 10 % (benchmarks/bench_sweep.py measures it).
MIN_BATCH = 8
#: Tasks per worker when there are many points (load balance against per-task overhead).
TASKS_PER_WORKER = 4

#: Hop settings a grid point may set besides parameter fields.
SWEEP_KEYS = ("charge", "gravity", "mu_s", "mu_d")
#: The report keys (:meth:`HopResult.report`) each sweep row carries.
REPORT_KEYS = (
    "takeoff_speed_mps",
    "takeoff_angle_deg",
    "takeoff_duration_s",
    "range_m",
    "apex_m",
    "slide_m",
    "s1_initial_m",
    "peak_fn_n",
    "peak_ft_n",
    "spring_energy_j",
)


def grid(**axes: Iterable[float]) -> list[dict[str, float]]:
    """Cartesian product of named axes, e.g. ``grid(mu_s=[1, 1.1], k_npm=[800, 900])``."""
    names = list(axes)
    values = [list(v) for v in axes.values()]
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]


def friction_grid(mu_s_values: Sequence[float], n_mu_d: int = 8) -> list[dict[str, float]]:
    """The Fig. 8 grid: for each μs, μd from 0.3 μs up to μs (μd ≤ μs)."""
    points = []
    for mu_s in mu_s_values:
        for i in range(n_mu_d):
            mu_d = mu_s * (0.3 + 0.7 * i / max(n_mu_d - 1, 1))
            points.append({"mu_s": float(mu_s), "mu_d": float(mu_d)})
    return points


def sweep_point(
    args: tuple[HopperParams, Mapping[str, float], IntegratorOptions],
) -> dict[str, Any]:
    """Run one grid point (top level so process pools can pickle it)."""
    params, point, options = args
    names = {f.name for f in fields(params)}
    overrides = {k: v for k, v in point.items() if k not in SWEEP_KEYS}
    unknown = [k for k in overrides if k not in names]
    if unknown:
        raise ConfigError(f"unknown sweep axis {unknown[0]!r}")
    p = params.replace(**overrides) if overrides else params
    out: dict[str, Any] = dict(point)
    try:
        res = simulate_hop(
            p,
            charge=float(point.get("charge", 1.0)),
            gravity=float(point.get("gravity", EARTH_GRAVITY_MPS2)),
            mu_s=float(point.get("mu_s", DEFAULT_MU_S)),
            mu_d=float(point.get("mu_d", DEFAULT_MU_D)),
            options=options,
            flight=False,
        )
    except HopperError as e:
        out["error"] = str(e)
        for key in REPORT_KEYS:
            out[key] = math.nan
        return out
    report = res.report()
    for key in REPORT_KEYS:
        out[key] = report[key]
    return out


def batch_sizes(n_items: int, workers: int, min_batch: int = MIN_BATCH) -> list[int]:
    """Sizes of consecutive batches for ``n_items`` over ``workers`` (sum = ``n_items``)."""
    if n_items <= 0:
        return []
    n_tasks = max(1, min(workers * TASKS_PER_WORKER, n_items // max(min_batch, 1)))
    base, extra = divmod(n_items, n_tasks)
    return [base + (1 if i < extra else 0) for i in range(n_tasks)]


def run_batch(fn: Callable[[T], R], items: Sequence[T]) -> list[R]:
    """Apply ``fn`` to each item in order: one task's work (top level so pools can pickle it)."""
    return [fn(item) for item in items]


def _workers_of(executor: Executor, default: int) -> int:
    for attr in ("_max_workers", "num_workers"):
        n = getattr(executor, attr, None)
        if isinstance(n, int) and n > 0:
            return n
    client = getattr(executor, "_client", None)
    if client is not None:
        try:
            return max(1, int(sum(client.nthreads().values())))
        except Exception:
            return default
    return default


def batched_map(  # noqa: PLR0917
    executor: Executor,
    fn: Callable[[T], R],
    items: Sequence[T],
    workers: int | None = None,
    min_batch: int = MIN_BATCH,
    on_batch: Callable[[int], None] | None = None,
) -> list[R]:
    """``[fn(x) for x in items]`` in order, one executor task per batch of items.

    ``workers`` defaults to what the executor reports (a process pool's size, a dask client's
    threads). ``on_batch(n)`` is called as each batch's ``n`` results arrive (progress).
    """
    n_workers = workers or _workers_of(executor, 2)
    futures: list[Future[list[R]]] = []
    start = 0
    for size in batch_sizes(len(items), n_workers, min_batch):
        futures.append(executor.submit(run_batch, fn, list(items[start : start + size])))
        start += size
    out: list[R] = []
    for fut in futures:
        chunk = fut.result()
        out.extend(chunk)
        if on_batch is not None:
            on_batch(len(chunk))
    return out


def sweep(  # noqa: PLR0917
    params: HopperParams,
    points: Sequence[Mapping[str, float]],
    executor: Executor | None = None,
    options: IntegratorOptions | None = None,
    progress: bool = True,
    max_workers: int = 2,
) -> list[dict[str, Any]]:
    """Simulate every grid point (in order) on ``executor`` (default: a local process pool).

    Points go out in batches (:func:`batched_map`); ``max_workers`` sizes the default pool and,
    with an executor given, is only a fallback when the executor cannot say its size.
    """
    opts = options or IntegratorOptions()
    jobs = [(params, dict(pt), opts) for pt in points]
    own = executor is None
    pool: Executor = ProcessPoolExecutor(max_workers=max_workers) if own else executor  # type: ignore[assignment]
    try:
        bar = tqdm(total=len(jobs), disable=not progress, desc="sweep", unit="hop")
        workers = max_workers if own else _workers_of(pool, max_workers)
        results = batched_map(pool, sweep_point, jobs, workers=workers, on_batch=bar.update)
        bar.close()
        return results
    finally:
        if own:
            pool.shutdown()
