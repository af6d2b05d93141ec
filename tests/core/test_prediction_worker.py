"""The takeoff prediction's child process: started on demand, stopped after use, killed if hung."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from hopper_core.dynamics.worker import PredictionWorker, compiled_signatures
from hopper_core.params import load_params

# A parent that starts a model child, says the child's pid, then is killed with SIGKILL.
_KILLED_PARENT = textwrap.dedent(
    """
    import os, signal, sys
    from hopper_core.dynamics.worker import PredictionWorker
    w = PredictionWorker()
    w.warm()
    print(w._pool.submit(os.getpid).result(timeout=600), flush=True)
    sys.stdin.readline()
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_prediction_runs_in_a_child_that_is_let_go_afterwards() -> None:
    worker = PredictionWorker()
    assert not worker.alive
    future = worker.submit(load_params(), 0.5, 9.81, 1.1, 0.7)
    result = future.result(timeout=600)  # a guard on the child, not a timing check
    assert result.range_m > 0.1 and result.charge == 0.5
    assert worker.alive and worker.started == 1
    worker.stop()
    assert not worker.alive


def test_the_warm_child_has_loaded_everything_a_prediction_calls() -> None:
    """Warmed while the spring charges, the child loads no compiled function when the
    prediction comes (numba loads each from its cache at its first call: with the import alone
    the release waited about 1 s for that), whichever charge and gravity it is asked."""
    worker = PredictionWorker()
    worker.warm()
    pool = worker._pool
    assert pool is not None
    try:
        before = pool.submit(compiled_signatures).result(timeout=600)
        assert before, "the warm-up loaded no compiled function"
        for charge, gravity in ((0.3, 9.81), (0.88, 9.81), (1.0, 9.81), (0.5, 1.62)):
            worker.submit(load_params(), charge, gravity, 1.1, 0.7).result(timeout=600)
            assert pool.submit(compiled_signatures).result(timeout=600) == before, charge
    finally:
        worker.stop()


def test_stop_with_kill_kills_a_child_that_does_not_answer() -> None:
    worker = PredictionWorker()
    worker.warm()
    pool = worker._pool
    assert pool is not None
    pool.submit(int).result(timeout=600)  # the child is up
    children = list(pool._processes.values())
    assert len(children) == 1 and children[0].is_alive()
    worker.stop(kill=True)
    # The pool's management thread reaps its children too: a join that lost that race to
    # waitpid returns with the exit code not yet set. Ask again (bounded; not a timing check).
    for _ in range(600):
        children[0].join(timeout=0.1)
        if children[0].exitcode is not None:
            break
    assert children[0].exitcode == -9  # SIGKILL: a hung prediction is not waited for
    assert not worker.alive


def test_the_child_exits_when_its_parent_is_killed() -> None:
    """A cycle killed with kill -9 mid-hop must not leave its model child (100-180 MB) behind."""
    parent = subprocess.Popen(
        [sys.executable, "-c", _KILLED_PARENT],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert parent.stdin is not None and parent.stdout is not None
    child = int(parent.stdout.readline())
    try:
        assert _alive(child)
        parent.stdin.write("\n")
        parent.stdin.flush()
        assert parent.wait(timeout=600) == -signal.SIGKILL
        # Bounded wait for the orphan watch (it looks every ORPHAN_CHECK_S); not a timing check.
        deadline = time.monotonic() + 60.0
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child)
    finally:
        if _alive(child):
            os.kill(child, signal.SIGKILL)
