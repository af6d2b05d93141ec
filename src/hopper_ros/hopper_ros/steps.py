"""Driving the cycle supervisor's step runs from a node's executor.

The supervisor hands the charge service and the hop goal over as runs of steps
(:class:`hopper_core.cycle.supervisor.ChargeRun`, ``HopGoalRun``): PLAN (turn a range into a
charge), OPERATE (one operation, to its outcome), DONE (the result). What the node must do for
each step is the same for every run, and is here: begin the operation and await its outcome
(a coroutine, never a blocked executor), run the planner in a child process (the takeoff model
never loads into the onboard process), hand back each answer with the goal's cancel state and
the time, and send feedback while a hop is under way.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hopper_core.cycle import Operation
from hopper_core.cycle.supervisor import Clocks, GoalStep, HopResultView, StepKind
from hopper_core.dynamics.worker import child_pool
from hopper_ros.coro import Broadcast, Signal

#: begin(operation, **kwargs) -> (code, words, the outcome's signal; None when refused)
Begin = Callable[..., tuple[int, str, Signal[Any] | None]]


class StepDriver:
    """Runs step runs for one node. ``begin`` starts an operation in the supervisor,
    ``clocks`` reads the node's clocks, ``wake`` is set at phase changes, outcomes and by a
    timer (at least 2 Hz)."""

    def __init__(self, begin: Begin, clocks: Callable[[], Clocks], wake: Broadcast) -> None:
        self._begin = begin
        self._clocks = clocks
        self._wake = wake

    async def operate(
        self, operation: Operation, feedback: Callable[[], None] | None = None, **kwargs: float
    ) -> tuple[int, str]:
        """Begin an operation and await its outcome (code, words); ``feedback`` is called at
        each wake while it runs."""
        code, message, future = self._begin(operation, **kwargs)
        if future is None:
            return code, message
        while feedback is not None and not future.done():
            feedback()
            await self._wake.wait()
        outcome = await future
        return int(outcome.code), outcome.message

    async def plan(self, call: tuple[Any, ...]) -> Any:
        """``fn(*args)`` in a child process started for it and stopped when the answer is in;
        its exception is the answer (the run turns it into the goal's refusal)."""
        pool = child_pool()
        try:
            return await self._wake.until_done(pool.submit(*call))
        except Exception as e:
            return e
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    async def run(
        self,
        run_: Any,
        cancelled: Callable[[], bool] = lambda: False,
        feedback: Callable[[str], None] | None = None,
    ) -> HopResultView:
        """Drive ``run_`` to DONE: each step's status sent as feedback as it begins, the hop's
        progress while it flies; its result."""
        step: GoalStep = run_.first()
        while step.kind is not StepKind.DONE:
            if feedback is not None and step.status:
                feedback(step.status)
            if step.kind is StepKind.PLAN:
                run_.planned(await self.plan(run_.plan_call()), self._clocks())
                step = run_.proceed(cancelled(), self._clocks())
                continue
            assert step.operation is not None
            during = None
            if feedback is not None and step.operation is Operation.HOP:
                during = lambda: feedback("")  # noqa: E731
            code, message = await self.operate(step.operation, during, **step.kwargs)
            step = run_.operated(code, message, cancelled(), self._clocks())
        assert step.result is not None
        return step.result
