"""The writer thread that keeps fsync'd records off the executor: order, errors, drain."""

from __future__ import annotations

import threading
from pathlib import Path

from hopper_core.eventlog import EventLog, read_events
from hopper_ros.durable import BackgroundWriter


def test_writes_run_in_submission_order_and_drain_finishes_them(tmp_path: Path) -> None:
    errors: list[str] = []
    writer = BackgroundWriter("test-durable", errors.append)
    gate = threading.Event()
    log = EventLog(tmp_path / "events.jsonl")
    writer.submit("hold", lambda: gate.wait(10.0))  # the thread is busy: the rest queue up
    for i in range(50):
        writer.submit("event", lambda i=i: log.phase(float(i), "IDLE", f"P{i}"))
    assert writer.queued == 51
    gate.set()
    writer.drain()
    log.close()
    assert writer.queued == 0 and not errors
    assert [e["new"] for e in read_events(tmp_path / "events.jsonl")] == [
        f"P{i}" for i in range(50)
    ]
    writer.submit("late", lambda: errors.append("ran after drain"))
    assert not errors  # a write after drain is ignored, not run on a dead thread


def test_an_os_error_is_reported_with_what_failed_and_the_rest_still_run(tmp_path: Path) -> None:
    errors: list[str] = []
    failed: list[str] = []
    writer = BackgroundWriter("test-durable", errors.append)

    def full_disk() -> None:
        raise OSError(28, "No space left on device")

    done: list[int] = []
    writer.submit("state write", full_disk, failed.append)
    writer.submit("next", lambda: done.append(1))
    writer.drain()
    assert errors == failed
    assert errors and errors[0].startswith("state write failed:") and "No space" in errors[0]
    assert done == [1]
