"""The fit: observation files, determinism for a seed, the written parameter file."""

from __future__ import annotations

import functools
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from _dynamics_helpers import params

from hopper_core.dynamics.fit import (
    FIT_VARIABLES,
    FitObjective,
    FitResult,
    current_values,
    fit,
    load_observations,
    residual_table,
    write_params_file,
)
from hopper_core.errors import ConfigError
from hopper_core.params import SPEC, default_params_path, load_params
from hopper_core.params.design import load_design

PAPER = default_params_path().parent / "observations" / "paper.yaml"
FIT_START = default_params_path().parent / "fit_start.yaml"
RECONSTRUCTION = default_params_path().parent / "reconstruction.yaml"


def test_paper_observations_hold_the_papers_figures() -> None:
    hops = load_observations(PAPER)
    first = {o.metric: o for o in hops[0].observations}
    assert first["range_m"].value == 1.0 and first["apex_m"].value == 0.3
    assert first["s1_initial_m"].value == 0.087
    assert [h.mu_s for h in hops] == [1.1, 1.0, 0.97]


def test_bad_observation_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "o.yaml"
    f.write_text("schema: hopper-observations/1\nhops:\n  - observed: {colour: {value: 1}}\n")
    with pytest.raises(ConfigError, match="unknown metric"):
        load_observations(f)


def test_hard_limits_are_read_and_make_a_candidate_infeasible(tmp_path: Path) -> None:
    # The figures tests/core asserts of the shipped file are limits, not targets.
    first = {o.metric: o for o in load_observations(PAPER)[0].observations}
    trunk = first["trunk_rotation_deg"]
    assert trunk.hard_upper == 5.0 and trunk.upper is not None and trunk.upper < 5.0
    assert trunk.excess(4.9) == 0.0 and trunk.met(4.4) and not trunk.met(4.9)
    assert trunk.excess(5.25) == pytest.approx(0.25 / trunk.tolerance)
    assert not trunk.met(5.1)
    assert first["range_m"].hard_lower == 0.9 and first["range_m"].hard_upper == 1.1
    threshold = {h.mu_s: h.observations[0] for h in load_observations(PAPER)[1:]}
    assert threshold[1.0].hard_upper == 0.004 and threshold[1.0].upper < 0.004
    assert threshold[0.97].hard_lower == 0.004
    f = tmp_path / "o.yaml"
    f.write_text(
        "schema: hopper-observations/1\nhops:\n"
        "  - observed: {range_m: {value: 1, tolerance: 0.1, hard_low: 0.9}}\n"
    )
    with pytest.raises(ConfigError, match="unknown keys"):
        load_observations(f)


def _tiny_fit(seed: int, workers: int) -> FitResult:
    # Every free entry, every observed hop, the smallest budget: population 1 x 17, one
    # generation, a few polish steps (about 50 evaluations).
    with ThreadPoolExecutor(max_workers=workers) as ex:
        return fit(
            params(),
            load_design(),
            load_observations(PAPER),
            ex,
            seed=seed,
            max_generations=1,
            popsize=1,
            polish_evaluations=6,
        )


@functools.cache
def _tiny(seed: int, workers: int) -> FitResult:
    return _tiny_fit(seed, workers)


def test_fit_is_deterministic_for_a_seed_whatever_the_executor() -> None:
    a, b = _tiny(3, 1), _tiny(3, 2)
    assert a.x == b.x and a.params == b.params and a.design == b.design
    assert a.evaluation == b.evaluation


def test_fit_contract_bounds_budget_and_provenance() -> None:
    r = _tiny(3, 2)
    n = len(FIT_VARIABLES)
    assert r.generations == 1 and not r.converged
    assert r.evaluations == 2 * n + r.polish_evaluations + 2  # init + 1 generation + polish
    assert 0 < r.polish_evaluations <= 6
    assert r.evaluation.cost <= r.start.cost  # the start joins the population
    for var, value in zip(FIT_VARIABLES, r.x, strict=True):
        assert var.lower <= value <= var.upper, var.name
    by_field = {s.field: s.key for s in SPEC}
    for var in FIT_VARIABLES:
        if not var.name.startswith(("design.", "trunk_com_")):
            assert r.params.source[by_field[var.name]] == "fitted: hopper-model fit (seed 3)"
    rows = residual_table(load_observations(PAPER), r.evaluation)
    assert len(rows) == sum(len(h.observations) for h in load_observations(PAPER))
    assert all(math.isfinite(row["model"]) for row in rows)


def test_fitted_file_written_and_read_back_is_the_fit(tmp_path: Path) -> None:
    r = _tiny(3, 2)
    out = tmp_path / "fitted.yaml"
    write_params_file(out, r.params, r.design, ["test"])
    back = load_params(out)
    for spec in SPEC:  # written to 9 significant digits
        assert getattr(back, spec.field) == pytest.approx(getattr(r.params, spec.field), rel=1e-8)
    assert back.source == r.params.source
    assert load_design(out).wire_d_m == pytest.approx(r.design.wire_d_m, rel=1e-8)


def test_written_file_loads_back(tmp_path: Path) -> None:
    out = tmp_path / "fitted.yaml"
    write_params_file(out, params(), load_design(), ["test"])
    assert load_params(out) == params()
    assert load_design(out) == load_design()


def test_shipped_file_is_the_fit_and_a_feasible_fit_of_the_reconstruction() -> None:
    # hopper-model fit --observations paper.yaml --params fit_start.yaml --out hopper.yaml
    # (the chain started from the issue-3 reconstruction: fit_start.yaml is run 3's output):
    # the fixed entries are the reconstruction's, the free ones marked fitted and in bounds,
    # and the fit's objective finds it feasible (design checks, energy balance, the
    # observations' hard limits). The packaged hopper.yaml is the fit's output as written.
    fitted, design = params(), load_design()
    start = load_params(RECONSTRUCTION)
    fitted_keys = {k for k, note in fitted.source.items() if "hopper-model fit" in note}
    by_field = {s.field: s.key for s in SPEC}
    assert {by_field[v.name] for v in FIT_VARIABLES if v.name in by_field} <= fitted_keys
    for spec in SPEC:
        if spec.key not in fitted_keys and spec.key != "trunk.inertia":
            assert getattr(fitted, spec.field) == getattr(start, spec.field), spec.key
    x = current_values(fitted, design, FIT_VARIABLES)
    for var, value in zip(FIT_VARIABLES, x, strict=True):
        assert var.lower <= value <= var.upper, var.name
    hops = load_observations(PAPER)
    ev = FitObjective(fitted, design, hops, FIT_VARIABLES).evaluate(x)
    assert ev.error == "" and ev.violation == 0.0
    rows = residual_table(hops, ev)
    hard = [r for r in rows if r["hard_lower"] is not None or r["hard_upper"] is not None]
    assert all(
        (r["hard_lower"] is None or r["model"] >= r["hard_lower"])
        and (r["hard_upper"] is None or r["model"] <= r["hard_upper"])
        for r in hard
    )


def test_the_refit_script_runs_the_command_the_shipped_file_names() -> None:
    # The shipped file's header is written by `hopper-model fit` and names its command;
    # scripts/refit.sh regenerates the file with that command and compares it byte for byte.
    header = [ln[2:] for ln in default_params_path().read_text().splitlines() if ln[:2] == "# "]
    command = next(ln for ln in header if ln.startswith("hopper-model fit ")).split()
    script = (Path(__file__).parents[2] / "scripts" / "refit.sh").read_text()
    args = next(ln for ln in script.splitlines() if ln.startswith('ARGS="'))[6:-1].split()
    assert command == ["hopper-model", "fit", *(Path(a).name for a in args)]
    assert (default_params_path().parent / args[args.index("--params") + 1]).exists()
