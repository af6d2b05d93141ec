"""The cycle node's ``hopper/hop`` action: a goal is checked, then driven step by step.

The supervisor decides every step of a hop goal (hopper_core.cycle.supervisor); this holds what
only a node can: the goal handle, its feedback and its end, the signature check before the
supervisor sees the goal, and the cancel (refused with auth required: action_msgs/CancelGoal
carries no signature; the signed ``hopper/abort`` stops a hop). No exception escapes: it becomes
the result, INTERNAL with its words.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.action import CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle

from hopper_core import names
from hopper_core.cycle.supervisor import (
    Clocks,
    CycleSupervisor,
    GoalEnd,
    HopResultView,
    goal_end,
)
from hopper_msgs.action import Hop
from hopper_msgs.msg import ErrorCode
from hopper_ros import coro
from hopper_ros.auth import OPERATOR, NodeAuth
from hopper_ros.convert_cycle import hop_feedback, hop_result
from hopper_ros.node import Node
from hopper_ros.steps import StepDriver


class HopAction:
    """``hopper/hop`` on ``node``: ``t()`` reads the node's clocks, ``apply()`` carries out the
    supervisor's effects."""

    def __init__(
        self,
        node: Node,
        supervisor: CycleSupervisor,
        steps: StepDriver,
        auth: NodeAuth,
        *,
        t: Callable[[], Clocks],
        apply: Callable[[], None],
    ) -> None:
        self._node = node
        self._sup = supervisor
        self._steps = steps
        self._auth = auth
        self._t = t
        self._apply = apply
        self._hop_goal: ServerGoalHandle | None = None
        self._server = coro.ActionServer(
            node,
            Hop,
            names.HOP_ACTION,
            execute_callback=self._execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,  # refusals abort with their code
            cancel_callback=self._on_cancel,
        )

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        """Cancel = abort, except while the jump is under way (nothing can stop it then). With
        auth required a cancel is refused: action_msgs/CancelGoal carries no signature (the
        signed ``hopper/abort`` stops a hop)."""
        if self._auth.required:
            return CancelResponse.REJECT
        if goal_handle is not self._hop_goal:
            return CancelResponse.ACCEPT  # not driving the cycle now: the goal ends itself
        accepted = self._sup.cancel_goal(self._t())
        self._apply()
        return CancelResponse.ACCEPT if accepted else CancelResponse.REJECT

    async def _execute(self, goal_handle: ServerGoalHandle) -> Hop.Result:
        goal = goal_handle.request
        sup = self._sup
        refused = self._auth.refuse_request(names.HOP_ACTION, goal, OPERATOR)
        if refused is not None:  # before the supervisor sees it: no running hop is touched
            now = sup.result(int(refused.code), str(refused), self._t())
            goal_handle.abort()
            return hop_result(
                HopResultView(
                    int(refused.code),
                    str(refused),
                    spring_held=now.spring_held,
                    held_charge_level=now.held_charge_level,
                )
            )
        try:
            run_ = sup.hop_goal_of(goal, self._t())
            self._apply()
            if not run_.done:
                self._hop_goal = goal_handle
            result = await self._steps.run(
                run_,
                lambda: goal_handle.is_cancel_requested,
                lambda status: self._feedback(goal_handle, status),
            )
            self._apply()
            return self._finish_goal(goal_handle, result)
        except Exception as e:  # no exception escapes a callback: it becomes the result
            text = f"hop failed inside the cycle node: {type(e).__name__}: {e}"
            self._node.get_logger().error(text)
            sup.goal_active = False
            return self._finish_goal(goal_handle, HopResultView(ErrorCode.INTERNAL, text))
        finally:
            if self._hop_goal is goal_handle:
                self._hop_goal = None

    def _feedback(self, goal_handle: ServerGoalHandle, status: str = "") -> None:
        phase, progress, charge, text = self._sup.feedback(status)
        goal_handle.publish_feedback(hop_feedback(phase, progress, charge, text))

    def _finish_goal(self, goal_handle: ServerGoalHandle, view: HopResultView) -> Hop.Result:
        end = goal_end(view, goal_handle.is_cancel_requested)
        if end is GoalEnd.SUCCEEDED:
            phase, _, charge, _ = self._sup.feedback()
            goal_handle.publish_feedback(
                hop_feedback(phase, 1.0, charge, f"done: {view.error_msg}")
            )
            goal_handle.succeed()
        elif end is GoalEnd.CANCELED:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return hop_result(view)


__all__ = ["HopAction"]
