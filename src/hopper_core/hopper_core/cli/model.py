"""``hopper-model``: the takeoff dynamics from the command line (no ROS needed).

Subcommands: ``takeoff`` (one hop, report or ``--json``), ``plots`` (the paper's figures from
our model), ``sweep`` (Fig. 8 map or any parameter grid, in parallel) and ``plan`` (the charge
level for a requested hop length).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hopper_core.dynamics import plan_charge, resolve_gravity, simulate_hop
from hopper_core.dynamics.plots import write_all
from hopper_core.dynamics.sweep import friction_grid, grid, sweep
from hopper_core.errors import HopperError
from hopper_core.params import HopperParams, load_params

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
    n.add_argument("--json", action="store_true")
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

    charge, res = plan_charge(params, args.range_m, gravity, args.mu_s, args.mu_d)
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


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``hopper-model``; returns the process exit code."""
    args = _parser().parse_args(argv)
    try:
        params = load_params(args.params)
        gravity = resolve_gravity(args.gravity)
        handler = {"takeoff": _takeoff, "plots": _plots, "sweep": _sweep, "plan": _plan}
        return handler[args.command](args, params, gravity)
    except HopperError as e:
        print(f"hopper-model: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
