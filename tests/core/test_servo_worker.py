"""HardwareWorker: the thread that owns a driver (jobs, periodic tasks, bounded waits, stop).

Scheduling is checked on a manual clock with the loop turned by the test (``start(thread=False)``
and ``run_once(0)``): exact tick counts, no sleeps. The thread tests synchronise on events, so
none depends on how fast a loaded machine runs the thread.
"""

from __future__ import annotations

import math
import os
import threading

import pytest

from hopper_core.cli.realtime import SystemClock
from hopper_core.drivers.worker import HardwareWorker
from hopper_core.errors import CommandError, DeviceTimeoutError
from hopper_core.timebase import ManualClock


def test_periodic_tasks_run_at_their_period_on_the_injected_clock() -> None:
    clock = ManualClock(10.0)
    w = HardwareWorker("w", clock)
    fast: list[float] = []
    slow: list[float] = []
    w.every(0.01, lambda: fast.append(clock.monotonic()))
    w.every(0.05, lambda: slow.append(clock.monotonic()))
    w.start(thread=False)
    for _ in range(20):  # 0.2 s in 10 ms steps (the first run is at once)
        assert w.run_once(0.0)
        clock.advance(0.01)
    assert len(fast) == 20 and len(slow) == 4
    assert fast[1] - fast[0] == pytest.approx(0.01)
    # 0.1 s late: run, rescheduled from then (due at once again), then on period; the ten
    # missed periods are not replayed
    clock.advance(0.1)
    for _ in range(5):
        w.run_once(0.0)
    assert len(fast) == 22
    clock.advance(0.01)
    w.run_once(0.0)
    assert len(fast) == 23
    assert w.stop()


def test_jobs_run_in_order_between_periodic_tasks() -> None:
    clock = ManualClock()
    w = HardwareWorker("w", clock)
    trace: list[str] = []
    w.every(0.02, lambda: trace.append("tick"))
    w.start(thread=False)
    futs = [w.submit(lambda i=i: trace.append(f"job{i}") or i) for i in range(3)]
    for _ in range(3):
        w.run_once(0.0)  # one job per turn, then the due tasks
    assert [f.result(timeout=0) for f in futs] == [0, 1, 2]
    assert trace == ["job0", "tick", "job1", "job2"]  # the tick was due only on the first turn
    assert w.stop()


def test_jobs_run_in_order_on_the_worker_thread() -> None:
    w = HardwareWorker("w", SystemClock()).start()
    try:
        order: list[int] = []
        futs = [
            w.submit(lambda i=i: order.append(i) or threading.current_thread().name)
            for i in range(5)
        ]
        assert [f.result(timeout=5.0) for f in futs] == ["w"] * 5
        assert order == [0, 1, 2, 3, 4]
    finally:
        assert w.stop()


def test_call_returns_the_result_reraises_and_times_out() -> None:
    w = HardwareWorker("w", SystemClock()).start()
    gate = threading.Event()
    try:
        assert w.call(lambda: 42, 5.0) == 42
        with pytest.raises(CommandError, match="bad"):
            w.call(lambda: (_ for _ in ()).throw(CommandError("bad")), 5.0)
        with pytest.raises(DeviceTimeoutError, match=r"within 0\.05 s"):
            w.call(lambda: gate.wait(5.0), 0.05)  # the job is still blocked: a late answer
    finally:
        gate.set()
        assert w.stop()


def test_periodic_failure_does_not_kill_the_loop() -> None:
    clock = ManualClock()
    logged: list[str] = []
    w = HardwareWorker("w", clock, log=logged.append)
    w.every(0.01, lambda: 1 / 0)
    w.start(thread=False)
    for _ in range(3):
        assert w.run_once(0.0)
        clock.advance(0.01)
    assert w.alive and w.periodic_errors == 3 and "ZeroDivisionError" in logged[0]
    fut = w.submit(lambda: "still here")
    w.run_once(0.0)
    assert fut.result(timeout=0) == "still here"
    assert w.stop()


def test_a_periodic_failure_while_the_owner_shuts_down_is_counted_not_logged() -> None:
    clock = ManualClock()
    logged: list[str] = []
    stopping = [False]
    w = HardwareWorker("w", clock, log=logged.append, shutting_down=lambda: stopping[0])
    w.every(0.01, lambda: 1 / 0)
    w.start(thread=False)
    assert w.run_once(0.0)
    stopping[0] = True  # the node's context went down (a signal) before the worker stopped
    clock.advance(0.01)
    assert w.run_once(0.0)
    assert w.periodic_errors == 2 and len(logged) == 1
    assert w.stop()


def test_stop_cancels_queued_jobs_runs_final_and_joins() -> None:
    w = HardwareWorker("w", SystemClock()).start()
    ran: list[str] = []
    inside, release = threading.Event(), threading.Event()
    w.submit(lambda: inside.set() or release.wait(5.0))
    assert inside.wait(5.0)  # the worker is inside the first job
    queued = w.submit(lambda: ran.append("queued"))
    stopper = threading.Thread(
        target=lambda: ran.append(str(w.stop(final=lambda: ran.append("final"))))
    )
    stopper.start()
    while not queued.cancelled():  # stop() cancels the queue before it waits for the thread
        threading.Event().wait(0.001)
    release.set()
    stopper.join(5.0)
    assert ran == ["final", "True"] and queued.cancelled() and not w.alive
    with pytest.raises(CommandError, match="not running"):
        w.submit(lambda: None)
    assert w.stop()  # idempotent


def test_stop_of_a_driven_worker_runs_final_here() -> None:
    w = HardwareWorker("w", ManualClock()).start(thread=False)
    ran: list[str] = []
    queued = w.submit(lambda: ran.append("queued"))
    assert w.stop(final=lambda: ran.append("final"))
    assert ran == ["final"] and queued.cancelled() and not w.alive
    with pytest.raises(CommandError, match="not running"):
        w.submit(lambda: None)


def test_full_queue_refuses_instead_of_blocking() -> None:
    w = HardwareWorker("w", SystemClock(), max_jobs=2).start()
    inside, gate = threading.Event(), threading.Event()
    try:
        w.submit(lambda: inside.set() or gate.wait(5.0))
        assert inside.wait(5.0)  # the worker is inside the first job
        w.submit(lambda: None)
        w.submit(lambda: None)
        with pytest.raises(CommandError, match="busy"):
            w.submit(lambda: None)
    finally:
        gate.set()
        assert w.stop()


# ----- a task served when its descriptor has bytes (the board link) -----------------------------
def pipe() -> tuple[int, int]:
    r, w = os.pipe()
    os.set_blocking(r, False)
    return r, w


def test_a_readable_task_runs_when_bytes_arrive_and_when_its_deadline_comes() -> None:
    clock = ManualClock(5.0)
    r, w_fd = pipe()
    got: list[bytes] = []
    deadline = [7.0]
    worker = HardwareWorker("w", clock)

    def serve() -> None:
        try:
            got.append(os.read(r, 64))
        except BlockingIOError:
            got.append(b"")  # run by its deadline: nothing to read
            deadline[0] += 1.0

    worker.when_readable(lambda: r, serve, poll_s=0.01, due=lambda: deadline[0])
    worker.start(thread=False)
    for _ in range(10):  # no bytes, deadline far: not run, however often the loop turns
        worker.run_once(0.0)
        clock.advance(0.01)
    assert got == []
    os.write(w_fd, b"frame")
    worker.run_once(0.0)
    assert got == [b"frame"]
    clock.advance(0.002)  # past the guard interval
    worker.run_once(0.0)
    assert got == [b"frame"]  # served: the descriptor is empty again
    clock.advance(7.0 - clock.monotonic())
    worker.run_once(0.0)
    assert got == [b"frame", b""]  # its own deadline (a heartbeat, a retransmission)
    assert worker.stop()
    os.close(r)
    os.close(w_fd)


def test_a_readable_task_without_a_descriptor_is_polled_at_its_period() -> None:
    clock = ManualClock(0.0)
    runs: list[float] = []
    worker = HardwareWorker("w", clock)
    worker.when_readable(lambda: None, lambda: runs.append(clock.monotonic()), poll_s=0.01)
    worker.start(thread=False)
    for _ in range(10):
        worker.run_once(0.0)
        clock.advance(0.005)
    assert len(runs) == 5  # every 10 ms over 50 ms
    assert worker.stop()


def test_a_job_wakes_a_worker_that_waits_on_a_descriptor() -> None:
    """The thread blocks in select on the descriptor; a submitted job still runs at once (the
    wake pipe), not when the next byte or deadline comes."""
    r, w_fd = pipe()
    worker = HardwareWorker("w", SystemClock())
    worker.when_readable(lambda: r, lambda: None, poll_s=1.0, due=lambda: math.inf)
    worker.start()
    try:
        assert worker.call(lambda: "done", timeout_s=30.0) == "done"
    finally:
        assert worker.stop()
        os.close(r)
        os.close(w_fd)


def test_a_periodic_task_may_change_its_own_pace() -> None:
    """The servo driver's poll at rest: the loop slows down itself, a job brings it back.
    (Times in binary fractions of a second: exact on the float clock.)"""
    clock = ManualClock(0.0)
    worker = HardwareWorker("w", clock)
    runs: list[float] = []

    def poll() -> None:
        runs.append(clock.monotonic())
        task.period_s = 1 / 8 if len(runs) >= 3 else 1 / 32

    task = worker.every(1 / 32, poll)
    worker.start(thread=False)
    for _ in range(40):  # 0.625 s in steps of 1/64 s
        worker.run_once(0.0)
        clock.advance(1 / 64)
    # fast three times, then every 1/8 s from the third run on
    assert runs == [0.0, 1 / 32, 2 / 32, 6 / 32, 10 / 32, 14 / 32, 18 / 32]

    def fast_again() -> None:
        task.period_s = 1 / 32
        task.next_t = clock.monotonic()

    worker.submit(fast_again)
    worker.run_once(0.0)
    assert runs[-1] == 0.625  # polled right after the job, not at 22/32 s
    assert worker.stop()
