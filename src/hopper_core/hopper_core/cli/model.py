"""``hopper-model``: the takeoff dynamics from the command line (no ROS needed).

Subcommands: ``takeoff`` (one hop, report or ``--json``), ``plots`` (the paper's figures from
our model), ``sweep`` (Fig. 8 map or any parameter grid, in parallel), ``plan`` (the charge
level for a requested hop length, optionally within a slide limit), ``design-check`` (could one
build it: springs, gears, screw, bodies; exit 1 on a failed check) and ``fit`` (identify the
reconstructed entries from observed hops; writes a parameter file and a residual table).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hopper_core.cli.realtime import SystemClock
from hopper_core.dynamics import plan_charge, resolve_gravity, simulate_hop
from hopper_core.dynamics.design import design_check
from hopper_core.dynamics.fit import fit, load_observations, residual_table, write_params_file
from hopper_core.dynamics.plots import write_all
from hopper_core.dynamics.sensitivity import local_sensitivities, plot_tornado
from hopper_core.dynamics.sweep import friction_grid, grid, sweep
from hopper_core.errors import HopperError
from hopper_core.params import HopperParams, load_params
from hopper_core.params.design import load_design

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hopper-model", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--params", type=Path, default=None, help="parameter YAML (default: packaged)"
        )
        p.add_argument("--gravity", default="earth", help="earth, moon, mars or m/s^2")
        p.add_argument("--mu-s", type=float, default=1.1, help="static friction coefficient")
        p.add_argument("--mu-d", type=float, default=0.7, help="dynamic friction coefficient")

    t = sub.add_parser("takeoff", help="simulate one hop and report it")
    common(t)
    t.add_argument("--charge", type=float, default=1.0, help="charge level 0..1")
    t.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("plots", help="write the paper's figures (PNG) from our model")
    common(p)
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--workers", type=int, default=2, help="process-pool size for the sweeps")

    s = sub.add_parser("sweep", help="Fig. 8 slide map or a parameter grid, in parallel")
    common(s)
    s.add_argument("--charge", type=float, default=1.0)
    s.add_argument("--mu-s-values", default="0.6,0.8,1.0,1.1,1.3", help="Fig. 8 μs values")
    s.add_argument("--mu-d-points", type=int, default=8, help="μd samples per μs")
    s.add_argument(
        "--axis",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="sweep a parameter field (e.g. k_npm=800,900) or charge/gravity/mu_s/mu_d",
    )
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--no-progress", action="store_true")
    s.add_argument("--json", action="store_true", help="print the rows as a JSON list")

    n = sub.add_parser("plan", help="charge level for a requested hop range")
    common(n)
    n.add_argument("--range", type=float, required=True, dest="range_m", help="hop length (m)")
    n.add_argument(
        "--max-slide",
        type=float,
        default=None,
        help="also keep the foot slide within this (m), e.g. 0.004 on the Moon",
    )
    n.add_argument("--json", action="store_true")

    d = sub.add_parser("design-check", help="springs, gears, screw and bodies against limits")
    d.add_argument("--params", type=Path, default=None, help="parameter YAML (default: packaged)")
    d.add_argument("--json", action="store_true", help="print one JSON object")

    f = sub.add_parser("fit", help="fit the reconstructed entries to observed hops")
    f.add_argument("--params", type=Path, default=None, help="start file (default: packaged)")
    f.add_argument("--observations", type=Path, required=True, help="observation YAML")
    f.add_argument("--out", type=Path, required=True, help="fitted parameter file to write")
    f.add_argument("--residuals", type=Path, default=None, help="residual table (markdown)")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--generations", type=int, default=60, help="differential-evolution budget")
    f.add_argument("--popsize", type=int, default=8, help="population per free entry")
    f.add_argument("--workers", type=int, default=2, help="local process-pool size")
    f.add_argument(
        "--dask-scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a dask.distributed scheduler (client.get_executor()) instead",
    )
    f.add_argument("--no-progress", action="store_true")

    v = sub.add_parser("sensitivity", help="tornado plot of local sensitivities (PNG)")
    common(v)
    v.add_argument("--out", type=Path, required=True, help="PNG to write")
    v.add_argument("--step", type=float, default=0.01, help="relative step (angles: 0.5 deg)")
    v.add_argument("--workers", type=int, default=2)
    v.add_argument("--json", action="store_true", help="also print the table as JSON")
    return ap


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_report(report: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps({k: _json_safe(v) for k, v in report.items()}, sort_keys=True))
        return
    width = max(len(k) for k in report)
    for key, value in report.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")


def _takeoff(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:

    res = simulate_hop(params, args.charge, gravity, args.mu_s, args.mu_d)
    _print_report(res.report(), args.json)
    return 0


def _parse_axes(items: Sequence[str]) -> dict[str, list[float]]:
    axes: dict[str, list[float]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not values:
            raise HopperError(f"--axis expects NAME=V1,V2,..., got {item!r}")
        axes[name.strip()] = [float(v) for v in values.split(",")]
    return axes


def _sweep(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:

    axes = _parse_axes(args.axis)
    if axes:
        points = grid(**axes)
    else:
        mu_s_values = [float(v) for v in args.mu_s_values.split(",")]
        points = friction_grid(mu_s_values, args.mu_d_points)
    for pt in points:
        pt.setdefault("gravity", gravity)
        pt.setdefault("charge", args.charge)
        if "mu_s" not in pt and "mu_d" not in pt:
            pt["mu_s"], pt["mu_d"] = args.mu_s, args.mu_d
    rows = sweep(params, points, max_workers=args.workers, progress=not args.no_progress)
    if args.json:
        print(json.dumps([{k: _json_safe(v) for k, v in r.items()} for r in rows]))
        return 0
    keys = [k for k in rows[0] if k not in ("gravity", "error")] if rows else []
    print("  ".join(f"{k:>12}" for k in keys))
    for r in rows:
        print(
            "  ".join(
                f"{r[k]:>12.5g}" if isinstance(r[k], float) else f"{r[k]!s:>12}" for k in keys
            )
        )
    return 0


def _plan(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:

    charge, res = plan_charge(
        params, args.range_m, gravity, args.mu_s, args.mu_d, max_slide_m=args.max_slide
    )
    report: dict[str, Any] = {"charge": charge, "requested_range_m": args.range_m}
    report |= {k: v for k, v in res.report().items() if k != "charge"}
    _print_report(report, args.json)
    return 0


def _plots(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:

    res = simulate_hop(params, 1.0, gravity, args.mu_s, args.mu_d)
    points = friction_grid([0.6, 0.8, 1.0, 1.1, 1.3], 6)
    for pt in points:
        pt["gravity"] = gravity
    slide_rows = sweep(params, points, max_workers=args.workers)
    charges = [0.3 + 0.1 * i for i in range(8)]
    charge_points = grid(charge=charges)
    for pt in charge_points:
        pt |= {"gravity": gravity, "mu_s": args.mu_s, "mu_d": args.mu_d}
    charge_rows = sweep(params, charge_points, max_workers=args.workers)
    ranges = [float(r["range_m"]) for r in charge_rows]
    for path in write_all(res, params, slide_rows, charges, ranges, args.out):
        print(path)
    return 0


def _design_check(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:
    report = design_check(params, load_design(args.params), gravity)
    if args.json:
        print(json.dumps(_json_tree(report.as_dict()), sort_keys=True))
    else:
        for c in report.checks:
            mark = "ok  " if c.passed else "FAIL"
            rel = "<=" if c.kind == "max" else ">="
            print(f"{mark} {c.name}: {c.value:.4g} {rel} {c.limit:.4g} {c.unit}  [{c.source}]")
        print()
        for key, value in report.figures.items():
            print(f"  {key:<36} {value:.5g}")
        print("design check:", "passed" if report.passed else "FAILED")
    return 0 if report.passed else 1


def _json_tree(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_tree(v) for v in value]
    return _json_safe(value)


def _fit(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:
    del gravity
    hops = load_observations(args.observations)
    design = load_design(args.params)
    client = None
    if args.dask_scheduler:
        from distributed import Client  # noqa: PLC0415  (optional extra)

        client = Client(args.dask_scheduler)  # type: ignore[no-untyped-call]
        executor: Executor = client.get_executor()  # type: ignore[no-untyped-call]
    else:
        executor = ProcessPoolExecutor(max_workers=args.workers)
    bar = tqdm(total=args.generations, disable=args.no_progress, desc="fit", unit="gen")

    def progress(gen: int, best: float) -> None:
        bar.update(1)
        bar.set_postfix(best=f"{best:.4g}")

    try:
        result = fit(
            params,
            design,
            hops,
            executor,
            seed=args.seed,
            max_generations=args.generations,
            popsize=args.popsize,
            workers=None if client else args.workers,
            clock=SystemClock(),
            progress=progress,
        )
    finally:
        bar.close()
        executor.shutdown()
        if client is not None:
            client.close()  # type: ignore[no-untyped-call]
    ev = result.evaluation
    feasible = ev.violation == 0.0
    header = [
        "Structural parameters of the hopper: the paper's Table 1, reconstructed, then fitted.",
        "Bai, Ge, Chen, Chen, IJARS 9 (2012), doi 10.5772/51930 lost Table 1. Written by",
        f"hopper-model fit --observations {args.observations.name}"
        + (f" --params {args.params.name}" if args.params else "")
        + f" --seed {args.seed} --generations {args.generations} --popsize {args.popsize}",
        f"(cost {ev.cost:.6g}, design checks {'pass' if feasible else 'FAIL'}); see",
        "docs/dynamics.md. Frames and angle conventions: hopper_core/mechanism/linkage.py.",
    ]
    write_params_file(args.out, result.params, result.design, header)
    rows = residual_table(hops, ev)
    table = _residual_markdown(rows)
    if args.residuals is not None:
        args.residuals.write_text(table + "\n", encoding="utf-8")
    print(table)
    wall = result.wall_time_s
    print(
        f"\nfit: {result.evaluations} evaluations, {result.generations} generations, "
        f"wall time {wall:.1f} s, cost {result.start.cost:.4g} -> {ev.cost:.4g}, "
        f"design checks {'pass' if feasible else 'FAIL'}; wrote {args.out}"
    )
    met = all(r["met"] for r in rows)
    return 0 if feasible and met else 1


def _residual_markdown(rows: list[dict[str, Any]]) -> str:
    def fmt(v: Any) -> str:
        return "" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)

    out = [
        "| hop | metric | observed | tolerance | bounds | model | residual | met |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        bounds = f"[{fmt(r['lower']) or '-inf'}, {fmt(r['upper']) or 'inf'}]"
        out.append(
            f"| {r['hop']} | {r['metric']} | {fmt(r['observed'])} | {fmt(r['tolerance'])} | "
            f"{bounds} | {fmt(r['model'])} | {fmt(r['residual'])} | "
            f"{'yes' if r['met'] else '**no**'} |"
        )
    return "\n".join(out)


def _sensitivity(args: argparse.Namespace, params: HopperParams, gravity: float) -> int:
    del gravity
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        sens = local_sensitivities(params, ex, args.step, mu_s=args.mu_s, mu_d=args.mu_d)
    plot_tornado(sens, args.out, rel_step=args.step)
    rows = [{"key": s.key, "step": s.step, "low": s.low, "high": s.high} for s in sens]
    if args.json:
        print(json.dumps(_json_tree(rows)))
    else:
        print(args.out)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``hopper-model``; returns the process exit code."""
    args = _parser().parse_args(argv)
    try:
        params = load_params(args.params)
        gravity = resolve_gravity(getattr(args, "gravity", "earth"))
        handler = {
            "takeoff": _takeoff,
            "plots": _plots,
            "sweep": _sweep,
            "plan": _plan,
            "design-check": _design_check,
            "fit": _fit,
            "sensitivity": _sensitivity,
        }
        return handler[args.command](args, params, gravity)
    except HopperError as e:
        print(f"hopper-model: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
