"""hopper_ros.coro: services and actions whose coroutines wait without a task that polls.

On each executor the stack runs (SingleThreadedExecutor, EventsExecutor): the response or the
result arrives when the awaited Signal is set, and the waiting coroutine is resumed once for it,
not at every executor turn (the EventsExecutor re-posts an rclpy task that waits at once: it
resumed the same coroutine thousands of times a second).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import pytest
import rclpy.node
from rclpy.action import ActionClient
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.context import Context
from std_srvs.srv import Trigger

from hopper_msgs.action import Hop
from hopper_msgs.msg import ErrorCode
from hopper_msgs.srv import Discharge
from hopper_ros import coro, runner
from hopper_ros.node import Node


class Counted:
    """An awaitable that counts how often the coroutine awaiting it was resumed while the
    signal was not set (a polling task: every executor turn; driven: once, when it is set)."""

    def __init__(self, signal: coro.Signal[Any]) -> None:
        self.signal = signal
        self.resumed_pending = 0

    def __await__(self) -> Generator[Any, None, Any]:
        first = True
        while not self.signal.done():
            if not first:
                self.resumed_pending += 1
            first = False
            yield self.signal
        return self.signal.result()


class Waiting(Node):
    """A service, a failing service and an action that wait for ``release`` (a plain service);
    the services through hopper_ros.node.Node.create_service, which drives a coroutine."""

    def __init__(self, context: Context) -> None:
        super().__init__("coro_probe", context=context)
        self.signal: coro.Signal[str] = coro.Signal()
        self.counted = Counted(self.signal)
        coro.create_service(self, Discharge, "probe/wait", self._wait)
        coro.create_service(self, Discharge, "probe/fail", self._fail)
        # rclpy's own task (a waiting one holds its callback group: a reentrant one, so that
        # probe/release still runs; a driven service returns at once and holds nothing)
        rclpy.node.Node.create_service(
            self, Discharge, "probe/rclpy", self._wait, callback_group=ReentrantCallbackGroup()
        )
        self.create_service(Trigger, "probe/release", self._release)
        self.action = coro.ActionServer(self, Hop, "probe/hop", execute_callback=self._execute)

    async def _wait(self, _req: Any, res: Discharge.Response) -> Discharge.Response:
        res.error_msg = await self.counted
        return res

    async def _fail(self, _req: Any, _res: Any) -> Any:
        await self.counted
        raise ValueError("the probe fails")

    async def _execute(self, goal_handle: Any) -> Hop.Result:
        text = await self.counted
        goal_handle.succeed()
        return Hop.Result(error_msg=text)

    def _release(self, _req: Any, res: Trigger.Response) -> Trigger.Response:
        self.signal.set_result("released")
        res.success = True
        return res


def spin_until(executor: Any, future: Any, turns: int = 400) -> None:
    for _ in range(turns):
        if future.done():
            return
        executor.spin_once(timeout_sec=0.05)
    raise AssertionError("no answer")


@pytest.fixture(params=["single", "events"])
def stack(request: pytest.FixtureRequest, ros_context: Context) -> Any:
    executor = runner.make_executor(request.param, ros_context)
    node = Waiting(ros_context)
    caller = Node("coro_caller", context=ros_context)
    executor.add_node(node)
    executor.add_node(caller)
    yield executor, node, caller
    executor.shutdown()
    caller.destroy_node()
    node.destroy_node()


def release_after_turns(executor: Any, node: Waiting, caller: Node, turns: int = 30) -> None:
    """Spin ``turns`` executor turns with the coroutine waiting, then release it."""
    for _ in range(turns):
        executor.spin_once(timeout_sec=0.01)
    assert not node.signal.done()
    client = caller.create_client(Trigger, "probe/release")
    assert client.wait_for_service(timeout_sec=10.0)
    spin_until(executor, client.call_async(Trigger.Request()))


def ask_while_waiting(stack: Any, service: str) -> Discharge.Response:
    """Call ``service``; the answer, which comes after its coroutine was released."""
    executor, node, caller = stack
    client = caller.create_client(Discharge, service)
    assert client.wait_for_service(timeout_sec=10.0)
    answer = client.call_async(Discharge.Request())
    release_after_turns(executor, node, caller)
    spin_until(executor, answer)
    return answer.result()


def test_a_service_answers_once_its_signal_is_set_without_polling(stack: Any) -> None:
    polls = coro.stats.polls
    assert ask_while_waiting(stack, "probe/wait").error_msg == "released"
    assert stack[1].counted.resumed_pending == 0
    assert coro.stats.polls == polls


def test_the_counter_sees_rclpy_s_own_task_resume_a_waiting_coroutine(stack: Any) -> None:
    """The contrast: the same coroutine as an rclpy service task is resumed while it waits."""
    assert ask_while_waiting(stack, "probe/rclpy").error_msg == "released"
    assert stack[1].counted.resumed_pending >= 10


def test_an_error_in_a_driven_service_is_answered_with_its_code_and_text(stack: Any) -> None:
    answer = ask_while_waiting(stack, "probe/fail")
    assert answer.error_code == ErrorCode.INTERNAL
    assert "ValueError: the probe fails" in answer.error_msg


def test_an_action_goal_ends_once_its_signal_is_set_without_polling(stack: Any) -> None:
    executor, node, caller = stack
    client = ActionClient(caller, Hop, "probe/hop")
    assert client.wait_for_server(timeout_sec=10.0)
    sent = client.send_goal_async(Hop.Goal())
    spin_until(executor, sent)
    goal = sent.result()
    assert goal.accepted
    result = goal.get_result_async()
    release_after_turns(executor, node, caller)
    spin_until(executor, result)
    assert result.result().result.error_msg == "released"
    assert node.counted.resumed_pending == 0


def test_a_signal_is_set_once_and_calls_back_late_subscribers() -> None:
    signal: coro.Signal[int] = coro.Signal()
    seen: list[int] = []
    signal.add_done_callback(lambda s: seen.append(s.result()))
    with pytest.raises(RuntimeError):
        signal.result()
    signal.set_result(1)
    signal.set_result(2)  # ignored
    signal.add_done_callback(lambda s: seen.append(s.result()))
    assert seen == [1, 1]
