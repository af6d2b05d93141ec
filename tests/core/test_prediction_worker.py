"""The takeoff prediction's child process: started on demand, stopped after use, killed if hung."""

from __future__ import annotations

from hopper_core.dynamics.worker import PredictionWorker
from hopper_core.params import load_params


def test_a_prediction_runs_in_a_child_that_is_let_go_afterwards() -> None:
    worker = PredictionWorker()
    assert not worker.alive
    future = worker.submit(load_params(), 0.5, 9.81, 1.1, 0.7)
    result = future.result(timeout=600)  # a guard on the child, not a timing check
    assert result.range_m > 0.1 and result.charge == 0.5
    assert worker.alive and worker.started == 1
    worker.stop()
    assert not worker.alive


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
