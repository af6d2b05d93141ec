"""Planning a hop by its predicted rest (and stand) point: the table, its branches, the
inverse and its refusals."""

from __future__ import annotations

import functools
import math
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from _dynamics_helpers import paper_hop, params

from hopper_core.cycle.machine import ErrorCode
from hopper_core.cycle.requests import RequestRefusedError
from hopper_core.dynamics import GRAVITY, rest_plan
from hopper_core.dynamics.rest_plan import (
    MAX_SLOPE_M,
    RestPoint,
    RestTable,
    plan_rest,
    plan_rest_point,
    predict_rest,
    rest_table,
)
from hopper_core.dynamics.result import RestPose
from hopper_core.errors import ConfigError

G = GRAVITY["earth"]
MU_S, MU_D = 1.1, 0.7


@functools.cache
def near_full() -> RestTable:
    """A short table (charges 0.85-1.0 every 0.05): the heel-first branch and its jump."""
    return rest_table(params(), G, MU_S, MU_D, low_charge=0.85, step=0.05)


def _point(charge: float, end: float, pose: RestPose = RestPose.ON_SIDE) -> RestPoint:
    return RestPoint(charge, end - 0.1, pose, "toe", True, end)


def test_the_rest_of_a_charge_is_the_landing_models() -> None:
    full = predict_rest(params(), 1.0, G, MU_S, MU_D)
    rest = paper_hop().rest
    assert rest is not None and rest.righting is not None and rest.righting.success
    assert full.rest_x_m == rest.rest_x_m and full.pose is rest.pose
    assert full.end_x_m == pytest.approx(rest.rest_x_m + rest.righting.com_shift_m, abs=1e-12)
    assert full.usable


def test_branches_are_smooth_rising_stretches_of_one_kind_of_tumble() -> None:
    pts = (
        _point(0.0, 0.5),
        _point(0.1, 0.6),
        _point(0.2, 0.7),
        _point(0.3, 0.6),  # falls: not a branch
        _point(0.4, 0.68),
        _point(0.5, 0.68 + 1.01 * MAX_SLOPE_M * 0.1),  # too steep: a jump
        _point(0.6, 1.2, RestPose.ON_BACK),  # another pose
        RestPoint(0.7, 1.3, RestPose.ON_BACK, "toe", False, math.nan),  # cannot be righted
    )
    table = RestTable(G, MU_S, MU_D, pts)
    assert table.branches() == [(0, 2), (3, 4)]
    assert table.reachable() == (0.5, 0.7)
    assert table.segments_for(0.65) == [3, 1]  # both bracket it, the flatter first
    assert table.segments_for(0.8) == []


def test_the_planned_charge_lands_where_asked_on_a_branch() -> None:
    table = near_full()
    assert table.branches(), "the packaged file has a branch near full charge"
    lo, hi = table.branches()[0]
    a, b = table.points[lo], table.points[lo + 1]
    wanted = 0.5 * (a.end_x_m + b.end_x_m)
    plan = plan_rest_point(params(), wanted, G, MU_S, MU_D, table=table)
    assert plan.refusal == "" and a.charge < plan.charge < b.charge
    assert plan.predicted is not None
    assert abs(plan.predicted.end_x_m - wanted) <= 5e-3
    # The model agrees with the plan's prediction, and the plain shape carries the same charge.
    again = predict_rest(params(), plan.charge, G, MU_S, MU_D)
    assert again == plan.predicted
    assert plan_rest(params(), wanted, G, MU_S, MU_D, table.reachable(), table) == (
        plan.charge,
        table.reachable(),
    )
    # The table is a plain value: a process can build it once and hand it on (pickle).
    assert repr(pickle.loads(pickle.dumps(table))) == repr(table)  # (NaN != NaN)
    del hi


def test_a_rest_out_of_reach_or_in_a_gap_is_refused_with_its_reason() -> None:
    table = near_full()
    reach = table.reachable()
    far = plan_rest_point(params(), reach[1] + 0.5, G, MU_S, MU_D, table=table)
    assert math.isnan(far.charge) and "not reachable" in far.refusal
    assert f"{reach[0]:.3f} .. {reach[1]:.3f}" in far.refusal
    charge, interval = plan_rest(params(), reach[1] + 0.5, G, MU_S, MU_D, table=table)
    assert math.isnan(charge) and interval == reach
    # Given the interval (as the cycle passes plan_range's), no table is needed to refuse.
    assert plan_rest(params(), 9.0, G, MU_S, MU_D, (0.9, 1.3)) == (
        pytest.approx(math.nan, nan_ok=True),
        (0.9, 1.3),
    )
    # A gap: inside the interval, between two branches (synthetic, so it surely exists).
    pts = (_point(0.0, 0.5), _point(0.1, 0.6), _point(0.2, 1.2), _point(0.3, 1.3))
    gapped = RestTable(G, MU_S, MU_D, pts)
    assert gapped.branches() == [(0, 1), (2, 3)] and gapped.reachable() == (0.5, 1.3)
    gap = plan_rest_point(params(), 0.75, G, MU_S, MU_D, table=gapped)
    assert math.isnan(gap.charge) and "smooth branch" in gap.refusal
    # The cycle's planner raises it, words and all (a refusal, not a NaN charge to hop).
    with pytest.raises(RequestRefusedError, match="smooth branch") as refused:
        plan_rest(params(), 0.75, G, MU_S, MU_D, table=gapped)
    assert refused.value.code == ErrorCode.INVALID_ARGUMENT
    # No branch at all (the Moon's table on the planner's grid): refused with why, too.
    down = tuple(
        RestPoint(c, 1.0 + c, RestPose.ON_BACK, "trunk", False, math.nan) for c in (0.5, 0.6)
    )
    with pytest.raises(RequestRefusedError, match="no charge whose hop ends standing again"):
        plan_rest(params(), 1.2, G, MU_S, MU_D, table=RestTable(G, MU_S, MU_D, down))
    with pytest.raises(ConfigError, match="positive"):
        plan_rest_point(params(), -1.0, G, MU_S, MU_D, table=table)
    with pytest.raises(ConfigError, match="grid"):
        rest_table(params(), G, MU_S, MU_D, low_charge=1.2)


def test_the_planner_imports_without_the_model() -> None:
    """The cycle can import the planner onboard: only predict_rest loads the kernel."""
    code = (
        "import sys, hopper_core.dynamics.rest_plan; "
        "print('numba' in sys.modules, 'hopper_core.dynamics.hop' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"


def test_a_table_kept_on_disk_is_read_back_and_only_for_the_same_inputs_and_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    kw = {"low_charge": 0.85, "step": 0.05}
    rest_plan.clear_rest_tables()  # this process's copy: the disk is what is tested
    built = rest_table(params(), G, MU_S, MU_D, cache_dir=tmp_path, **kw)
    (kept,) = tmp_path.glob("rest-*.json")
    rest_plan.clear_rest_tables()

    def no_model(*_a: object) -> RestPoint:
        raise AssertionError("the model ran: the kept table was not used")

    monkeypatch.setattr(rest_plan, "predict_rest", no_model)
    read = rest_table(params(), G, MU_S, MU_D, cache_dir=tmp_path, **kw)
    assert [repr(p) for p in read.points] == [repr(p) for p in built.points]
    assert read.reachable() == built.reachable() and read.branches() == built.branches()
    assert rest_plan.cached_rest_table(params(), G, MU_S, MU_D, tmp_path, **kw) is not None
    # Another gravity, another model version, a damaged file: not this table.
    assert rest_plan.cached_rest_table(params(), 1.62, MU_S, MU_D, tmp_path, **kw) is None
    with monkeypatch.context() as m:
        m.setattr(rest_plan, "_model_digest", lambda: "an edited landing model")
        assert rest_plan.cached_rest_table(params(), G, MU_S, MU_D, tmp_path, **kw) is None
    kept.write_text('{"points": [')
    assert rest_plan.cached_rest_table(params(), G, MU_S, MU_D, tmp_path, **kw) is None
    rest_plan.clear_rest_tables()
    with pytest.raises(AssertionError, match="the model ran"):
        rest_table(params(), G, MU_S, MU_D, cache_dir=tmp_path, **kw)
