"""Peer process of test_interfaces_across_processes: echoes every hopper_msgs type back.

Messages arriving on ``in/<Type>`` are published unchanged on ``out/<Type>``. Each service
``srv/<Type>`` answers ``sample(Response, 5)`` when the request equals ``sample(Request, 3)`` and
a default response otherwise; the ``hop`` action checks its goal the same way and sends feedback
``sample(Feedback, 4)`` and result ``sample(Result, 5)``. The test process compares.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rclpy
from _ros_helpers import sample_message
from interfaces import interface_names
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


class InterfacePeer(Node):
    def __init__(self) -> None:
        super().__init__("interface_peer")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        msgs = importlib.import_module("hopper_msgs.msg")
        srvs = importlib.import_module("hopper_msgs.srv")
        actions = importlib.import_module("hopper_msgs.action")
        self._keep: list[Any] = []
        for name in interface_names("msg"):
            cls = getattr(msgs, name)
            pub = self.create_publisher(cls, f"out/{name}", qos)
            self._keep.append(self.create_subscription(cls, f"in/{name}", pub.publish, qos))
        for name in interface_names("srv"):
            srv = getattr(srvs, name)
            self.create_service(srv, f"srv/{name}", self._make_handler(srv))
        self._hop = actions.Hop
        self._action = ActionServer(self, self._hop, "hop", self._execute_hop)

    @staticmethod
    def _make_handler(srv: Any) -> Any:
        def handle(request: Any, response: Any) -> Any:
            if request == sample_message(srv.Request, 3):
                return sample_message(srv.Response, 5)
            return response

        return handle

    def _execute_hop(self, goal_handle: Any) -> Any:
        if goal_handle.request != sample_message(self._hop.Goal, 3):
            goal_handle.abort()
            return self._hop.Result()
        # A feedback message sent before DDS matched the client's feedback reader is lost
        # (volatile), and the test then waits for it in vain (seen under load): wait, bounded,
        # until the graph shows the reader.
        deadline = time.monotonic() + 20.0
        while self.count_subscribers("hop/_action/feedback") == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        goal_handle.publish_feedback(sample_message(self._hop.Feedback, 4))
        goal_handle.succeed()
        return sample_message(self._hop.Result, 5)


def main() -> None:
    rclpy.init()
    node = InterfacePeer()
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
