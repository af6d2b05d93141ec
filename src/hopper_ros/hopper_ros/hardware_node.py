"""The lifecycle hardware node: one device, one core driver, one worker thread that owns the port.

Both hardware nodes (``servo_driver``, ``board_link``) are this class plus what is theirs: the
driver they build, the interfaces they offer and the diagnostics they publish. The lifecycle
(STYLE 12): ``on_configure`` builds the driver and the worker and opens the port *on the worker*
(a missing port is not a failure: the driver retries with backoff); ``on_activate`` /
``on_deactivate`` gate publishing and commands; ``on_cleanup`` / ``on_shutdown`` (and
:meth:`HardwareNode.release`, which ``main()`` calls however the node ends) stop the worker,
close the device on its thread and destroy the interfaces, so a lifecycle cycle reconnects.
Nothing blocks a callback (STYLE 11): services await worker jobs with :meth:`wait_for`.

rclpy's lifecycle services (``~/change_state`` and the rest) are not served: they cannot carry a
signature, and ``change_state`` could deactivate or clean up a driver (docs/authorisation.md).
The node drives its own transitions (``autostart``); tests call ``trigger_*`` in-process. Every
hardware node has a :class:`hopper_ros.auth.NodeAuth` (:attr:`auth`): it signs its stream and
checks its services; a subclass calls ``self.auth.gate_parameters()`` after its last
declaration.
"""

from __future__ import annotations

import concurrent.futures
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.lifecycle import LifecyclePublisher, State, TransitionCallbackReturn
from rclpy.service import Service
from rclpy.subscription import Subscription

from hopper_core import names
from hopper_core.cli.realtime import SystemClock
from hopper_core.config import check, param
from hopper_core.drivers.worker import HardwareWorker
from hopper_core.errors import DeviceTimeoutError, HopperError
from hopper_ros import qos
from hopper_ros.auth import NodeAuth
from hopper_ros.coro import Signal, call_soon
from hopper_ros.node import LifecycleNode
from hopper_ros.parameters import declare_config

D = TypeVar("D")
R = TypeVar("R")


@dataclass(frozen=True)
class HardwareNodeConfig:
    """The parameters every hardware node has; a node's own config extends it."""

    autostart: bool = param(True, "", "configure and activate at start")
    diagnostics_period_s: float = param(1.0, "s", "diagnostics publication period", 0.1, 60.0)

    def __post_init__(self) -> None:
        check(self)


K = TypeVar("K", bound=HardwareNodeConfig)


class HardwareNode(LifecycleNode, Generic[D, K]):
    """A lifecycle node that owns one device through a core driver on a worker thread.

    Subclasses implement :meth:`build` (driver and worker from the parameters; raise a
    HopperError to refuse the configuration), :meth:`create_interfaces` (publishers,
    subscriptions and services, made with :meth:`own` so they are destroyed on cleanup) and
    :meth:`close_device`; optionally :meth:`open_device` and :meth:`on_deactivated`.
    """

    #: Short name of the device in log lines ("servo bus", "board link").
    DEVICE = "device"

    def __init__(self, name: str, config: type[K], **kwargs: Any) -> None:
        kwargs.setdefault("enable_communication_interface", False)
        super().__init__(name, **kwargs)
        #: The node's own parameters (read-only while it runs), declared from ``config``.
        self.node_config: K = declare_config(self, config)
        self.auth = NodeAuth(self, signs=True)
        self._group = MutuallyExclusiveCallbackGroup()
        self._service_group = ReentrantCallbackGroup()  # services wait; nothing else does
        self._wall = SystemClock()
        self._driver: D | None = None
        self._worker: HardwareWorker | None = None
        self._active = False
        self._last_level: int | None = None
        self._diag_pub: Any = None
        self._owned: list[Any] = []
        if self.node_config.autostart:
            self._autostart = self.create_timer(0.0, self._on_autostart, callback_group=self._group)

    # ----- to implement -----------------------------------------------------------------------
    def build(self, clock: SystemClock) -> tuple[D, HardwareWorker]:  # pragma: no cover
        raise NotImplementedError

    def create_interfaces(self) -> None:  # pragma: no cover
        raise NotImplementedError

    def open_device(self, driver: D) -> None:
        """On the worker thread, after configure."""
        driver.open()  # type: ignore[attr-defined]

    def close_device(self, driver: D) -> None:  # pragma: no cover
        """On the worker thread (or here, if it is gone), before the port is released."""
        raise NotImplementedError

    def on_deactivated(self, driver: D, worker: HardwareWorker) -> None:
        """Called on deactivate with the worker still running (queue, do not wait)."""

    def on_released(self) -> None:
        """Called once the worker is stopped, before the interfaces go."""

    # ----- helpers for subclasses -------------------------------------------------------------
    def own(self, entity: Any) -> Any:
        """Keep a publisher/subscription/service to destroy on cleanup; returns it."""
        self._owned.append(entity)
        return entity

    def own_publisher(self, msg_type: Any, topic: str) -> Any:
        """A lifecycle publisher of ``topic`` (a hopper_core.names topic, its QoS from
        hopper_ros.qos), destroyed on cleanup."""
        return self.own(self.create_lifecycle_publisher(msg_type, topic, qos.of(topic)))

    def own_service(self, srv_type: Any, name: str, callback: Any) -> Any:
        """A service in the reentrant group (services wait for the hardware thread), destroyed
        on cleanup."""
        return self.own(
            self.create_service(srv_type, name, callback, callback_group=self._service_group)
        )

    @property
    def driver(self) -> D | None:
        return self._driver

    @property
    def worker(self) -> HardwareWorker | None:
        return self._worker

    @property
    def active(self) -> bool:
        return self._active

    async def wait_for(self, job: concurrent.futures.Future[R], timeout_s: float) -> R:
        """Await a worker job without blocking the executor; DeviceTimeoutError after timeout_s."""
        wake: Signal[None] = Signal()

        def release(_: object = None) -> None:
            if not wake.done():
                wake.set_result(None)

        # The job ends on the worker thread; the signal is set on the executor's.
        job.add_done_callback(lambda _job: call_soon(self, release))
        timer = self.create_timer(max(timeout_s, 1e-3), release, callback_group=self._group)
        try:
            await wake
        finally:
            timer.cancel()
            self.destroy_timer(timer)
        if not job.done():
            job.cancel()
            raise DeviceTimeoutError(f"no answer from the {self.DEVICE} within {timeout_s:.2f} s")
        return job.result()

    # ----- lifecycle ------------------------------------------------------------------------
    def _on_autostart(self) -> None:
        self._autostart.cancel()
        self.destroy_timer(self._autostart)
        if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            self.trigger_activate()

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        try:
            driver, worker = self.build(self._wall)
        except HopperError as e:
            self.get_logger().error(f"configuration refused: {e}")
            return TransitionCallbackReturn.FAILURE
        self._diag_pub = self.own_publisher(DiagnosticArray, names.DIAGNOSTICS)
        self._driver, self._worker = driver, worker
        self.create_interfaces()
        self._last_level = None
        worker.start()
        worker.submit(lambda: self.open_device(driver))
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self._active = True
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self._active = False
        driver, worker = self._driver, self._worker
        if driver is not None and worker is not None and worker.alive:
            self.on_deactivated(driver, worker)
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def release(self) -> None:
        """Stop the worker (the device closed on its thread, then joined); idempotent."""
        self._active = False
        driver, worker = self._driver, self._worker
        if worker is not None:
            final = (lambda: self.close_device(driver)) if driver is not None else None
            if not worker.stop(final=final):
                self.get_logger().error(f"{self.DEVICE} thread did not stop in time")
        elif driver is not None:
            self.close_device(driver)
        self._driver = self._worker = None
        self.on_released()
        for e in self._owned:
            if isinstance(e, LifecyclePublisher):
                self.destroy_lifecycle_publisher(e)
            elif isinstance(e, Subscription):
                self.destroy_subscription(e)
            elif isinstance(e, Service):
                self.destroy_service(e)
        self._owned = []
        self._diag_pub = None
        self.auth.guard.flush()
