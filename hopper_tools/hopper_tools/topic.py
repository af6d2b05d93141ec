"""``hopper topic``: a small stand-in for ``ros2 topic`` (ros2cli is not on PyPI).

    hopper topic list
    hopper topic echo servo/states --count 1
    hopper topic hz board/state --window 5
    hopper topic pub teleop/command hopper_msgs/msg/TeleopCommand "{action: 1, heading: 0.5, deadman: true}" --rate 10

``--json`` prints one JSON object per answer (per message for ``echo``); ``--timeout`` bounds the
wait for a publisher. Exit status: 0, 1 (INVALID_ARGUMENT: an unknown type or field), 69 when no
publisher (or fewer than two messages for ``hz``) is heard in time.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException

from hopper_core.auth.receiver import signer_for
from hopper_core.cycle.machine import ErrorCode
from hopper_ros import qos
from hopper_ros.auth import sign_into, wall_now
from hopper_ros.msgconv import fill, message_class, to_data
from hopper_ros.node import Node
from hopper_tools.common import EXIT_UNAVAILABLE, Out, UnavailableError


class TopicToolNode(Node):
    """One short-lived node per invocation; the subcommand methods do the work."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("topic_tool", **kwargs)

    def wait_for_type(self, topic: str, timeout_s: float) -> str:
        """The type name of ``topic`` from the graph; UnavailableError after ``timeout_s``."""
        name = self.resolve_topic_name(topic)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for t, types in self.get_topic_names_and_types():
                if t == name and types:
                    return str(types[0])
            rclpy.spin_once(self, timeout_sec=0.1)
        raise UnavailableError(f"no publisher of {name} seen within {timeout_s:.0f} s")

    def list_topics(self, wait_s: float) -> list[tuple[str, list[str]]]:
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.1)
        return sorted(self.get_topic_names_and_types())

    def echo(self, out: Out, topic: str, count: int, timeout_s: float) -> int:
        cls = message_class(self.wait_for_type(topic, timeout_s))
        seen = 0

        def on_msg(msg: Any) -> None:
            nonlocal seen
            seen += 1
            data = to_data(msg)
            out.answer(data, yaml.safe_dump(data, sort_keys=False) + "---")

        self.create_subscription(cls, topic, on_msg, qos.reader(topic, qos.DEPTH))
        while rclpy.ok() and (count <= 0 or seen < count):
            rclpy.spin_once(self, timeout_sec=0.1)
        return int(ErrorCode.NONE)

    def hz(self, out: Out, topic: str, window_s: float, timeout_s: float) -> int:
        cls = message_class(self.wait_for_type(topic, timeout_s))
        stamps: list[float] = []
        self.create_subscription(
            cls, topic, lambda _m: stamps.append(time.monotonic()), qos.reader(topic, qos.DEPTH)
        )
        end = time.monotonic() + window_s
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.05)
        if len(stamps) < 2:
            msg = f"{topic}: {len(stamps)} message(s) in {window_s:.1f} s, no rate"
            return out.error(EXIT_UNAVAILABLE, msg, "hopper topic")
        rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
        out.answer(
            {"topic": topic, "rate_hz": rate, "messages": len(stamps), "window_s": window_s},
            f"{topic}: {rate:.2f} Hz over {len(stamps)} messages",
        )
        return int(ErrorCode.NONE)

    def pub(
        self,
        out: Out,
        topic: str,
        type_name: str,
        data: dict[str, Any],
        *,
        rate_hz: float,
        count: int,
        key_file: str = "",
    ) -> int:
        """``key_file``: sign each message of a type with an ``auth`` field (for ``topic``,
        the robot's namespace as this node's); unsigned without one, and the stack drops it."""
        cls = message_class(type_name)
        signer = None
        if key_file and "auth" in cls.get_fields_and_field_types():
            signer = signer_for(key_file, None, self.get_namespace(), wall_now(), block=16)
        # A stack topic with the stack's QoS (a latched one stays latched), any other volatile.
        publisher = self.create_publisher(cls, topic, qos.PROFILES.get(topic, qos.DEPTH))
        sent = 0
        # Give discovery a moment, so a one-shot message is not lost to a late match.
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.05)
        while rclpy.ok() and (count <= 0 or sent < count):
            msg = fill(cls(), data)
            if "header" in msg.get_fields_and_field_types():
                msg.header.stamp = self.get_clock().now().to_msg()
            if signer is not None:
                sign_into(signer, topic.lstrip("/"), msg)
            publisher.publish(msg)
            sent += 1
            if count > 0 and sent >= count:
                break
            end = time.monotonic() + 1.0 / rate_hz
            while time.monotonic() < end:
                rclpy.spin_once(self, timeout_sec=max(0.0, end - time.monotonic()))
        name = self.resolve_topic_name(topic)
        out.answer({"topic": name, "published": sent}, f"published {sent} message(s) on {name}")
        return int(ErrorCode.NONE)


def add_parser(commands: Any, parser_class: type[argparse.ArgumentParser]) -> None:
    """The ``topic`` verb and its four actions, on the ``hopper`` command's subparsers."""
    p = commands.add_parser(
        "topic",
        help="list | echo | hz | pub (hopper topic -h)",
        description="list, echo, hz and pub ROS 2 topics (a stand-in for ros2 topic)",
    )
    sub = p.add_subparsers(dest="action", required=True, parser_class=parser_class)
    a = sub.add_parser("list", help="the topics in the graph and their types")
    a.add_argument("--wait", type=float, default=1.5, help="discovery time, s")
    a = sub.add_parser("echo", help="print the messages of a topic")
    a.add_argument("topic")
    a.add_argument("--count", type=int, default=0, help="stop after N messages (0 = forever)")
    a = sub.add_parser("hz", help="the rate of a topic")
    a.add_argument("topic")
    a.add_argument("--window", type=float, default=5.0, help="measurement window, s")
    a = sub.add_parser("pub", help="publish a message built from YAML")
    a.add_argument("topic")
    a.add_argument("type", help="e.g. hopper_msgs/msg/TeleopCommand")
    a.add_argument("values", nargs="?", default="{}", help="YAML mapping of field values")
    a.add_argument("--rate", type=float, default=1.0, help="Hz")
    a.add_argument("--count", type=int, default=1, help="messages to send (0 = until Ctrl-C)")


def run(args: argparse.Namespace, out: Out, key_file: str = "") -> int:
    """``hopper topic ACTION``: rclpy is initialised by the caller; ``args.timeout`` bounds the
    wait for a publisher; ``key_file`` signs what ``pub`` sends (a type with ``auth``)."""
    node = TopicToolNode()
    try:
        if args.action == "list":
            topics = node.list_topics(args.wait)
            out.answer(
                {"topics": dict(topics)},
                "\n".join(f"{name} [{', '.join(types)}]" for name, types in topics),
            )
            return int(ErrorCode.NONE)
        if args.action == "echo":
            return node.echo(out, args.topic, args.count, args.timeout)
        if args.action == "hz":
            return node.hz(out, args.topic, args.window, args.timeout)
        data = yaml.safe_load(args.values) or {}
        if not isinstance(data, dict):
            raise ValueError(f"values must be a YAML mapping, got {args.values!r}")
        return node.pub(
            out,
            args.topic,
            args.type,
            data,
            rate_hz=args.rate,
            count=args.count,
            key_file=key_file,
        )
    except UnavailableError as e:
        return out.error(EXIT_UNAVAILABLE, str(e), "hopper topic")
    except ValueError as e:
        return out.error(ErrorCode.INVALID_ARGUMENT, str(e), "hopper topic")
    except (KeyboardInterrupt, ExternalShutdownException):
        return int(ErrorCode.NONE)  # Ctrl-C is how an endless echo or pub ends
    finally:
        node.destroy_node()
