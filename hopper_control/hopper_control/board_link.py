"""board_link: the MultiFLEX2-AVR over hopper-link as a lifecycle node (thin adapter).

Publishes ``board/state`` (hopper_msgs/BoardState) at ``publish_rate_hz`` and, as the frame
that shows it is served, whenever the digital inputs or outputs or the link's state change (a pawl switch or a
nut end stop goes out at once, not at the next period, so the period can be slow: the analog
channels it carries change slowly); ``diagnostics`` at 1 Hz and at once when the level changes.
Service ``board/set_outputs`` sets digital outputs and answers with the outputs the board
acknowledged. Service ``board/hibernate`` (hopper_msgs/Hibernate) asks the board to hibernate:
it answers once the board acknowledged (the cut follows ``shutdown_s`` later; the link then
reads HIBERNATING, an expected silence: diagnostics OK, board/state link_up false), or with
WRONG_PHASE while the spring is held charged. The port is opened in on_configure and
closed in on_cleanup/on_shutdown; the core driver reconnects with backoff while active.

Threading (STYLE 11): a hardware worker thread (:class:`hopper_core.drivers.worker.HardwareWorker`)
owns the port and the core driver from on_configure to on_cleanup/on_shutdown: it services the
link when the board's bytes arrive and when a heartbeat, hello or retransmission is due (it
waits on the port's descriptor, not a fast poll; ``step_rate_hz`` polls a port without one),
publishes ``board/state`` and ``diagnostics`` and executes queued
requests. ``board/set_outputs`` and ``board/hibernate`` are rclpy *async* callbacks in its own reentrant group: it
queues the command and awaits a signal (hopper_ros.coro) set when the board's ACK arrives or
the retry budget runs out (bounded by a one-shot timer at (retries + 1.5) x ack_timeout_s +
0.1 s); while it is suspended the executor serves every other callback.
"""

from __future__ import annotations

import concurrent.futures
from dataclasses import dataclass
from typing import Any, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from hopper_core import names
from hopper_core.cli.realtime import SystemClock
from hopper_core.config import param
from hopper_core.drivers.board_link import (
    BoardLinkDriver,
    LinkSettings,
    LinkState,
    hibernate_answer,
)
from hopper_core.drivers.worker import HardwareWorker
from hopper_core.errors import CommandError, HopperError
from hopper_core.robot import BoardReading, WakeSettings
from hopper_core.transport import SerialTransport
from hopper_msgs.msg import BoardState, ErrorCode
from hopper_msgs.srv import Hibernate, SetBoardOutputs
from hopper_ros.auth import OPERATOR_OR_NODE
from hopper_ros.convert import board_state, wake_settings
from hopper_ros.hardware_node import HardwareNode, HardwareNodeConfig
from hopper_ros.parameters import declare_config_parameters, declared_config
from hopper_ros.runner import run

R = TypeVar("R")


@dataclass(frozen=True)
class BoardLinkNodeConfig(HardwareNodeConfig):
    """The node's own parameters; the link's come from LinkSettings (declared from its fields)."""

    step_rate_hz: float = param(
        100.0,
        "Hz",
        "link service rate on a port without a descriptor to wait on; a POSIX port is served "
        "when the board's bytes arrive and when a heartbeat, hello or retransmission is due",
        10.0,
        1000.0,
    )
    publish_rate_hz: float = param(
        10.0,
        "Hz",
        "board/state rate; a change of the digital inputs, outputs or link state is published "
        "at the link step after it as well",
        0.1,
        200.0,
    )
    frame_id: str = param("board", "", "header.frame_id of board/state")


def _switches(r: BoardReading) -> tuple[int, int, bool]:
    """What board/state must carry at once when it changes."""
    return r.digital_inputs, r.digital_outputs, r.link_up


class BoardLinkNode(HardwareNode[BoardLinkDriver, BoardLinkNodeConfig]):
    """Lifecycle node owning the hopper-link connection to the board (through its worker)."""

    DEVICE = "board link"

    def __init__(self, **kwargs: Any) -> None:
        # seq of a SET_OUTPUTS -> the future its service call waits on (worker thread only)
        self._awaiting_ack: dict[int, concurrent.futures.Future[int]] = {}
        # seq of a HIBERNATE -> the future its service call waits on (worker thread only)
        self._awaiting_hibernate: dict[int, concurrent.futures.Future[None]] = {}
        # (digital inputs, digital outputs, link up) last published (worker thread only)
        self._published: tuple[int, int, bool] | None = None
        self._state_pub: Any = None
        super().__init__("board_link", BoardLinkNodeConfig, **kwargs)
        declare_config_parameters(self, LinkSettings)
        self.auth.gate_parameters()  # after the last declaration

    # ----- the hardware node's parts ------------------------------------------------------------
    def build(self, clock: SystemClock) -> tuple[BoardLinkDriver, HardwareWorker]:
        settings = declared_config(self, LinkSettings)

        def factory() -> SerialTransport:
            return SerialTransport(settings.port, settings.baud, clock)

        log = self.get_logger()
        driver = BoardLinkDriver(factory, clock, clock.sleep, settings, log=log.info)
        worker = HardwareWorker(
            f"{self.get_name()}-link",
            clock,
            log=log.warning,
            shutting_down=lambda: not self.context.ok(),
        )
        # The link is served when the board's bytes arrive and when one of its timers is due;
        # polled at step_rate_hz only on a port without a descriptor to wait on.
        worker.when_readable(
            driver.fileno,
            lambda: self._step(driver),
            1.0 / self.node_config.step_rate_hz,
            due=driver.next_due,
        )
        worker.every(1.0 / self.node_config.publish_rate_hz, lambda: self._publish_state(driver))
        worker.every(
            self.node_config.diagnostics_period_s, lambda: self._publish_diagnostics(driver)
        )
        self._awaiting_ack = {}
        self._awaiting_hibernate = {}
        return driver, worker

    def create_interfaces(self) -> None:
        self._state_pub = self.own_publisher(BoardState, names.BOARD_STATE)
        self.own_service(SetBoardOutputs, names.BOARD_SET_OUTPUTS, self._on_set_outputs)
        self.own_service(Hibernate, names.BOARD_HIBERNATE, self._on_hibernate)

    def close_device(self, driver: BoardLinkDriver) -> None:
        driver.close()

    def on_released(self) -> None:
        for fut in [*self._awaiting_ack.values(), *self._awaiting_hibernate.values()]:
            fut.cancel()
        self._awaiting_ack = {}
        self._awaiting_hibernate = {}
        self._state_pub = None
        self._published = None

    # ----- worker thread ----------------------------------------------------------------------
    def _health(self, d: BoardLinkDriver) -> tuple[int, str]:
        if d.state is LinkState.DISCONNECTED:
            return 2, f"board port disconnected: {d.last_error or 'not open'}"
        if d.state is LinkState.HANDSHAKE:
            return 2, "board not answering (handshake)"
        if d.state is LinkState.HIBERNATING:
            return 0, "board hibernating: companion and servos cut, its silence expected"
        if d.cut_due is not None:
            return 0, f"link up ({d.reading().firmware_version}); hibernation acknowledged"
        return 0, f"link up ({d.reading().firmware_version})"

    def _step(self, driver: BoardLinkDriver) -> None:
        try:
            driver.step()
        except HopperError as e:
            self.get_logger().error(f"link step failed: {e}")
        for seq, fut in list(self._awaiting_ack.items()):
            done, outputs, error = driver.outputs_outcome(seq)
            if not done:
                continue
            del self._awaiting_ack[seq]
            if error is not None:
                fut.set_exception(error)
            else:
                fut.set_result(int(outputs or 0))
        for seq, hib in list(self._awaiting_hibernate.items()):
            done, failure = driver.hibernate_outcome(seq)
            if not done:
                continue
            del self._awaiting_hibernate[seq]
            if failure is not None:
                hib.set_exception(failure)
            else:
                hib.set_result(None)
        if self._active and self._health(driver)[0] != self._last_level:
            self._publish_diagnostics(driver)
        if self._published != _switches(driver.reading()):
            self._publish_state(driver)

    def _submit_outputs(
        self, driver: BoardLinkDriver, mask: int, values: int
    ) -> concurrent.futures.Future[int]:
        fut: concurrent.futures.Future[int] = concurrent.futures.Future()
        self._awaiting_ack[driver.submit_outputs(mask, values)] = fut
        return fut

    def _submit_hibernate(
        self, driver: BoardLinkDriver, settings: WakeSettings
    ) -> concurrent.futures.Future[None]:
        fut: concurrent.futures.Future[None] = concurrent.futures.Future()
        self._awaiting_hibernate[driver.submit_hibernate(settings)] = fut
        return fut

    def _publish_state(self, driver: BoardLinkDriver) -> None:
        pub = self._state_pub
        if pub is None or not self._active:
            return
        r = driver.reading()
        self._published = _switches(r)
        c = driver.counters
        msg = board_state(r, self.get_clock().now().to_msg(), self.node_config.frame_id)
        msg.frames_received = c.frames_received & 0xFFFFFFFF
        msg.frames_sent = c.frames_sent & 0xFFFFFFFF
        msg.crc_errors = c.crc_errors & 0xFFFFFFFF
        msg.timeouts = c.timeouts & 0xFFFFFFFF
        msg.retries = c.retries & 0xFFFFFFFF
        msg.reconnects = c.reconnects & 0xFFFFFFFF
        pub.publish(self.auth.sign(names.BOARD_STATE, msg))

    # ----- ROS callback: enqueue and wait (bounded) in its own group -------------------------
    async def _on_set_outputs(
        self, req: SetBoardOutputs.Request, res: SetBoardOutputs.Response
    ) -> Any:
        refused = self.auth.refuse_request(names.BOARD_SET_OUTPUTS, req, OPERATOR_OR_NODE)
        if refused is not None:  # nothing queued on the worker
            res.error_code, res.error_msg = int(refused.code), str(refused)
            return res
        driver, worker = self._driver, self._worker
        if not self._active or driver is None or worker is None:
            res.error_code, res.error_msg = ErrorCode.HARDWARE_FAULT, "board_link is not active"
            return res
        mask, values = int(req.mask), int(req.values)
        limit = (driver.settings.retries + 1.5) * driver.settings.ack_timeout_s + 0.1
        deadline = self._wall.monotonic() + limit
        try:
            ack = await self.wait_for(
                worker.submit(lambda: self._submit_outputs(driver, mask, values)), limit
            )
            res.digital_outputs = await self.wait_for(ack, deadline - self._wall.monotonic())
            res.error_code = ErrorCode.NONE
        except CommandError as e:
            res.error_code, res.error_msg = ErrorCode.INVALID_ARGUMENT, str(e)
        except TimeoutError as e:
            res.error_code, res.error_msg = ErrorCode.TIMEOUT, str(e)
        except HopperError as e:
            res.error_code, res.error_msg = ErrorCode.HARDWARE_FAULT, str(e)
        except concurrent.futures.CancelledError:
            res.error_code, res.error_msg = ErrorCode.HARDWARE_FAULT, "board_link stopped"
        if res.error_code != ErrorCode.NONE:
            self.get_logger().warning(f"set_outputs failed: {res.error_msg}")
            res.digital_outputs = driver.reading().digital_outputs
        return res

    async def _on_hibernate(self, req: Hibernate.Request, res: Hibernate.Response) -> Any:
        refused = self.auth.refuse_request(names.BOARD_HIBERNATE, req, OPERATOR_OR_NODE)
        if refused is not None:
            res.error_code, res.error_msg = int(refused.code), str(refused)
            return res
        driver, worker = self._driver, self._worker
        if not self._active or driver is None or worker is None:
            res.error_code, res.error_msg = ErrorCode.HARDWARE_FAULT, "board_link is not active"
            return res
        limit = (driver.settings.retries + 1.5) * driver.settings.ack_timeout_s + 0.1
        deadline = self._wall.monotonic() + limit
        failure: HopperError | None = None
        try:
            settings = wake_settings(req)
            ack = await self.wait_for(
                worker.submit(lambda: self._submit_hibernate(driver, settings)), limit
            )
            await self.wait_for(ack, deadline - self._wall.monotonic())
        except HopperError as e:
            failure = e
        except concurrent.futures.CancelledError:
            failure = HopperError("board_link stopped")
        res.error_code, res.error_msg = hibernate_answer(failure)
        if failure is not None:
            self.get_logger().warning(f"hibernate refused: {res.error_msg}")
        return res

    def _publish_diagnostics(self, driver: BoardLinkDriver) -> None:
        pub = self._diag_pub
        if pub is None or not self._active:
            return
        level, message = self._health(driver)
        self._last_level = level
        c = driver.counters
        r = driver.reading()
        st = DiagnosticStatus()
        st.level = bytes([level])
        st.name = f"{self.get_name()}: link"
        st.hardware_id = driver.settings.port
        st.message = message
        st.values = [
            KeyValue(key=k, value=str(v))
            for k, v in {
                "state": driver.state.value,
                "firmware": r.firmware_version,
                "protocol_version": r.protocol_version,
                "frames_received": c.frames_received,
                "frames_sent": c.frames_sent,
                "crc_errors": c.crc_errors,
                "timeouts": c.timeouts,
                "retries": c.retries,
                "reconnects": c.reconnects,
                "disconnects": c.disconnects,
                "lost_frames": c.lost_frames,
                "nacks": c.nacks,
                "hibernation_acknowledged": driver.cut_due is not None,
                "round_trip_ms": f"{r.round_trip_time * 1e3:.3f}",
                **self.auth.diagnostic_values()[1],
            }.items()
        ]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [st]
        pub.publish(array)


def main(args: list[str] | None = None) -> None:
    # One thread is enough: the link I/O runs on the node's worker thread and the outputs
    # service awaits the ACK asynchronously.
    run(BoardLinkNode, args)


if __name__ == "__main__":
    main()
