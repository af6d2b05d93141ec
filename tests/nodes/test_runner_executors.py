"""The executors a node can spin on: chosen by name or HOPPER_EXECUTOR, unknown names refused."""

from __future__ import annotations

import os
import threading
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Header

from hopper_ros import runner
from hopper_ros.node import Node as StackNode


def test_the_default_and_the_environment_choose_the_executor(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(runner.EXECUTOR_ENV, raising=False)
    assert runner.executor_name() == runner.DEFAULT_EXECUTOR == "events"
    assert runner.executor_name(composed=True) == runner.COMPOSED_DEFAULT_EXECUTOR == "events"
    monkeypatch.setenv(runner.EXECUTOR_ENV, "events")
    assert runner.executor_name() == runner.executor_name(composed=True) == "events"


def test_an_unknown_executor_is_refused_with_the_known_ones() -> None:
    with pytest.raises(ValueError, match="single, events, threads, mixed"):
        runner.make_executor("multi")


@pytest.mark.parametrize("name", runner.EXECUTORS)
def test_each_executor_delivers_a_message(ros_context: Context, name: str) -> None:
    executor = runner.make_executor(name, ros_context)
    if name == "single":
        assert isinstance(executor, SingleThreadedExecutor)
    node = Node(f"executor_probe_{name}", context=ros_context)
    got: list[Header] = []
    node.create_subscription(Header, "probe/header", got.append, 10)
    pub = node.create_publisher(Header, "probe/header", 10)
    executor.add_node(node)
    try:
        for _ in range(200):  # the runners' loop turn (on the EventsExecutor: up to the
            pub.publish(Header(frame_id=name))  # timeout, not one callback)
            runner.spin_for(executor, 0.05)
            if got:
                break
        assert got and got[0].frame_id == name
    finally:
        executor.shutdown()
        node.destroy_node()


def threads_serving(executor: Any, nodes: list[Node], topic: str) -> dict[str, str]:
    """The name of the thread each node's callback ran on, after one message reached them all;
    the executor is shut down and the nodes destroyed."""
    seen: dict[str, str] = {}
    for node in nodes:
        name = node.get_name()
        node.create_subscription(
            Header,
            topic,
            lambda _m, name=name: seen.setdefault(name, threading.current_thread().name),
            10,
        )
        executor.add_node(node)
    pub = nodes[0].create_publisher(Header, topic, 10)
    try:
        for _ in range(400):
            pub.publish(Header())
            executor.spin_once(timeout_sec=0.05)
            if len(seen) == len(nodes):
                break
        return seen
    finally:
        assert executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()


def test_threads_spins_each_node_on_a_thread_of_its_own(ros_context: Context) -> None:
    executor = runner.make_executor("threads", ros_context)
    nodes = [Node(f"threads_probe_{i}", context=ros_context) for i in range(2)]
    names = [n.get_name() for n in nodes]
    assert threads_serving(executor, nodes, "probe/threads") == {n: n for n in names}


class _Awaiting(StackNode):
    LONG_AWAITS = True


def test_mixed_keeps_a_node_that_awaits_long_on_the_single_threaded_executor(
    ros_context: Context,
) -> None:
    """``mixed``: the cycle (LONG_AWAITS) on a SingleThreadedExecutor, every other node on the
    EventsExecutor (it spins flat out while a coroutine awaits); composed, on two threads."""
    awaiting = _Awaiting("mixed_probe_awaiting", context=ros_context)
    plain = StackNode("mixed_probe_plain", context=ros_context)
    assert runner.executor_for("mixed", awaiting) == "single"
    assert runner.executor_for("mixed", plain) == "events"
    assert runner.executor_for("events", awaiting) == "events"  # only mixed looks at the class
    executor = runner.make_executor("mixed", ros_context)
    assert threads_serving(executor, [plain, awaiting], "probe/mixed") == {
        "mixed_probe_awaiting": "single",
        "mixed_probe_plain": "events",
    }


def test_no_node_of_the_stack_awaits_in_a_task_that_polls() -> None:
    """The cycle's services and hop action are driven by hopper_ros.coro, so ``mixed`` (and the
    composed default) spin it on the EventsExecutor like every other node."""
    from hopper_control.cycle import CycleNode

    assert CycleNode.LONG_AWAITS is False


def test_a_shutdown_before_the_executor_exists_is_a_clean_stop() -> None:
    """SIGTERM between a node's construction and its executor's (seen in CI: the mission's
    'interrupted' line lost to an RCLError from the executor's guard condition)."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    node = Node("shutdown_race_probe", context=ctx)
    ctx.shutdown()  # what rclpy's signal handler does
    runner.spin_node(node)  # returns: no RCLError
    node.destroy_node()


def test_a_signal_while_the_node_is_built_exits_1_with_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    def factory() -> Node:
        rclpy.shutdown()  # what rclpy's signal handler does, half way through a constructor
        return Node("never_built")

    with pytest.raises(SystemExit) as stopped:
        runner.run(factory, args=["probe", "--ros-args", "-p", "x:=1"])
    assert stopped.value.code == 1
    assert "stopped while starting" in capsys.readouterr().err


def test_the_launcher_composes_and_runs_processes_on_events(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from hopper_bringup.launcher import parse_args

    monkeypatch.delenv(runner.EXECUTOR_ENV, raising=False)
    assert parse_args(["--compose"]).executor == "events"
    assert parse_args([]).executor == "events"
    assert parse_args(["--compose", "--executor", "single"]).executor == "single"
    monkeypatch.setenv(runner.EXECUTOR_ENV, "threads")
    assert parse_args(["--compose"]).executor == parse_args([]).executor == "threads"
