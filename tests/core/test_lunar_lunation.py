"""The world log's reader (scripts/lunar_report.py and tests/system/test_lunation.py share it)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

from hopper_core.lunar.lunation import LEDGER_TERMS, judge, read_world_log
from hopper_core.lunar.site import SiteParams


def _row(t_s: float, jumps: float) -> dict[str, float]:
    """A ledger row as the world samples it (``jumps``: the count so far, not a jump row)."""
    row = {"t_s": t_s, "soc": 0.5, "core_c": 10.0, "jumps": jumps}
    row.update(dict.fromkeys(LEDGER_TERMS, 0.0))
    return row


def _write(path: Path, rows: Sequence[Mapping[str, object]]) -> None:
    # As the sim node writes it: one json.dumps a line.
    path.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")


def test_the_world_log_splits_into_world_ledger_rows_and_jump_times(tmp_path: Path) -> None:
    world = {"site_body": "moon", "site_epoch_utc": "2026-01-09T00:00:00Z"}
    ledger = [_row(0.0, 0.0), _row(600.0, 1.0), _row(1200.0, 2.0)]
    log = tmp_path / "world.jsonl"
    _write(
        log,
        [
            {"world": world},
            ledger[0],
            {"jump": 1, "t_s": 300},
            ledger[1],
            {"jump": 2, "t_s": 900.5},
            ledger[2],
        ],
    )
    got = read_world_log(log)
    assert got.world == world
    assert got.rows == ledger  # in order, the "jumps" count kept in its row
    assert got.jumps == [300.0, 900.5]
    assert all(type(t) is float for t in got.jumps)
    lunation = judge(
        got.rows, got.jumps, SiteParams(body="moon", epoch_utc=world["site_epoch_utc"])
    )
    assert lunation.hops == 2 and lunation.duration_s == 1200.0


def test_a_log_without_its_world_row_reads_an_empty_world(tmp_path: Path) -> None:
    log = tmp_path / "world.jsonl"
    _write(log, [_row(0.0, 0.0)])
    got = read_world_log(str(log))
    assert got.world == {} and got.jumps == [] and len(got.rows) == 1


def test_a_torn_line_is_an_error_not_a_silent_gap(tmp_path: Path) -> None:
    log = tmp_path / "world.jsonl"
    log.write_text(json.dumps(_row(0.0, 0.0)) + '\n{"t_s": 6', encoding="utf-8")
    with pytest.raises(json.JSONDecodeError):
        read_world_log(log)
