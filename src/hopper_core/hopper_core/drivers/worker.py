"""A hardware worker thread: owns a driver, runs its periodic work and a queue of jobs.

The nodes that own a serial port keep every byte of I/O on this thread (STYLE 11): ROS
callbacks only validate, convert and :meth:`HardwareWorker.submit` a job; a service that
needs the hardware's answer waits on the returned :class:`concurrent.futures.Future` with a
bounded timeout (:meth:`HardwareWorker.call`). The driver objects are not thread-safe and need
not be: only this thread touches them.

Scheduling: periodic tasks run at their period on the injected clock (a late task runs once
and is rescheduled from now; no burst of catch-up runs); between them the thread blocks on
the job queue. Jobs run in submission order, one at a time, between periodic tasks.

A driver that is served when bytes arrive (:meth:`HardwareWorker.when_readable`: the board
link) makes the thread block on its file descriptor as well (``select`` on it and on a wake
pipe that a submitted job writes to) and run its task when bytes are there or when the
driver's own next deadline (``due``: a heartbeat, a retransmission) comes, instead of a fast
periodic poll that mostly finds nothing.

Tests drive it without a thread: ``start(thread=False)``, then :meth:`HardwareWorker.run_once`
with ``max_wait_s=0`` after each advance of a manual clock (one turn of the thread's loop,
deterministic: no sleeps, no tick counts that race the machine's load).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import math
import os
import queue
import select
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from hopper_core.errors import CommandError, DeviceTimeoutError, HopperError
from hopper_core.timebase import Clock

T = TypeVar("T")
_IDLE_WAIT_S = 0.5  # queue wait when there is no periodic task
_READABLE_MIN_S = 1e-3  # a descriptor that stays readable is served at most this often


@dataclass(slots=True)
class Periodic:
    """A periodic task (from :meth:`HardwareWorker.every`). Its task may change ``period_s``
    (from the worker thread: the next run is then one new period after this one) and bring
    the next run forward (``next_t``: a time on the worker's clock)."""

    period_s: float
    fn: Callable[[], None]
    next_t: float = 0.0


@dataclass(slots=True)
class _Readable:
    fileno: Callable[[], int | None]
    fn: Callable[[], None]
    due: Callable[[], float] | None
    poll_s: float
    not_before: float = -math.inf
    next_poll: float = 0.0


class _Stop:
    def __init__(self, final: Callable[[], None] | None) -> None:
        self.final = final


Job = tuple[Callable[[], Any], "concurrent.futures.Future[Any]"]


class HardwareWorker:
    """One thread, a bounded job queue and periodic tasks. Build, :meth:`every`, :meth:`start`."""

    def __init__(
        self,
        name: str,
        clock: Clock,
        *,
        log: Callable[[str], None] | None = None,
        max_jobs: int = 32,
        shutting_down: Callable[[], bool] | None = None,
    ) -> None:
        self.name = name
        self._clock = clock
        self._log = log or (lambda _m: None)
        # True once the owner is stopping (a node's context shut down by a signal, before the
        # owner stops this worker): a periodic task failing then (its publisher gone) is
        # counted, not logged as a fault.
        self._shutting_down = shutting_down or (lambda: False)
        self._jobs: queue.Queue[Job | _Stop] = queue.Queue(maxsize=max_jobs)
        self._periodic: list[Periodic] = []
        self._readable: _Readable | None = None
        self._wake: tuple[int, int] | None = None  # pipe (read, write) a job wakes select with
        self._wake_lock = threading.Lock()  # no write to a pipe being closed (its fd reused)
        self._thread: threading.Thread | None = None
        self._driven = False  # started without a thread: the caller calls run_once()
        self._stopping = False
        self.jobs_run = 0
        self.periodic_errors = 0

    # ----- setup --------------------------------------------------------------------------
    def every(self, period_s: float, fn: Callable[[], None]) -> Periodic:
        """Run ``fn`` every ``period_s`` seconds (first run at once) once started."""
        if not period_s > 0.0:
            raise CommandError(f"period must be positive, got {period_s}")
        if self._thread is not None:
            raise CommandError("add periodic tasks before start()")
        task = Periodic(float(period_s), fn)
        self._periodic.append(task)
        return task

    def when_readable(
        self,
        fileno: Callable[[], int | None],
        fn: Callable[[], None],
        poll_s: float,
        due: Callable[[], float] | None = None,
    ) -> None:
        """Run ``fn`` when the descriptor ``fileno()`` has bytes to read and when ``due()`` (a
        time on the worker's clock) has come; while ``fileno()`` is None (nothing open, or a
        port without a descriptor), every ``poll_s`` instead. One such task per worker."""
        if not poll_s > 0.0:
            raise CommandError(f"poll period must be positive, got {poll_s}")
        if self._thread is not None:
            raise CommandError("add the readable task before start()")
        if self._readable is not None:
            raise CommandError("one readable task per worker")
        self._readable = _Readable(fileno, fn, due, float(poll_s))
        if self._wake is None:
            r, w = os.pipe()
            os.set_blocking(r, False)
            os.set_blocking(w, False)
            self._wake = (r, w)

    def _notify(self) -> None:
        with self._wake_lock:
            if self._wake is not None:
                with contextlib.suppress(BlockingIOError, OSError):
                    os.write(self._wake[1], b"!")  # a full pipe wakes select all the same

    def start(self, *, thread: bool = True) -> HardwareWorker:
        """Start the thread (or, ``thread=False``, let the caller turn the loop: run_once)."""
        if self._thread is not None or self._driven:
            raise CommandError(f"worker {self.name} already started")
        now = self._clock.monotonic()
        for p in self._periodic:
            p.next_t = now
        if self._readable is not None:
            self._readable.next_poll = now
        if not thread:
            self._driven = True
            return self
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()
        return self

    @property
    def alive(self) -> bool:
        if self._driven:
            return not self._stopping
        return self._thread is not None and self._thread.is_alive()

    @property
    def on_worker_thread(self) -> bool:
        return self._thread is not None and threading.current_thread() is self._thread

    # ----- jobs -----------------------------------------------------------------------------
    def submit(self, fn: Callable[[], T]) -> concurrent.futures.Future[T]:
        """Queue ``fn`` for the worker thread; never blocks (CommandError when the queue is full)."""
        fut: concurrent.futures.Future[T] = concurrent.futures.Future()
        if self._stopping or not self.alive:
            raise CommandError(f"{self.name} is not running")
        try:
            self._jobs.put_nowait((fn, fut))
        except queue.Full:
            raise CommandError(f"{self.name} is busy ({self._jobs.maxsize} jobs queued)") from None
        self._notify()
        return fut

    def call(self, fn: Callable[[], T], timeout_s: float) -> T:
        """Run ``fn`` on the worker and wait at most ``timeout_s`` for its result.

        Re-raises what ``fn`` raised; DeviceTimeoutError when the answer is late (the job still
        runs; its result is dropped).
        """
        if self.on_worker_thread:
            return fn()
        fut = self.submit(fn)
        try:
            return fut.result(timeout=timeout_s)
        except concurrent.futures.TimeoutError:
            fut.cancel()
            raise DeviceTimeoutError(
                f"{self.name}: no answer from the hardware thread within {timeout_s:.2f} s"
            ) from None

    def stop(self, final: Callable[[], None] | None = None, timeout_s: float = 3.0) -> bool:
        """Cancel queued jobs, run ``final`` (e.g. torque off + close) on the thread, join.

        Returns True when the thread ended within ``timeout_s``. Idempotent.
        """
        thread = self._thread
        if thread is None and not (self._driven and not self._stopping):
            return True
        self._stopping = True
        while True:  # drop what is queued: nothing sent after a stop request
            try:
                item = self._jobs.get_nowait()
            except queue.Empty:
                break
            if not isinstance(item, _Stop):
                item[1].cancel()
        if thread is None:  # driven by the caller: the final job runs here
            self._finish(_Stop(final))
            return True
        self._jobs.put(_Stop(final))
        self._notify()
        thread.join(timeout_s)
        if thread.is_alive():
            self._log(f"{self.name}: thread did not stop within {timeout_s:.1f} s")
            return False
        self._thread = None
        return True

    # ----- the thread -----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while self.run_once():
                pass
        finally:
            self._close_wake()

    def _close_wake(self) -> None:
        with self._wake_lock:
            wake, self._wake = self._wake, None
        if wake is not None:
            for fd in wake:
                with contextlib.suppress(OSError):
                    os.close(fd)

    def run_once(self, max_wait_s: float | None = None) -> bool:
        """One turn of the loop: wait for a job until the next periodic task is due (at most
        ``max_wait_s`` when given; 0 = do not wait), run it, then the due periodic tasks (and
        the readable task, if its descriptor has bytes or its time has come).

        Returns False once a stop request was served.
        """
        now = self._clock.monotonic()
        rd = self._readable
        fd = self._guarded(rd.fileno, None) if rd is not None else None
        due = min((p.next_t for p in self._periodic), default=now + _IDLE_WAIT_S)
        if rd is not None:
            due = min(due, self._readable_due(rd, fd))
        wait = max(0.0, due - now)
        if max_wait_s is not None:
            wait = min(wait, max(0.0, max_wait_s))
        readable = False
        if fd is not None and self._wake is not None:
            readable = self._select(fd, 0.0 if not self._jobs.empty() else wait)
            wait = 0.0  # a job, if any, is queued by now
        try:
            item = self._jobs.get(timeout=wait) if wait > 0.0 else self._jobs.get_nowait()
        except queue.Empty:
            item = None
        if isinstance(item, _Stop):
            self._finish(item)
            return False
        if item is not None:
            self._run_job(*item)
        now = self._clock.monotonic()
        if rd is not None and (readable or now >= self._readable_due(rd, fd)):
            rd.not_before = now + _READABLE_MIN_S
            if fd is None:
                rd.next_poll = max(rd.next_poll + rd.poll_s, now)
            self._call(rd.fn)
        for p in self._periodic:
            if now >= p.next_t:
                scheduled, period = p.next_t, p.period_s
                p.next_t = max(scheduled + period, now)
                self._call(p.fn)
                if p.period_s != period:  # the task changed its pace: the next run by the new
                    p.next_t = max(scheduled + p.period_s, now)
        return True

    def _readable_due(self, rd: _Readable, fd: int | None) -> float:
        """When the readable task runs without bytes: its own deadline (``due``), or, with no
        descriptor to wait on, its poll period; never twice within _READABLE_MIN_S."""
        if fd is None:
            return max(rd.next_poll, rd.not_before)
        if rd.due is None:
            return math.inf
        return max(float(self._guarded(rd.due, math.inf)), rd.not_before)

    def _select(self, fd: int, wait: float) -> bool:
        """Block until ``fd`` has bytes, a job wakes the pipe, or ``wait`` s; True if readable.

        A descriptor readable again within _READABLE_MIN_S of its last service (one that stays
        readable: a flood, a hang-up the task has not seen yet) is served no sooner than that.
        """
        assert self._wake is not None and self._readable is not None
        try:
            ready, _, _ = select.select([self._wake[0], fd], [], [], wait)
        except (OSError, ValueError):  # closed under us: the task finds out when it reads
            ready = [fd]
        if self._wake[0] in ready:
            with contextlib.suppress(BlockingIOError, OSError):
                os.read(self._wake[0], 4096)
        if fd not in ready:
            return False
        hold = self._readable.not_before - self._clock.monotonic()
        if hold > 0.0:
            with contextlib.suppress(OSError, ValueError):
                select.select([self._wake[0]], [], [], hold)
        return True

    def _call(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except Exception as e:  # last guard: the thread must live
            self.periodic_errors += 1
            if not self._shutting_down():
                self._log(f"{self.name}: periodic task failed: {e!r}")

    def _guarded(self, fn: Callable[[], Any], fallback: Any) -> Any:
        try:
            return fn()
        except Exception as e:  # a driver's accessor failing must not end the thread
            self.periodic_errors += 1
            self._log(f"{self.name}: readable task's accessor failed: {e!r}")
            return fallback

    def _run_job(self, fn: Callable[[], Any], fut: concurrent.futures.Future[Any]) -> None:
        if not fut.set_running_or_notify_cancel():
            return
        self.jobs_run += 1
        try:
            fut.set_result(fn())
        except BaseException as e:  # handed to the waiting caller
            fut.set_exception(e)

    def _finish(self, stop: _Stop) -> None:
        if stop.final is not None:
            try:
                stop.final()
            except (HopperError, OSError) as e:
                self._log(f"{self.name}: final job failed: {e}")
        if self._thread is None:  # driven by the caller: no loop left to close the pipe
            self._close_wake()
