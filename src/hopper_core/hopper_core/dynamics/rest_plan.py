"""Planning a hop by where the robot comes to rest, not by its COM range (issue 25).

:func:`predict_rest` is the landing model's answer for one charge: where the COM rests after
the tumble (``rest_x_m``, along the heading from the COM at release), in what pose, whether
the self-righting succeeds and where the robot then stands (``end_x_m``: the rest plus the
righting's COM shift; what the cycle's odometry steps by with ``odometry_from_rest``).

:func:`plan_rest` is the inverse, in the shape of :func:`hopper_core.cycle.requests.plan_range`:
``(charge, reachable interval)``, the charge NaN when refused. The rest is **not** monotone in
the charge (a tumble ends on another face where the first body to touch the ground changes:
docs/dynamics.md, "Toe stance"), so the inverse is taken only on the *smooth branches* of a
table over the planner's charges (:func:`rest_table`): neighbouring grid charges whose hops
both end rightable, in the same pose, first touching with the same body, with the stand point
rising by at most :data:`MAX_SLOPE_M` per unit of charge. A distance no branch reaches is
refused (:attr:`RestPlan.refusal` says why), also inside the interval.

Pure functions of their inputs; the table is cached per (parameter file, gravity, friction)
in the process that builds it (:func:`rest_table`), and can be passed in (``table``). Given a
``cache_dir`` it is also kept on disk (:func:`cached_rest_table`, one JSON file per key): the
key holds the parameter file, gravity, friction, the grid and a digest of the landing model's
own source files, so an edited model or file never reads an old table. A robot builds its
table once (5-10 s of the model) instead of in every planning child.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

from hopper_core.cycle.machine import ErrorCode
from hopper_core.cycle.requests import MIN_PLAN_CHARGE, RequestRefusedError
from hopper_core.dynamics.result import RestPose
from hopper_core.errors import ConfigError
from hopper_core.params import HopperParams

__all__ = [
    "GRID_STEP",
    "MAX_SLOPE_M",
    "RestPlan",
    "RestPoint",
    "RestTable",
    "cached_rest_table",
    "clear_rest_tables",
    "plan_rest",
    "plan_rest_point",
    "predict_rest",
    "rest_reach",
    "rest_table",
]

#: The table's charge step (0..1 of full charge). Finer than the rest's jumps are apart
#: (the narrowest smooth stretch of the packaged file is 0.05 wide).
GRID_STEP = 0.025
#: The steepest stand point a branch may have, m per unit of charge (0.1 m per grid step):
#: about twice the COM range's steepest slope; steeper is a jump between two tumbles, where
#: a charge error of the pawl's tolerance (0.02) would move the rest by more than 8 cm.
MAX_SLOPE_M = 4.0
#: The planner's answer is refined until its predicted stand point is this close (m).
PLAN_TOL_M = 5e-3
#: Refinement steps within a branch (bisection on the model).
PLAN_ITERATIONS = 8


@dataclass(frozen=True)
class RestPoint:
    """The landing model's rest for one charge (m along the heading from the COM at release).

    ``end_x_m``: where the COM is once the robot stands again (``rest_x_m`` when it rests
    upright, plus the righting's shift after a righting; NaN when the righting fails or the
    model found no rest). ``touchdown_body``: the body that touched the ground first.
    """

    charge: float
    rest_x_m: float
    pose: RestPose | None
    touchdown_body: str
    righted: bool
    end_x_m: float

    @property
    def usable(self) -> bool:
        """The hop ends with the robot standing again (a goal can go on from there)."""
        return self.righted and math.isfinite(self.end_x_m)


def predict_rest(
    params: HopperParams, charge: float, gravity: float, mu_s: float, mu_d: float
) -> RestPoint:
    """The rest of the hop at ``charge`` (takeoff, toe stance, flight, tumble, righting with
    the packaged servo table: ``simulate_hop(...).rest``, without the paper model's flight,
    which the rest does not use); loads the compiled kernel."""
    from hopper_core.dynamics.hop import simulate_hop  # noqa: PLC0415 - the kernel loads here
    from hopper_core.dynamics.landing import simulate_landing  # noqa: PLC0415

    rest = simulate_landing(
        params, simulate_hop(params, charge, gravity, mu_s, mu_d, flight=False)
    ).rest
    if rest is None or not rest.at_rest:
        return RestPoint(charge, math.nan, None, "", False, math.nan)
    if rest.upright:
        return RestPoint(charge, rest.rest_x_m, rest.pose, rest.touchdown_body, True, rest.rest_x_m)
    r = rest.righting
    ok = r is not None and r.success
    end = rest.rest_x_m + r.com_shift_m if ok and r is not None else math.nan
    return RestPoint(charge, rest.rest_x_m, rest.pose, rest.touchdown_body, ok, end)


@dataclass(frozen=True)
class RestTable:
    """:func:`predict_rest` on a grid of charges, and the smooth branches of its inverse."""

    gravity: float
    mu_s: float
    mu_d: float
    points: tuple[RestPoint, ...]

    def smooth(self, i: int) -> bool:
        """Whether the grid segment from point ``i`` to ``i + 1`` is on a branch."""
        a, b = self.points[i], self.points[i + 1]
        if not (a.usable and b.usable) or a.pose is not b.pose:
            return False
        if a.touchdown_body != b.touchdown_body:
            return False
        rise = b.end_x_m - a.end_x_m
        return 0.0 < rise <= MAX_SLOPE_M * (b.charge - a.charge)

    def branches(self) -> list[tuple[int, int]]:
        """Runs of smooth segments as (first point, last point) index pairs."""
        out: list[tuple[int, int]] = []
        start = None
        for i in range(len(self.points) - 1):
            if self.smooth(i):
                start = i if start is None else start
            elif start is not None:
                out.append((start, i))
                start = None
        if start is not None:
            out.append((start, len(self.points) - 1))
        return out

    def reachable(self) -> tuple[float, float]:
        """The stand points the branches span, m (NaN, NaN without a branch); distances in it
        that no branch reaches are refused too (:meth:`segments_for`)."""
        ends = [self.points[k].end_x_m for lo, hi in self.branches() for k in (lo, hi)]
        return (min(ends), max(ends)) if ends else (math.nan, math.nan)

    def segments_for(self, end_x_m: float) -> list[int]:
        """The smooth segments whose stand points bracket ``end_x_m``, least steep first."""
        hits = []
        for i in range(len(self.points) - 1):
            a, b = self.points[i], self.points[i + 1]
            if self.smooth(i) and a.end_x_m <= end_x_m <= b.end_x_m:
                hits.append(i)
        return sorted(hits, key=lambda i: self.points[i + 1].end_x_m - self.points[i].end_x_m)


_TABLES: dict[tuple[str, float, float, float, float, float], RestTable] = {}


def clear_rest_tables() -> None:
    """Forget the tables this process built (a benchmark's cold build, a changed file)."""
    _TABLES.clear()


#: The modules whose code decides a rest (the takeoff, the stance, the flight, the tumble,
#: the righting, this table): their digest is part of a table's disk key.
_MODEL_SOURCES = (
    "contact_model.py",
    "flight_kernel.py",
    "hop.py",
    "kernel.py",
    "landing.py",
    "model.py",
    "rest_plan.py",
    "result.py",
    "righting.py",
    "toe_stance.py",
)


def _model_digest() -> str:
    here = Path(__file__).parent
    h = hashlib.sha256()
    for name in _MODEL_SOURCES:
        h.update(name.encode())
        h.update((here / name).read_bytes())
    return h.hexdigest()


def _table_key(  # noqa: PLR0917
    params: HopperParams, gravity: float, mu_s: float, mu_d: float, low: float, step: float
) -> str:
    """The disk key of a table: everything its points depend on."""
    text = json.dumps(
        [repr(params), gravity, mu_s, mu_d, low, step, _model_digest()], sort_keys=True
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _point_from(row: dict[str, object]) -> RestPoint:
    pose = row["pose"]
    return RestPoint(
        charge=float(row["charge"]),  # type: ignore[arg-type]
        rest_x_m=float(row["rest_x_m"]),  # type: ignore[arg-type]
        pose=None if pose is None else RestPose(pose),
        touchdown_body=str(row["touchdown_body"]),
        righted=bool(row["righted"]),
        end_x_m=float(row["end_x_m"]),  # type: ignore[arg-type]
    )


def _read_cached(path: Path, gravity: float, mu_s: float, mu_d: float) -> RestTable | None:
    """The table stored at ``path``, or None (missing, unreadable or not a table: rebuilt)."""
    try:
        rows = json.loads(path.read_text())["points"]
        points = tuple(_point_from(r) for r in rows)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return RestTable(gravity, mu_s, mu_d, points) if points else None


def _write_cached(path: Path, table: RestTable) -> None:
    """Store ``table`` atomically (a reader sees the old file or the whole new one)."""
    rows = [{**asdict(p), "pose": None if p.pose is None else p.pose.value} for p in table.points]
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump({"points": rows}, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cached_rest_table(  # noqa: PLR0917
    params: HopperParams,
    gravity: float,
    mu_s: float,
    mu_d: float,
    cache_dir: str | Path,
    low_charge: float = MIN_PLAN_CHARGE,
    step: float = GRID_STEP,
) -> RestTable | None:
    """The table kept in ``cache_dir`` for these inputs, without building one (None when
    there is none): what the cycle can know of its reach without the model's kernel."""
    key = _table_key(params, gravity, mu_s, mu_d, low_charge, step)
    return _read_cached(Path(cache_dir) / f"rest-{key}.json", gravity, mu_s, mu_d)


def rest_table(  # noqa: PLR0917
    params: HopperParams,
    gravity: float,
    mu_s: float,
    mu_d: float,
    low_charge: float = MIN_PLAN_CHARGE,
    step: float = GRID_STEP,
    cache_dir: str | Path | None = None,
) -> RestTable:
    """:func:`predict_rest` from ``low_charge`` to a full charge every ``step`` (cached in this
    process per parameter file, gravity, friction and grid, and in ``cache_dir`` when given);
    by default over the charges the cycle's range planner uses (from
    ``requests.MIN_PLAN_CHARGE``)."""
    if not (0.0 < low_charge < 1.0 and 0.0 < step <= 1.0 - low_charge):
        raise ConfigError(f"no grid from charge {low_charge!r} to 1 in steps of {step!r}")
    key = (repr(params), gravity, mu_s, mu_d, low_charge, step)
    table = _TABLES.get(key)
    if table is None and cache_dir is not None:
        table = cached_rest_table(params, gravity, mu_s, mu_d, cache_dir, low_charge, step)
    if table is None:
        n = round((1.0 - low_charge) / step)
        charges = [low_charge + (1.0 - low_charge) * k / n for k in range(n + 1)]
        points = tuple(predict_rest(params, c, gravity, mu_s, mu_d) for c in charges)
        table = RestTable(gravity, mu_s, mu_d, points)
    if cache_dir is not None:  # kept for the next process (also one this process built before)
        disk_key = _table_key(params, gravity, mu_s, mu_d, low_charge, step)
        path = Path(cache_dir) / f"rest-{disk_key}.json"
        if not path.exists():
            _write_cached(path, table)
    _TABLES[key] = table
    return table


def rest_reach(
    params: HopperParams, gravity: float, mu_s: float, mu_d: float, cache_dir: str | Path | None
) -> tuple[float, float]:
    """The stand points a plan by rest reaches (:meth:`RestTable.reachable`), building the
    table (and keeping it in ``cache_dir``) if it is not known: what the cycle learns at start
    in a child process, so an operator sees the reach before asking for a distance."""
    return rest_table(params, gravity, mu_s, mu_d, cache_dir=cache_dir).reachable()


@dataclass(frozen=True)
class RestPlan:
    """The planner's answer: ``charge`` (NaN when refused), the model's ``predicted`` rest for
    it, the ``reachable`` interval of stand points (m) and, when refused, ``refusal`` in words."""

    charge: float
    predicted: RestPoint | None
    reachable: tuple[float, float]
    refusal: str


def plan_rest_point(  # noqa: PLR0917
    params: HopperParams,
    end_x_m: float,
    gravity: float,
    mu_s: float,
    mu_d: float,
    table: RestTable | None = None,
    tol_m: float = PLAN_TOL_M,
) -> RestPlan:
    """The charge after whose hop (tumble and righting included) the robot stands
    ``end_x_m`` ahead of where its COM was at release; see the module docstring."""
    if not (math.isfinite(end_x_m) and end_x_m > 0.0):
        raise ConfigError(f"requested rest distance must be positive (m), got {end_x_m!r}")
    tab = table or rest_table(params, gravity, mu_s, mu_d)
    reach = tab.reachable()
    segments = tab.segments_for(end_x_m)
    if not segments:
        if math.isnan(reach[0]):
            why = "the model gives no charge whose hop ends standing again on a smooth branch"
        elif reach[0] <= end_x_m <= reach[1]:
            spans = ", ".join(
                f"{tab.points[lo].end_x_m:.3f}..{tab.points[hi].end_x_m:.3f}"
                for lo, hi in tab.branches()
            )
            why = (
                f"no charge rests the robot {end_x_m:.3f} m ahead on a smooth branch of the "
                f"landing model (it reaches {spans} m; between them the rest jumps with the "
                "charge, or the robot cannot right itself)"
            )
        else:
            why = (
                f"rest distance {end_x_m:.3f} m is not reachable: the landing model gives "
                f"{reach[0]:.3f} .. {reach[1]:.3f} m for this gravity and friction"
            )
        return RestPlan(math.nan, None, reach, why)
    i = segments[0]
    lo, hi = tab.points[i], tab.points[i + 1]
    best = lo if abs(lo.end_x_m - end_x_m) <= abs(hi.end_x_m - end_x_m) else hi
    for _ in range(PLAN_ITERATIONS):
        if abs(best.end_x_m - end_x_m) <= tol_m:
            break
        # Regula falsi inside the bracket, which stays on the branch.
        f = (end_x_m - lo.end_x_m) / (hi.end_x_m - lo.end_x_m)
        c = lo.charge + min(max(f, 0.1), 0.9) * (hi.charge - lo.charge)
        mid = predict_rest(params, c, gravity, mu_s, mu_d)
        if not mid.usable or mid.pose is not lo.pose or mid.touchdown_body != lo.touchdown_body:
            break  # a jump inside the grid step: keep the best end of it
        if abs(mid.end_x_m - end_x_m) < abs(best.end_x_m - end_x_m):
            best = mid
        if mid.end_x_m < end_x_m:
            lo = mid
        else:
            hi = mid
    return RestPlan(best.charge, best, reach, "")


def plan_rest(  # noqa: PLR0917
    params: HopperParams,
    end_x_m: float,
    gravity: float,
    mu_s: float,
    mu_d: float,
    reachable: tuple[float, float] | None = None,
    table: RestTable | None = None,
    cache_dir: str | Path | None = None,
) -> tuple[float, tuple[float, float]]:
    """(charge, reachable interval) for a wanted stand point, in the shape of
    :func:`hopper_core.cycle.requests.plan_range` (same positional arguments): the charge is
    NaN outside the interval; inside it, where no smooth branch reaches (or when there is no
    branch at all: the Moon's table on this grid), the refusal is raised
    with :func:`plan_rest_point`'s words (``RequestRefusedError``, INVALID_ARGUMENT), as
    ``plan_range`` raises for a range no charge hops. ``reachable`` (an interval this returned before)
    refuses a distance outside it without building the table; ``table``: one built before
    (:func:`rest_table`; a child process that plans once builds it in 5-10 s, or reads it from
    ``cache_dir``)."""
    if reachable is not None and not reachable[0] <= end_x_m <= reachable[1]:
        return math.nan, reachable
    tab = table or rest_table(params, gravity, mu_s, mu_d, cache_dir=cache_dir)
    plan = plan_rest_point(params, end_x_m, gravity, mu_s, mu_d, tab)
    lo, hi = plan.reachable
    if math.isnan(plan.charge) and (math.isnan(lo) or lo <= end_x_m <= hi):
        raise RequestRefusedError(ErrorCode.INVALID_ARGUMENT, plan.refusal)
    return plan.charge, plan.reachable
