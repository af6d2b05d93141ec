from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hopper_core.cli.model import main
from hopper_core.dynamics.sweep import REPORT_KEYS
from hopper_core.params import default_params_path

KEYS = {*REPORT_KEYS, "landed_upright", "constraint_residual_max"}


def test_takeoff_json_reports_the_paper_jump(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["takeoff", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= KEYS
    assert 0.9 <= out["range_m"] <= 1.1 and 0.27 <= out["apex_m"] <= 0.33
    assert 1e-3 <= out["slide_m"] <= 4e-3


def test_takeoff_text_and_moon(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["takeoff", "--gravity", "moon", "--charge", "0.8"]) == 0
    text = capsys.readouterr().out
    assert "range_m" in text and "1.62" in text


def test_bad_param_file_exits_2_naming_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tree = yaml.safe_load(default_params_path().read_text())
    tree["parameters"]["spring"]["free_length"]["unit"] = "cm"
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(tree))
    assert main(["takeoff", "--params", str(f)]) == 2
    err = capsys.readouterr().err
    assert "spring.free_length" in err and "'m'" in err


def test_bad_gravity_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["takeoff", "--gravity", "jupiterish"]) == 2
    assert "gravity" in capsys.readouterr().err


def test_plan_finds_charge_for_range(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--range", "0.6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 0.0 < out["charge"] < 1.0
    assert out["range_m"] == pytest.approx(0.6, abs=2e-3)


def test_sweep_runs_a_grid_on_a_given_executor(capsys: pytest.CaptureFixture[str]) -> None:
    from concurrent.futures import ThreadPoolExecutor

    from hopper_core.dynamics.sweep import grid, sweep
    from hopper_core.params import load_params

    with ThreadPoolExecutor(max_workers=1) as ex:
        rows = sweep(load_params(), grid(mu_s=[1.1, 1.3], mu_d=[0.7]), executor=ex, progress=False)
    assert [r["mu_s"] for r in rows] == [1.1, 1.3]
    assert rows[1]["slide_m"] < rows[0]["slide_m"]
    assert (
        main(["sweep", "--axis", "charge=0.9,1.0", "--no-progress", "--json", "--workers", "1"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out[0]["range_m"] < out[1]["range_m"]


def test_plan_on_the_moon_holds_the_slide_within_4mm(capsys: pytest.CaptureFixture[str]) -> None:
    from hopper_core.dynamics import simulate_hop
    from hopper_core.params import load_params

    full = simulate_hop(load_params(), 1.0, gravity=1.62, mu_s=0.8, mu_d=0.50909, flight=False)
    assert full.slide_m > 4e-3  # the stance at lunar gravity slips more than on Earth
    request = 0.95 * full.range_m
    assert (
        main(
            [
                "plan",
                "--gravity",
                "moon",
                "--range",
                f"{request}",
                "--max-slide",
                "0.004",
                "--mu-s",
                "0.8",
                "--mu-d",
                "0.50909",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["slide_m"] <= 4e-3
    assert out["range_m"] <= request + 2e-3 and out["charge"] < 1.0
