"""Parameter sweeps (the paper's Fig. 8 μs/μd map and any grid), run on any Executor.

``sweep`` takes any :class:`concurrent.futures.Executor`: the default is a local process pool;
a ``dask.distributed`` client's ``client.get_executor()`` runs the same grid on a cluster.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import fields
from typing import Any

from tqdm import tqdm

from hopper_core.dynamics.hop import simulate_hop
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.errors import ConfigError, HopperError
from hopper_core.params import HopperParams

__all__ = ["SWEEP_KEYS", "friction_grid", "grid", "sweep", "sweep_point"]

#: Hop settings a grid point may set besides parameter fields.
SWEEP_KEYS = ("charge", "gravity", "mu_s", "mu_d")
_OUTPUTS = (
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
            gravity=float(point.get("gravity", 9.81)),
            mu_s=float(point.get("mu_s", 1.1)),
            mu_d=float(point.get("mu_d", 0.7)),
            options=options,
            flight=False,
        )
    except HopperError as e:
        out["error"] = str(e)
        for key in _OUTPUTS:
            out[key] = math.nan
        return out
    report = res.report()
    for key in _OUTPUTS:
        out[key] = report[key]
    return out


def sweep(  # noqa: PLR0917
    params: HopperParams,
    points: Sequence[Mapping[str, float]],
    executor: Executor | None = None,
    options: IntegratorOptions | None = None,
    progress: bool = True,
    max_workers: int = 2,
) -> list[dict[str, Any]]:
    """Simulate every grid point (in order) on ``executor`` (default: a local process pool)."""
    opts = options or IntegratorOptions()
    jobs = [(params, dict(pt), opts) for pt in points]
    own = executor is None
    pool: Executor = ProcessPoolExecutor(max_workers=max_workers) if own else executor  # type: ignore[assignment]
    try:
        futures = [pool.submit(sweep_point, job) for job in jobs]
        bar = tqdm(total=len(futures), disable=not progress, desc="sweep", unit="hop")
        results: list[dict[str, Any]] = []
        for fut in futures:
            results.append(fut.result())
            bar.update(1)
        bar.close()
        return results
    finally:
        if own:
            pool.shutdown()
