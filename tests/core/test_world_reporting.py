"""What the simulator says of its world and answers as the board (hopper_core.world.reporting),
without ROS: the budget's hold, the hibernate answer, the day lines, the diagnostics, the summary
and the world log. The sim node only publishes these."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from test_pacing_leap import leaping, started

from hopper_core.cycle.machine import ErrorCode
from hopper_core.errors import ConfigError
from hopper_core.robot import WakeSettings
from hopper_core.world import reporting
from hopper_core.world.hopper import WorldParams


def test_a_budget_holds_until_its_stamp_plus_its_wait_and_only_then() -> None:
    assert reporting.budget_hold(False, 100.0, 3000.0) == 3100.0
    assert reporting.budget_hold(True, 100.0, 3000.0) is None  # a hop is allowed: no leap
    for wait in (0.0, -1.0, math.inf, math.nan):
        assert reporting.budget_hold(False, 100.0, wait) is None


def test_hibernate_is_answered_as_the_board_link_answers() -> None:
    sim = leaping()
    started(sim)
    w = sim.world
    w.pawl_engaged, w.crouched, w.nut = True, False, 0.5  # the spring held off its stop
    held = reporting.hibernate(sim, lambda: WakeSettings(shutdown_s=1.0))
    assert held.code == ErrorCode.WRONG_PHASE and "discharge the spring" in held.message
    assert held.level == "warning" and held.line == f"hibernate refused: {held.message}"
    w.pawl_engaged = False

    def cannot_wake() -> WakeSettings:
        raise ConfigError("dwell_s 0.5 s is below the board's 1 s")

    bad = reporting.hibernate(sim, cannot_wake)
    assert bad.code == ErrorCode.INVALID_ARGUMENT and "dwell_s" in bad.message
    assert not sim.sleep.cut and sim.sleep.hibernations == 0
    ok = reporting.hibernate(sim, lambda: WakeSettings(shutdown_s=2.5))
    assert (ok.code, ok.message, ok.level) == (0, "", "info")
    assert ok.line == "board acknowledged HIBERNATE: cut in 2.5 s"


def test_a_day_line_once_per_simulated_day() -> None:
    sim = leaping()
    wall = started(sim)
    days = reporting.DayProgress()
    assert days.line(sim) is None  # day 0
    sim.hold(sim.world.time_s + 3 * 86400.0)
    lines = []
    while sim.world.time_s < 2.5 * 86400.0:
        wall.tick()
        lines.append(days.line(sim))
    said = [line for line in lines if line is not None]
    assert [line.split(":")[0] for line in said] == ["day 1", "day 2"]
    assert said[0].startswith("day 1: battery ") and "leaps" in said[0]


def test_the_world_status_warns_once_anything_was_refused() -> None:
    sim = leaping()
    started(sim)
    refusals = reporting.Refusals()
    status = reporting.world_status(sim, refusals, {"auth refused": "0"})
    assert status.ok and status.message == "running"
    keys = [k for k, _ in status.values]
    assert keys.index("time_scale") < keys.index("auth refused") < keys.index("board")
    refusals.add("servo 9 is not in the table")
    refusals.add("goal 7 rad is past the joint's limit")
    status = reporting.world_status(sim, refusals, {})
    assert not status.ok and status.message == "goal 7 rad is past the joint's limit"
    assert dict(status.values)["refused_commands"] == "2"


def test_the_summary_books_the_ledger() -> None:
    sim = leaping()
    started(sim)
    text = reporting.summary(sim, 600.0)
    assert "leaps: 0 over 0.00 d" in text and "hibernations 0, wakes 0" in text
    assert f"(error {sim.world.ledger_error_j:.3g} J)" in text


def test_the_world_log_says_its_world_first_and_the_world_at_the_close(tmp_path: Path) -> None:
    world = WorldParams()
    sim = leaping(world)
    started(sim)
    path = tmp_path / "sub" / "world.jsonl"
    with reporting.WorldLog(str(path), world, sim) as log:
        log.write([{"jump": 1, "t_s": 2.0}])
        log.write([])
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert list(rows[0]) == ["world"] and rows[0]["world"]["gravity_mps2"] == world.gravity_mps2
    assert rows[1] == {"jump": 1, "t_s": 2.0}
    assert rows[2]["t_s"] == pytest.approx(sim.world.time_s) and "soc" in rows[2]
    empty = reporting.WorldLog("", world, sim)
    empty.write([{"x": 1}])  # no file: nothing, no error
    empty.close()
