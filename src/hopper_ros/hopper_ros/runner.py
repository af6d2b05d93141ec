"""How every node's ``main()`` spins: until done or shut down, with shutdown races made clean.

A SIGINT makes rclpy shut its context down from the signal handler, and an executor that is
between ``ok()`` and building its wait set (or taking a message) then raises ``RCLError`` or
``RuntimeError`` instead of returning. That is a clean stop, not a crash: this is the one place
that tells the two apart, so a node stopped by the launcher exits 0 and a real error still
surfaces.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from hopper_ros.stacks import dump_stacks_on_signal

try:  # the pybind module's error type; fall back to RuntimeError, its base
    from rclpy._rclpy_pybind11 import RCLError
except ImportError:  # pragma: no cover
    RCLError = RuntimeError


#: Executors a node (or a composed stack) can spin on: ``single`` is rclpy's
#: SingleThreadedExecutor (Python; it rebuilds its wait set on every wake), ``events`` is
#: rclpy.experimental.EventsExecutor (C++; callbacks from events, no wait set).
#: benchmarks/bench_footprint.py and bench_teleop_latency.py compare them.
#: ``threads`` gives each node a SingleThreadedExecutor of its own on a thread of its own (for a
#: composed stack: each wait set holds one node's entities and wakes for that node's events
#: only, instead of every node's entities on every node's wake).
#: ``mixed`` spins each node on the EventsExecutor, except a node whose coroutines await for
#: long in rclpy tasks that poll (:attr:`hopper_ros.node.Node.LONG_AWAITS`; none of the stack's
#: since hopper_ros.coro drives them), which keeps a SingleThreadedExecutor; composed, the two
#: executors spin on two threads.
EXECUTORS = ("single", "events", "threads", "mixed")
#: The executor every node spins on unless ``HOPPER_EXECUTOR`` (or the launcher's --executor)
#: says otherwise: ``events``, as processes and composed. In this rclpy release the
#: EventsExecutor spins flat out while an rclpy task awaits a future (the cycle was at 95 % of
#: a core through a hop action; the same family as ros2/rclpy#1405); the stack's coroutines
#: are driven by hopper_ros.coro and poll nothing, so it is safe here, and it costs less than
#: half the CPU of ``single``. Figures: benchmarks/bench_footprint.py, docs/supervision.md.
DEFAULT_EXECUTOR = "events"
#: The default of a composed stack (the launcher's --compose).
COMPOSED_DEFAULT_EXECUTOR = "events"
EXECUTOR_ENV = "HOPPER_EXECUTOR"


def executor_for(name: str, node: Node) -> str:
    """The executor ``name`` means for one node: ``mixed`` resolved by the node's class."""
    if name != "mixed":
        return name
    return "single" if getattr(node, "LONG_AWAITS", False) else "events"


def executor_name(composed: bool = False) -> str:
    """The executor asked for in the environment (``HOPPER_EXECUTOR``), else the default (of a
    composed stack if ``composed``)."""
    default = COMPOSED_DEFAULT_EXECUTOR if composed else DEFAULT_EXECUTOR
    return os.environ.get(EXECUTOR_ENV, "") or default


class ExecutorThreads:
    """Executors each spun on a thread of its own, the nodes shared out by ``group(node)``
    (a key and the executor's name): ``threads`` (one SingleThreadedExecutor per node) and a
    composed ``mixed`` (a SingleThreadedExecutor and an EventsExecutor).

    Used as an executor is by the runners: ``add_node``, ``spin_once`` (on the caller's thread
    it only starts the threads once and then waits ``timeout_sec``: the nodes' callbacks run on
    their threads) and ``shutdown``. An error out of rclpy on an executor's thread is handled as
    :func:`spin_node` does: logged and spun on, raised to the caller's ``spin_once`` after ten
    in a row.
    """

    def __init__(
        self, group: Callable[[Node], tuple[str, str]], context: Context | None = None
    ) -> None:
        self._group = group
        self._context = context
        self._executors: dict[str, tuple[Node, Any]] = {}  # key -> (first node, executor)
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._error: BaseException | None = None

    def add_node(self, node: Node) -> None:
        key, name = self._group(node)
        if key not in self._executors:
            self._executors[key] = (node, make_executor(name, self._context or node.context))
        self._executors[key][1].add_node(node)

    def _spin(self, node: Node, executor: Any) -> None:
        consecutive = 0
        while not self._stop.is_set() and node.context.ok():
            try:
                spin_for(executor, 0.1)
                consecutive = 0
            except ExternalShutdownException:
                return
            except (RCLError, RuntimeError) as e:
                if not node.context.ok() or self._stop.is_set():
                    return  # a shutdown race: clean
                consecutive += 1
                if consecutive >= 10:
                    self._error = e
                    return
                node.get_logger().error(f"executor error, still spinning: {type(e).__name__}: {e}")

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if not self._threads:
            for key, (node, executor) in self._executors.items():
                thread = threading.Thread(
                    target=self._spin, args=(node, executor), name=key, daemon=True
                )
                thread.start()
                self._threads.append(thread)
        self._stop.wait(0.1 if timeout_sec is None else timeout_sec)
        if self._error is not None:
            raise self._error

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        for _node, executor in self._executors.values():
            executor.shutdown(timeout_sec=timeout_sec)
        return all(not t.is_alive() for t in self._threads)


def _by_kind(node: Node) -> tuple[str, str]:
    kind = executor_for("mixed", node)
    return kind, kind


def make_executor(name: str, context: Context | None = None) -> Any:
    """An executor by name (see :data:`EXECUTORS`); ValueError names the known ones."""
    if name == "threads":
        return ExecutorThreads(lambda node: (node.get_name(), "single"), context=context)
    if name == "mixed":
        return ExecutorThreads(_by_kind, context=context)
    if name == "events":
        from rclpy.experimental import EventsExecutor  # noqa: PLC0415 - loaded when chosen

        return EventsExecutor(context=context)
    if name != "single":
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {name!r}")
    return SingleThreadedExecutor(context=context)


def spin_for(executor: Any, timeout_sec: float) -> None:
    """One turn of a runner's loop. A Python executor (and :class:`ExecutorThreads`): rclpy's
    ``spin_once``, one callback or the timeout. The EventsExecutor: every callback due within
    ``timeout_sec``, without the return to Python after each that its ``spin_once`` makes."""
    if isinstance(executor, (SingleThreadedExecutor, ExecutorThreads)):
        executor.spin_once(timeout_sec=timeout_sec)
    else:
        executor.spin_until_future_complete(Future(), timeout_sec=timeout_sec)


def spin_node(node: Node, done: Callable[[], bool] | None = None) -> None:
    """Spin ``node`` on the chosen executor (:func:`executor_name`) until ``done()`` or shutdown.

    An error out of rclpy's own machinery while the context is still valid (seen: a message
    take failing inside pybind under load) is logged and spinning goes on; ten in a row mean
    something is really broken, and the error is raised.
    """
    if not node.context.ok():
        return  # a signal came between the node's construction and this call: a clean stop
    try:
        executor = make_executor(executor_for(executor_name(), node), node.context)
        executor.add_node(node)
    except (RCLError, RuntimeError):
        if not node.context.ok():
            return  # the same, a moment later (inside the executor's constructor): clean
        raise
    consecutive = 0
    try:
        while node.context.ok() and not (done is not None and done()):
            try:
                spin_for(executor, 0.1)
                consecutive = 0
            except (RCLError, RuntimeError) as e:
                if not node.context.ok():
                    break  # a shutdown race: clean
                consecutive += 1
                if consecutive >= 10:
                    raise
                node.get_logger().error(f"executor error, still spinning: {type(e).__name__}: {e}")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=0.5)


def run(
    node_factory: Callable[[], Node], args: list[str] | None = None, summary: bool = False
) -> Node:
    """The whole ``main()``: init, build, spin, optional summary line, destroy, shut down.

    A signal while the node is being built (rclpy's handler shuts the context down, and the
    next entity the constructor creates fails) exits with status 1 and one line, not a
    traceback: the node was stopped before it ever ran.
    """
    dump_stacks_on_signal()
    rclpy.init(args=args)
    try:
        node = node_factory()
    except (Exception, KeyboardInterrupt) as e:
        if rclpy.ok():
            raise
        print(f"stopped while starting: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
        raise SystemExit(1) from None
    try:
        # Nodes that end by themselves (the simulator's duration, a mission) set ``finished``.
        spin_node(node, lambda: bool(getattr(node, "finished", False)))
    finally:
        if summary and hasattr(node, "summary"):
            print(f"[{node.get_name()}] {node.summary()}", flush=True)
        release = getattr(node, "release", None)
        if callable(release):  # hardware nodes: torque off and port closed, whatever the state
            release()
        node.destroy_node()
        rclpy.try_shutdown()
    return node
