"""The takeoff prediction in a child process that lives only while a hop needs it.

The cycle node predicts every takeoff before it releases the pawl, but the model's compiled
kernel (numba, LLVM) costs about 60 MB and 2 s of import: kept in the onboard process it would
be paid for all day for one prediction per hop. :class:`PredictionWorker` starts a child when a
hop begins (it imports and warms the kernel from the on-disk cache while the spring charges),
runs the one prediction, and is stopped when the result is in. Measured cost per prediction:
see ``benchmarks/bench_footprint.py``; how long the release waits for it,
``benchmarks/bench_landing.py`` (docs/dynamics.md).

The warm-up is one hop of the packaged parameter file (:data:`WARM_CHARGE`), not the import
alone: numba loads each compiled function from its cache at its first call, so an import-only
child still spent about 1 s of the prediction, after the spring was locked, loading them.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor

from hopper_core.dynamics.result import HopResult
from hopper_core.params import HopperParams

#: How often a model child looks whether its parent is still there, s.
ORPHAN_CHECK_S = 0.5
#: The warm-up hop's charge: a part charge, so its takeoff pivots on the toe and its landing
#: runs the flexible flight, the tumble and a righting (every compiled function a prediction
#: calls; ``compiled_signatures`` says which are loaded).
WARM_CHARGE = 0.5


def _exit_when_orphaned(parent_pid: int) -> None:
    """(child, daemon thread) Exit once the parent is gone (the child is reparented)."""
    tick = threading.Event()
    while not tick.wait(ORPHAN_CHECK_S):
        if os.getppid() != parent_pid:
            os._exit(0)


def _child_start(parent_pid: int, warm: Callable[[], None] | None) -> None:
    """(child) The pool's initializer: the orphan watch first, then the caller's warm-up."""
    threading.Thread(
        target=_exit_when_orphaned, args=(parent_pid,), name="orphan-watch", daemon=True
    ).start()
    if warm is not None:
        warm()


def child_pool(warm: Callable[[], None] | None = None) -> ProcessPoolExecutor:
    """A one-process pool for the model (spawn: the caller is multi-threaded, fork would copy
    its locks) whose child exits on its own once the caller's process is gone.

    A pool's child holds both ends of its call queue, so it never sees the parent die: a cycle
    killed with ``kill -9`` mid-hop used to leave its model child (100-180 MB, the compiled
    kernel loaded) running for good, one more after every crash. ``warm`` (picklable) runs in
    the child when it starts.
    """
    return ProcessPoolExecutor(
        max_workers=1,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_child_start,
        initargs=(os.getpid(), warm),
    )


def _warm() -> None:
    """In the child: load the kernel and every compiled function now (one hop of the
    packaged file on Earth), so the prediction itself is quick."""
    from hopper_core.bodies import (  # noqa: PLC0415 - child only
        DEFAULT_MU_D,
        DEFAULT_MU_S,
        EARTH_GRAVITY_MPS2,
    )
    from hopper_core.dynamics.hop import simulate_hop  # noqa: PLC0415 - the child's whole point
    from hopper_core.params import load_params  # noqa: PLC0415

    simulate_hop(load_params(), WARM_CHARGE, EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D)


def compiled_signatures() -> tuple[tuple[str, str, str], ...]:
    """(module, function, signature) of every compiled (numba) function of ``hopper_core``
    loaded in this process: what a prediction would have to load first. A diagnostic, run in
    the child."""
    out: list[tuple[str, str, str]] = []
    for name, module in sorted(sys.modules.items()):
        if not name.startswith("hopper_core."):
            continue
        for attr, obj in sorted(vars(module).items()):
            if hasattr(obj, "py_func") and hasattr(obj, "signatures"):
                out.extend((name, attr, str(sig)) for sig in obj.signatures)
    return tuple(sorted(out))


def predict(
    params: HopperParams, charge: float, gravity: float, mu_s: float, mu_d: float
) -> HopResult:
    """One :func:`~hopper_core.dynamics.hop.simulate_hop` (run in the child)."""
    from hopper_core.dynamics.hop import simulate_hop  # noqa: PLC0415 - child only

    return simulate_hop(params, charge=charge, gravity=gravity, mu_s=mu_s, mu_d=mu_d)


class PredictionWorker:
    """A one-process pool started on demand (:meth:`warm`) and stopped after each result."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self.started = 0  # children started, for diagnostics

    @property
    def alive(self) -> bool:
        return self._pool is not None

    def warm(self) -> None:
        """Start the child (idempotent); it loads the kernel while the caller goes on."""
        if self._pool is None:
            self._pool = child_pool(_warm)
            self.started += 1
            self._pool.submit(int)  # makes the pool spawn its child now

    def submit(
        self, params: HopperParams, charge: float, gravity: float, mu_s: float, mu_d: float
    ) -> Future[HopResult]:
        self.warm()
        assert self._pool is not None
        return self._pool.submit(predict, params, charge, gravity, mu_s, mu_d)

    def stop(self, kill: bool = False) -> None:
        """Let the child go (it is started again by the next :meth:`warm`); ``kill``: a child
        that does not answer is killed (SIGKILL), not left to finish."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # The pool's own list of its children (CPython keeps it in ``_processes``; Python 3.14
        # adds kill_workers() for this). Read before shutdown, which forgets them.
        children = list(getattr(pool, "_processes", {}).values()) if kill else []
        pool.shutdown(wait=False, cancel_futures=True)
        for child in children:
            child.kill()
