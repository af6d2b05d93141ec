"""The node classes every node of the stack derives from: rclpy's, minus a per-wake cost.

rclpy gives each publisher two default QoS event handlers (an incompatible QoS, an
incompatible type), each a waitable that the SingleThreadedExecutor adds to its wait set, and
tests, at every wake. They only log a warning, and the same mismatch is warned of at the other
end: every subscription (ours keep rclpy's default handlers; an rclcpp or rclpy tool of a third
party has them by default too) says "offering incompatible QoS. No messages will be received
from it" when it meets such a publisher. So the stack's publishers are made without them, and
the warning is kept once per mismatch, on the side that misses the data.

Measured with the onboard nodes composed (benchmarks/bench_footprint.py): 33 of the 47
waitables were these handlers; without them a wake of the SingleThreadedExecutor cost about a
third less CPU. A publisher that wants its own event callbacks still passes them.

A service whose callback is a coroutine (``async def``) is driven by :mod:`hopper_ros.coro`:
it waits without an rclpy task that polls (the EventsExecutor of this rclpy re-posts a waiting
task at once, so it spun flat out for as long as the coroutine waited).

Use ``hopper_ros.node.Node`` and ``hopper_ros.node.LifecycleNode`` in place of rclpy's
(tests/test_packaging.py checks that no node module imports rclpy's directly).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any, ClassVar

import rclpy.lifecycle
import rclpy.node
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.lifecycle import LifecyclePublisher
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.type_support import MsgT

from hopper_msgs.msg import ErrorCode
from hopper_ros import coro, qos


def publisher_events() -> PublisherEventCallbacks:
    """Event callbacks of a stack publisher: none by default (see the module docstring)."""
    return PublisherEventCallbacks(use_default_callbacks=False)


class Node(rclpy.node.Node):
    """rclpy's Node whose publishers have no default QoS event handlers and whose coroutine
    services are driven by :mod:`hopper_ros.coro`."""

    #: True for a node whose coroutines await for long in rclpy tasks that poll (the ``mixed``
    #: executor keeps such a node on a SingleThreadedExecutor, hopper_ros.runner). None of the
    #: stack's: their services and the hop action are driven by hopper_ros.coro.
    LONG_AWAITS: ClassVar[bool] = False

    def log_at(self, level: str, text: str) -> None:
        """Log at a level named by the core (``error``, ``warning``, else info). One call site
        per severity: rclpy refuses a severity change at one call site."""
        log = self.get_logger()
        if level == "error":
            log.error(text)
        elif level == "warning":
            log.warning(text)
        else:
            log.info(text)

    def publisher(self, msg_type: type[MsgT], topic: str, **kwargs: Any) -> Publisher[MsgT]:
        """A publisher on one of the stack's topics, with that topic's QoS (hopper_ros.qos)."""
        return self.create_publisher(msg_type, topic, qos.of(topic), **kwargs)

    def subscribe(self, msg_type: Any, topic: str, callback: Any, **kwargs: Any) -> Any:
        """A subscription to one of the stack's topics, with that topic's QoS."""
        return self.create_subscription(msg_type, topic, callback, qos.of(topic), **kwargs)

    @staticmethod
    def call_answered(
        client: Any, request: Any, answer: Callable[[int, str], None], what: str
    ) -> None:
        """Call a service whose response has ``error_code`` and ``error_msg`` without waiting:
        ``answer(code, words)`` gets its answer, or TIMEOUT if nothing serves it now, or
        INTERNAL with the call's exception."""
        if not client.service_is_ready():
            answer(ErrorCode.TIMEOUT, f"{what} not served")
            return

        def done(future: Any) -> None:
            error = None if future.cancelled() else future.exception()
            if future.cancelled() or error is not None:
                answer(ErrorCode.INTERNAL, f"{what}: no answer ({error or 'cancelled'})")
            else:
                response = future.result()
                answer(int(response.error_code), str(response.error_msg))

        client.call_async(request).add_done_callback(done)

    @staticmethod
    def retime(timer: Any, period_s: float) -> None:
        """Give a timer a new period; a shorter one starts from now (an operation just began: its
        first tick one full-rate period away, not the rest of a long idle period)."""
        period_ns = int(period_s * 1e9)
        if timer.timer_period_ns != period_ns:
            faster = period_ns < timer.timer_period_ns
            timer.timer_period_ns = period_ns
            if faster:
                timer.reset()

    def create_service(  # type: ignore[override]
        self, srv_type: Any, srv_name: str, callback: Any, **kwargs: Any
    ) -> Any:
        if inspect.iscoroutinefunction(callback):
            return coro.create_service(self, srv_type, srv_name, callback, **kwargs)
        return super().create_service(srv_type, srv_name, callback, **kwargs)

    def create_publisher(  # type: ignore[override]
        self,
        msg_type: type[MsgT],
        topic: str,
        qos_profile: QoSProfile | int,
        *,
        event_callbacks: PublisherEventCallbacks | None = None,
        **kwargs: Any,
    ) -> Publisher[MsgT]:
        return super().create_publisher(
            msg_type,
            topic,
            qos_profile,
            event_callbacks=publisher_events() if event_callbacks is None else event_callbacks,
            **kwargs,
        )


class LifecycleNode(rclpy.lifecycle.LifecycleNode, Node):
    """rclpy's LifecycleNode on :class:`Node`; its lifecycle publishers likewise."""

    def create_lifecycle_publisher(  # type: ignore[override]
        self,
        msg_type: type[MsgT],
        topic: str,
        qos_profile: QoSProfile | int,
        *,
        event_callbacks: PublisherEventCallbacks | None = None,
        **kwargs: Any,
    ) -> LifecyclePublisher[MsgT]:
        # rclpy's version calls rclpy.node.Node.create_publisher by name, past the override.
        return super().create_lifecycle_publisher(
            msg_type,
            topic,
            qos_profile,
            event_callbacks=publisher_events() if event_callbacks is None else event_callbacks,
            **kwargs,
        )
