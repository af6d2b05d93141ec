"""The executors a node can spin on: chosen by name or HOPPER_EXECUTOR, unknown names refused."""

from __future__ import annotations

import pytest
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Header

from hopper_ros import runner


def test_the_default_and_the_environment_choose_the_executor(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(runner.EXECUTOR_ENV, raising=False)
    assert runner.executor_name() == runner.DEFAULT_EXECUTOR == "single"
    monkeypatch.setenv(runner.EXECUTOR_ENV, "events")
    assert runner.executor_name() == "events"


def test_an_unknown_executor_is_refused_with_the_known_ones() -> None:
    with pytest.raises(ValueError, match="single, events"):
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
        for _ in range(200):
            pub.publish(Header(frame_id=name))
            executor.spin_once(timeout_sec=0.05)
            if got:
                break
        assert got and got[0].frame_id == name
    finally:
        executor.shutdown()
        node.destroy_node()
