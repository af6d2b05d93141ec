"""hopper_ros.node: the stack's publishers carry no default QoS event handlers; subscriptions do."""

from __future__ import annotations

from rclpy.context import Context
from rclpy.event_handler import EventHandler, PublisherEventCallbacks
from std_msgs.msg import String

from hopper_ros.node import LifecycleNode, Node


def _handlers(node: Node) -> int:
    return sum(isinstance(w, EventHandler) for w in node.waitables)


def test_publishers_have_no_default_event_handlers_and_subscriptions_keep_theirs(
    ros_context: Context,
) -> None:
    node = Node("stack_node_probe", context=ros_context)
    try:
        before = _handlers(node)
        node.create_publisher(String, "a", 10)
        assert _handlers(node) == before
        node.create_subscription(String, "b", lambda _m: None, 10)
        # rclpy's default incompatible-QoS handler (and incompatible-type, where the rmw has it)
        assert _handlers(node) > before
        with_sub = _handlers(node)
        seen: list[object] = []
        node.create_publisher(
            String,
            "c",
            10,
            event_callbacks=PublisherEventCallbacks(
                matched=seen.append, use_default_callbacks=False
            ),
        )
        assert _handlers(node) == with_sub + 1  # callbacks a publisher asks for are its own
    finally:
        node.destroy_node()


def test_lifecycle_publishers_likewise(ros_context: Context) -> None:
    node = LifecycleNode("stack_lifecycle_probe", context=ros_context)
    try:
        before = _handlers(node)
        pub = node.create_lifecycle_publisher(String, "a", 10)
        assert _handlers(node) == before
        assert type(pub).__name__ == "LifecyclePublisher"
    finally:
        node.destroy_node()
