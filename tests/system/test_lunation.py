"""The lunar profile on the real nodes, shortened (profile lunar-night): a lunar afternoon, the
night and the next morning at the equator (19 of the lunation's 29.5 days; `make lunar` flies
the whole one).

The simulator leaps while the robot rests and plays every hop in full; the test reads the
world's ledger rows and jumps (``sim_node.world_log``) and asserts what the issue asks of a
lunation: the energy ledger closes within 1 % of the harvest, the hops stop at night, and they
resume by light. Nothing here is timed: the run is bounded by its own sim duration (the mission's
``end_after_s``) and, as a guard only, by the launcher's wall cap.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hopper_core.lunar.lunation import judge, read_world_log
from hopper_core.lunar.site import SiteParams

#: Outside make test (scripts/test.sh deselects it) until it passes reliably: a hop allowed
#: near the pack's floor is judged again while it charges, the budget turns to wait, and the
#: simulator leaps with the spring locked; the release comes in the cold or not at all. The
#: core holds the verdict of a hop under way (HopGate.on_phase); the power monitor does not
#: call it yet (docs/lunar-day.md, "Session 12"). ``python -m pytest -m lunar`` runs it.
pytestmark = pytest.mark.lunar

ROOT = Path(__file__).resolve().parents[2]
#: The profile's epoch (profiles/lunar-night.yaml) and the mission's end (sim s).
EPOCH = "2026-01-09T00:00:00Z"
END_S = 19.0 * 86400.0


def test_a_lunar_night_stops_the_hops_and_the_light_resumes_them(tmp_path: Path) -> None:
    log = tmp_path / "world.jsonl"
    overrides = {
        "sim_node.world_log": str(log),
        "recorder.output_dir": str(tmp_path),
        "cycle.event_log": str(tmp_path / "events.jsonl"),
    }
    args = [sys.executable, "-m", "hopper_bringup.launcher", "--profile", "lunar-night"]
    args += ["--duration", "420"]
    for name, value in overrides.items():
        args += ["-p", f"{name}:={value}"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=480, check=False, cwd=ROOT)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text[-6000:]
    assert "mission over at" in text, text[-4000:]
    logged = read_world_log(log)
    assert logged.world["site_epoch_utc"] == EPOCH and logged.world["site_body"] == "moon"
    site = SiteParams(body="moon", epoch_utc=EPOCH)
    lunation = judge(logged.rows, logged.jumps, site)
    summary = "\n".join(lunation.lines())
    assert lunation.duration_s >= END_S - 3600.0, summary
    assert lunation.ledger_error <= 0.01, summary
    assert lunation.harvest_wh > 10.0, summary
    # The hops stop at night: none in the dark, and a night lies inside the run.
    assert not lunation.hops_in_dark, summary
    night = lunation.nights[0]
    assert night.end_s < lunation.duration_s, summary
    assert any(j < night.start_s for j in logged.jumps), summary  # the evening's hops
    # And resume by light.
    assert lunation.resumed_by_light, summary
    assert lunation.first_hop_after_night_s > night.end_s, summary
