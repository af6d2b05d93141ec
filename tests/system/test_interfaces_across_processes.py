"""Every hopper_msgs interface crosses a process boundary over DDS and arrives field-equal."""

from __future__ import annotations

import importlib
import sys
import time
from collections.abc import Callable
from pathlib import Path
from subprocess import Popen
from typing import Any

from _ros_helpers import sample_message, spin_until
from interfaces import interface_names
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

#: The spawn fixture (tests/system/conftest.py): starts a process, stops it at teardown.
Spawn = Callable[..., Popen[str]]

PEER = Path(__file__).with_name("_interface_peer.py")


def test_every_interface_file_is_generated() -> None:
    msgs = importlib.import_module("hopper_msgs.msg")
    srvs = importlib.import_module("hopper_msgs.srv")
    actions = importlib.import_module("hopper_msgs.action")
    for module, kind in ((msgs, "msg"), (srvs, "srv"), (actions, "action")):
        names = interface_names(kind)
        assert names, f"no .{kind} files found"
        for name in names:
            assert hasattr(module, name), f"hopper_msgs.{kind}.{name} was not generated"


def test_messages_services_and_action_cross_processes(
    ros_context: Context, executor: SingleThreadedExecutor, spawn: Spawn
) -> None:
    spawn([sys.executable, str(PEER)], ready_line="ready")
    node = Node("interface_test", context=ros_context)
    executor.add_node(node)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    msgs = importlib.import_module("hopper_msgs.msg")

    sent: dict[str, Any] = {}
    received: dict[str, Any] = {}
    publishers = {}
    for i, name in enumerate(interface_names("msg")):
        cls = getattr(msgs, name)
        sent[name] = sample_message(cls, 10 + i)
        assert sent[name] != cls(), (
            f"sample of {name} equals the default: the test would be vacuous"
        )
        publishers[name] = node.create_publisher(cls, f"in/{name}", qos)

        def store(msg: Any, name: str = name) -> None:
            received[name] = msg

        node.create_subscription(cls, f"out/{name}", store, qos)

    def all_echoed() -> bool:
        missing = [n for n in sent if n not in received]
        for n in missing:
            publishers[n].publish(sent[n])
        return not missing

    # Publish until each echo returns: discovery of 2 x 11 endpoints takes a moment.
    deadline = time.monotonic() + 30.0
    while not all_echoed() and time.monotonic() < deadline:
        spin_until(executor, lambda: False, 0.2)
    assert sorted(received) == sorted(sent), f"no echo for {sorted(set(sent) - set(received))}"
    for name, msg in sent.items():
        assert received[name] == msg, f"{name} changed crossing processes"

    srvs = importlib.import_module("hopper_msgs.srv")
    for name in interface_names("srv"):
        srv = getattr(srvs, name)
        client = node.create_client(srv, f"srv/{name}")
        assert spin_until(executor, client.service_is_ready, 20.0), f"service srv/{name} not found"
        future = client.call_async(sample_message(srv.Request, 3))
        assert spin_until(executor, future.done, 10.0), f"srv/{name} did not answer"
        expected = sample_message(srv.Response, 5)
        assert future.result() == expected, (
            f"{name}: request or response changed crossing processes"
        )

    hop = importlib.import_module("hopper_msgs.action").Hop
    action = ActionClient(node, hop, "hop")
    assert spin_until(executor, action.server_is_ready, 20.0), "hop action server not found"
    feedback: list[Any] = []
    goal_future = action.send_goal_async(
        sample_message(hop.Goal, 3), feedback_callback=lambda fb: feedback.append(fb.feedback)
    )
    assert spin_until(executor, goal_future.done, 10.0)
    goal_handle = goal_future.result()
    assert goal_handle is not None and goal_handle.accepted
    result_future = goal_handle.get_result_async()
    assert spin_until(executor, result_future.done, 10.0)
    assert result_future.result().result == sample_message(hop.Result, 5)
    assert spin_until(executor, lambda: bool(feedback), 5.0)
    assert feedback[0] == sample_message(hop.Feedback, 4)
    action.destroy()
    node.destroy_node()
