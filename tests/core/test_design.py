"""Design checks: the sizing formulas, the cited limits and the CLI's exit code."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
import yaml
from _dynamics_helpers import params

from hopper_core.cli.model import main
from hopper_core.dynamics import table
from hopper_core.dynamics.design import (
    GEAR_ALLOWABLE_PA,
    design_check,
    min_pinion_teeth,
    spring_design,
)
from hopper_core.params import default_params_path, load_params
from hopper_core.params.design import load_design

#: The fit's start (run 3's output, from the issue-3 reconstruction); hopper.yaml is fitted from it.
FIT_START = default_params_path().parent / "fit_start.yaml"
RECONSTRUCTION = default_params_path().parent / "reconstruction.yaml"


def test_issue3_reconstruction_fails_exactly_the_checks_issue_11_names() -> None:
    # The issue-3 Table 1 reproduces the paper's range/apex but is not buildable (issue 11).
    report = design_check(load_params(RECONSTRUCTION), load_design(RECONSTRUCTION))
    failed = {
        c.name.split(" ")[0] + " " + c.name.split(" ")[1] for c in report.checks if not c.passed
    }
    assert failed == {"spring body", "spring hook", "gear 2-6:", "gear 3-5:", "trunk: COM"}


@pytest.mark.parametrize("path", [None, FIT_START], ids=["packaged", "fit start"])
def test_shipped_and_fitted_files_pass_every_design_check(path: Path | None) -> None:
    # issue 11: the packaged hopper.yaml is the fit's own output (from fit_start.yaml).
    report = design_check(load_params(path), load_design(path))
    assert [c.name for c in report.checks if not c.passed] == []
    assert report.figures["total_mass_kg"] == pytest.approx(1.3, abs=1e-6)


def test_spring_sizing_follows_shigley() -> None:
    # k = G d^4 / (8 D^3 Na); free length 2 (D - d) + (Nb + 1) d; Fi = k (Lf - l0).
    s = spring_design(300.0, 0.08, 1.2e-3, 10e-3)
    assert s["active_coils"] == pytest.approx(81.0e9 * 1.2e-3**4 / (8 * 1e-6 * 300.0))
    nb = s["active_coils"] - 81.0 / 196.5
    assert s["free_length_m"] == pytest.approx(2 * 8.8e-3 + (nb + 1) * 1.2e-3)
    assert s["initial_tension_n"] == pytest.approx(300.0 * (s["free_length_m"] - 0.08))
    assert s["index"] == pytest.approx(10e-3 / 1.2e-3)


def test_smallest_pinion_and_allowables() -> None:
    assert min_pinion_teeth(1.0, math.radians(20.0)) == 13  # Shigley eq. (13-11), ratio 1
    assert min_pinion_teeth(3.0, math.radians(20.0)) == 15
    assert GEAR_ALLOWABLE_PA["steel"] == pytest.approx(248.2e6)


def test_small_gears_and_a_trunk_com_off_the_trunk_fail() -> None:
    p = params()
    d = load_design()
    small = design_check(p.replace(l4_m=0.5 * p.l4_m), d)  # half the trunk gears' centre distance
    assert not small.passed
    assert any("gear 3-5" in c.name and not c.passed for c in small.checks)
    # Smaller still, the linkage no longer closes: a failed check that says so, not a crash.
    apart = design_check(p.replace(l4_m=0.008), d)
    assert [c.name.split(" (")[0] for c in apart.checks if not c.passed] == [
        "the mechanism assembles at full charge"
    ]
    low_trunk = design_check(p.replace(h4_m=0.065, theta4_rad=math.radians(-78.6)), d)
    assert any(c.name.startswith("trunk: COM") and not c.passed for c in low_trunk.checks)


def test_foot_joints_sit_on_the_foot_and_bar_joints_clear_the_ground() -> None:
    p, d = params(), load_design()
    ok = {c.name: c for c in design_check(p, d).checks}
    assert ok["foot joint A: on the foot (distance outside)"].passed
    below = design_check(p.replace(foot_ankle_elevation_rad=math.radians(-3.0)), d)
    a = next(c for c in below.checks if c.name.startswith("foot joint A"))
    assert not a.passed and a.value == pytest.approx(
        -p.foot_ankle_distance_m * math.sin(math.radians(-3.0)), rel=1e-9
    )
    wide = design_check(p, dataclasses.replace(d, bar_width_m=0.2))
    crouch = next(c for c in wide.checks if c.name.startswith("crouch:"))
    assert not crouch.passed and crouch.limit == pytest.approx(0.1)


def test_cli_exit_code_follows_the_checks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["design-check", "--json", "--params", str(FIT_START)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] is True and all(c["source"] for c in out["checks"])
    assert main(["design-check"]) == 0  # the packaged file (issue 11)
    assert main(["design-check", "--params", str(RECONSTRUCTION)]) == 1
    capsys.readouterr()
    tree = yaml.safe_load(FIT_START.read_text())
    tree["design"]["gears"]["face_width_max"]["value"] = 0.0011
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(tree))
    assert main(["design-check", "--params", str(bad)]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_readme_table_is_the_models() -> None:
    # The README's paper-vs-model table is generated (python -m hopper_core.dynamics.table
    # --readme README.md); a model or parameter change without regenerating it fails here.
    readme = (Path(__file__).parents[2] / "README.md").read_text(encoding="utf-8")
    begin, end = readme.index(table.BEGIN), readme.index(table.END)
    shown = readme[begin + len(table.BEGIN) : end].strip()
    assert shown == table.paper_table(table.default_files())
