"""The suite's loadgroup scheduler hands a crashed worker's work on and never deadlocks.

Driven as DSession drives it (add_node, add_node_collection, schedule, mark_test_complete,
remove_node) with stand-in workers that record what they were sent; the same scenario on
xdist's own LoadGroupScheduling shows what this scheduler is for (a finished group handed out
again as an empty batch, the crashed test run again). Then a real run on two xdist workers
with a test that kills its own (xdist's scheduler hangs on that file for good).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from _xdist_sched import MIN_QUEUED, CrashSafeLoadGroup
from xdist.scheduler import LoadGroupScheduling

#: Groups in the order a worker is handed them: a group of one test, three plain tests (each
#: its own unit) and a long group, so the worker that dies has finished units behind it.
COLLECTION = [
    "tests/test_b.py::test_only@alone",
    *(f"tests/test_c.py::test_{i}" for i in range(3)),
    *(f"tests/test_a.py::test_{i}@stack" for i in range(4)),
]


class Worker:
    """What the scheduler sees of a worker, and what an xdist worker does with it: it runs the
    tests it was sent in order, each only once it knows the next one or that it will be told
    no more (remote.py's run loop)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.gateway = SimpleNamespace(id=name)
        self.sent: list[int] = []
        self.batches: list[list[int]] = []
        self.ran: list[int] = []
        self.shutting_down = False

    def send_runtest_some(self, indices: list[int]) -> None:
        self.batches.append(list(indices))
        self.sent.extend(indices)

    def shutdown(self) -> None:
        self.shutting_down = True

    def next_test(self) -> int | None:
        """The test it runs next, if it can run one now."""
        queued = self.sent[len(self.ran) :]
        if len(queued) >= MIN_QUEUED or (queued and self.shutting_down):
            return queued[0]
        return None

    def __repr__(self) -> str:
        return self.name


def config() -> Any:
    # Groups in collection order (no reordering by size), so the first worker finishes small
    # units before it dies.
    return SimpleNamespace(
        getvalue=lambda name: {"tx": ["2*popen"], "dist": "loadgroup"}[name],
        option=SimpleNamespace(loadscopereorder=False),
    )


def step(sched: Any, worker: Worker) -> bool:
    i = worker.next_test()
    if i is None:
        return False
    worker.ran.append(i)
    sched.mark_test_complete(worker, i)
    return True


def drive(sched: Any, workers: list[Worker], steps: int = 1000) -> None:
    """Every worker runs what it can until none can run anything."""
    for _ in range(steps):
        if not any([step(sched, w) for w in workers]):
            return
    raise AssertionError("the workers never stopped")


def crash_and_replace(cls: type[LoadGroupScheduling]) -> tuple[Any, list[Worker], str]:
    """gw0 runs two tests and dies in its third; gw2 replaces it; everyone runs what they can.
    Returns the scheduler, the workers and the test gw0 died in."""
    sched = cls(config())
    a, b = Worker("gw0"), Worker("gw1")
    for w in (a, b):
        sched.add_node(w)
        sched.add_node_collection(w, COLLECTION)
    sched.schedule()
    step(sched, a)
    step(sched, a)
    dying = a.next_test()
    assert dying is not None
    crashed = sched.remove_node(a)
    assert crashed == COLLECTION[dying]
    c = Worker("gw2")
    sched.add_node(c)
    sched.add_node_collection(c, COLLECTION)
    sched.schedule()
    drive(sched, [b, c])
    return sched, [a, b, c], crashed


def test_a_crashed_worker_s_tests_run_once_and_the_crash_is_not_run_again() -> None:
    sched, workers, crashed = crash_and_replace(CrashSafeLoadGroup)
    ran = [COLLECTION[i] for w in workers for i in w.ran]
    assert sorted(ran) == sorted(t for t in COLLECTION if t != crashed)
    assert all(batch for w in workers for batch in w.batches)  # nothing finished handed out
    assert not sched.has_pending and sched.tests_finished
    assert all(w.shutting_down for w in workers[1:])


def test_xdist_s_own_scheduler_hands_out_finished_work_and_the_crash_again() -> None:
    """xdist 3.8.0 hands the dead worker's finished groups out again, as empty batches no
    worker reports on (with more of them than completions left, the run ends with idle
    workers and tests never run: pytest-xdist issue 1378), and runs the crashed test again.
    If this starts failing, xdist is fixed: _xdist_sched can go."""
    try:
        _, workers, crashed = crash_and_replace(LoadGroupScheduling)
    except RuntimeError:  # the sanity check of xdist's upstream fix
        pytest.fail("xdist refuses an empty batch now: its upstream fix is released")
    assert [] in [batch for w in workers for batch in w.batches]
    assert crashed in [COLLECTION[i] for w in workers[1:] for i in w.ran]


CRASHING = """
import os
import pytest


@pytest.mark.parametrize("i", range(6))
def test_small(i):
    pass


@pytest.mark.xdist_group("g")
def test_g1():
    pass


@pytest.mark.xdist_group("g")
def test_g2():
    os._exit(1)


@pytest.mark.xdist_group("g")
def test_g3():
    pass


@pytest.mark.parametrize("i", range(4))
def test_tail(i):
    pass
"""


def test_a_real_run_with_a_crashing_test_ends_and_reports_it(tmp_path: Path) -> None:
    """Two real xdist workers, a group whose middle test kills its worker: the run ends with
    that one test failed and every other run (xdist's own scheduler hangs here for good)."""
    (tmp_path / "test_crash.py").write_text(CRASHING)
    (tmp_path / "conftest.py").write_text(
        f"import sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from _xdist_sched import CrashSafeLoadGroup\n\n\n"
        "def pytest_xdist_make_scheduler(config, log):\n"
        "    return CrashSafeLoadGroup(config, log)\n"
    )
    # The limit only ends a hang: a run that ends passes or fails on its output.
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-n",
            "2",
            "--dist",
            "loadgroup",
            "-p",
            "no:cacheprovider",
            "test_crash.py",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert "1 failed, 12 passed" in out.stdout, out.stdout[-2000:]
    assert "crashed while running 'test_crash.py::test_g2'" in out.stdout
