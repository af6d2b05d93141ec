"""HardwareWorker: the thread that owns a driver (jobs, periodic tasks, bounded waits, stop)."""

from __future__ import annotations

import threading
import time

import pytest

from hopper_core.cli.realtime import SystemClock
from hopper_core.drivers.worker import HardwareWorker
from hopper_core.errors import CommandError, DeviceTimeoutError


def test_jobs_run_in_order_on_the_worker_thread_between_periodic_tasks() -> None:
    w = HardwareWorker("w", SystemClock())
    ticks: list[float] = []
    w.every(0.01, lambda: ticks.append(time.monotonic()))
    w.start()
    try:
        order: list[int] = []
        futs = [
            w.submit(lambda i=i: order.append(i) or threading.current_thread().name)
            for i in range(5)
        ]
        assert [f.result(timeout=1.0) for f in futs] == ["w"] * 5
        assert order == [0, 1, 2, 3, 4]
        time.sleep(0.2)
        assert 10 <= len(ticks) <= 25  # 100 Hz for ~0.2 s, on a shared machine
    finally:
        assert w.stop()


def test_call_returns_the_result_reraises_and_times_out() -> None:
    w = HardwareWorker("w", SystemClock()).start()
    try:
        assert w.call(lambda: 42, 1.0) == 42
        with pytest.raises(CommandError, match="bad"):
            w.call(lambda: (_ for _ in ()).throw(CommandError("bad")), 1.0)
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeoutError):
            w.call(lambda: time.sleep(0.3), 0.05)
        assert time.monotonic() - t0 < 0.2
    finally:
        assert w.stop()


def test_periodic_failure_does_not_kill_the_thread() -> None:
    logged: list[str] = []
    w = HardwareWorker("w", SystemClock(), log=logged.append)
    w.every(0.01, lambda: 1 / 0)
    w.start()
    try:
        time.sleep(0.05)
        assert w.alive and w.periodic_errors >= 2 and "ZeroDivisionError" in logged[0]
        assert w.call(lambda: "still here", 1.0) == "still here"
    finally:
        assert w.stop()


def test_stop_cancels_queued_jobs_runs_final_and_joins() -> None:
    w = HardwareWorker("w", SystemClock()).start()
    ran: list[str] = []
    w.submit(lambda: time.sleep(0.1))
    queued = w.submit(lambda: ran.append("queued"))
    assert w.stop(final=lambda: ran.append("final"))
    assert ran == ["final"] and queued.cancelled() and not w.alive
    with pytest.raises(CommandError, match="not running"):
        w.submit(lambda: None)
    assert w.stop()  # idempotent


def test_full_queue_refuses_instead_of_blocking() -> None:
    w = HardwareWorker("w", SystemClock(), max_jobs=2).start()
    try:
        gate = threading.Event()
        w.submit(gate.wait)
        time.sleep(0.02)  # the worker is inside the first job
        w.submit(lambda: None)
        w.submit(lambda: None)
        with pytest.raises(CommandError, match="busy"):
            w.submit(lambda: None)
        gate.set()
    finally:
        assert w.stop()
