"""``--dist loadgroup`` that survives a crashed worker (pytest-xdist 3.8.0 deadlocks there).

When a worker dies (the suite's watchdog ends one that is stuck, tests/conftest.py), xdist's
LoadScopeScheduling puts the dead worker's whole workload back on the queue, its finished
groups too, and starts the crashed test again. A finished group reaches a live worker as an
empty batch it never reports on, so the run's last units are never handed out: every worker
waits for its next item and the run hangs until CI's limit (the clean-clone runs of session 13
and the CI run after it: 90 minutes, most of them idle). A replacement worker handed one group
of one test waits too, for the second item it needs before it runs the first.
(pytest-dev/pytest-xdist issues 1323, 1327 and 1378; the fixes merged upstream are not in a
release yet.)

:class:`CrashSafeLoadGroup` keeps xdist's grouping and changes two things: a dead worker's
groups go back on the queue only with the tests they still have to run, without the one it
crashed in (reported failed already; run again it would cost another watchdog period), and a
worker is handed groups until it holds at least two tests or the queue is empty.
"""

from __future__ import annotations

from typing import Any

from xdist.scheduler import LoadGroupScheduling

#: A worker runs an item only once it knows the next one (or that there is none).
MIN_QUEUED = 2


class CrashSafeLoadGroup(LoadGroupScheduling):  # type: ignore[misc]
    """xdist's loadgroup scheduling, with a crashed worker's work handed on as above."""

    def remove_node(self, node: Any) -> str | None:
        workload = self.assigned_work.pop(node)
        if not self._pending_of(workload):
            return None
        crashitem = next(
            nodeid for unit in workload.values() for nodeid, done in unit.items() if not done
        )
        workload[self._split_scope(crashitem)][crashitem] = True
        for scope, unit in workload.items():
            if not all(unit.values()):
                self.workqueue[scope] = unit
        for other in self.assigned_work:
            self._reschedule(other)
        return crashitem

    def _reschedule(self, node: Any) -> None:
        if node.shutting_down:
            return
        while self.workqueue and self._pending_of(self.assigned_work[node]) < MIN_QUEUED:
            self._assign_work_unit(node)
        if not self.workqueue:
            node.shutdown()
