"""servo_driver: the CDS5500 bus as a lifecycle node (thin adapter around hopper_core).

Publishes ``servo/states`` (hopper_msgs/ServoStates) at ``poll_rate_hz`` and ``diagnostics``
at 1 Hz and at once when the level changes; obeys ``servo/commands``; services
``servo/set_torque`` and ``servo/clear_errors``. The port is opened in on_configure and
released (torque off) in on_cleanup/on_shutdown; a lost port is reopened by the core driver
with backoff while the node stays active.

Threading (STYLE 11): a hardware worker thread (:class:`hopper_core.drivers.worker.HardwareWorker`)
owns the port and the core driver from on_configure to on_cleanup/on_shutdown. It opens the
port, runs the poll loop at ``poll_rate_hz`` and the diagnostics, executes queued commands and
publishes (rclpy publishers are thread-safe). ROS callbacks only validate/convert and enqueue:
``servo/commands`` returns at once (refusals land in ``last_refusal`` and the log). The two
services are rclpy *async* callbacks in their own reentrant group: each queues its job and
awaits an rclpy future that the worker completes (which wakes the executor), or a one-shot
timer after ``service_timeout_s``; while it is suspended the executor serves every other
callback. So a SingleThreadedExecutor is enough (rclpy's MultiThreadedExecutor of this
release busy-spins a core as soon as a node has a subscription, ros2/rclpy#1452).
"""

from __future__ import annotations

import concurrent.futures
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from hopper_core import names
from hopper_core.cli.realtime import SystemClock
from hopper_core.config import param
from hopper_core.drivers.pacing import RestPacer, at_rest
from hopper_core.drivers.servo_bus import ServoBusDriver
from hopper_core.drivers.servo_config import BusSettings
from hopper_core.drivers.worker import HardwareWorker, Periodic
from hopper_core.errors import CommandError, HopperError
from hopper_core.health import Level as Health
from hopper_core.robot import ServoReading, ServoSetpoint, load_servo_table
from hopper_core.transport import SerialTransport
from hopper_msgs.msg import ErrorCode, ServoCommands, ServoState, ServoStates
from hopper_msgs.srv import ClearServoErrors, SetServoTorque
from hopper_ros import qos
from hopper_ros.auth import NODE, OPERATOR_OR_NODE
from hopper_ros.convert import servo_state, setpoint
from hopper_ros.hardware_node import HardwareNode, HardwareNodeConfig
from hopper_ros.parameters import declare_config_parameters, declared_config
from hopper_ros.runner import run

R = TypeVar("R")


@dataclass(frozen=True)
class ServoDriverNodeConfig(HardwareNodeConfig):
    """The node's own parameters; the bus's come from BusSettings (declared from its fields)."""

    servo_table: str = param("", "", "servo table YAML (servos.yaml); '' = hopper_core's")
    poll_rate_hz: float = param(
        50.0, "Hz", "fast poll (position, speed, load) and publish rate", 1.0, 500.0
    )
    rest_rate_hz: float = param(
        10.0,
        "Hz",
        "poll and publish rate while every servo is online and still and no command came for "
        "rest_after_s (the robot at rest between hops); anything moving or unknown: poll_rate_hz",
        1.0,
        500.0,
    )
    rest_after_s: float = param(
        1.0, "s", "after a command, poll at poll_rate_hz for at least this long", 0.0, 60.0
    )
    low_latency: bool = param(
        True, "", "ask the OS for low-latency mode and the FTDI latency timer at 1 ms on open"
    )
    frame_id: str = param("servo_bus", "", "header.frame_id of servo/states")
    service_timeout_s: float = param(
        1.0, "s", "longest wait of a service for the hardware thread's answer", 0.01, 30.0
    )


class ServoDriverNode(HardwareNode[ServoBusDriver, ServoDriverNodeConfig]):
    """Lifecycle node owning one CDS5500 bus (through its hardware worker thread)."""

    DEVICE = "servo bus"

    def __init__(self, **kwargs: Any) -> None:
        self.last_refusal = ""
        self._states_pub: Any = None
        self._pacer = RestPacer(1.0)  # replaced by build() from the parameters, as these are
        self._poll_task = Periodic(1.0, lambda: None)
        self._fast_period_s = self._rest_period_s = 1.0
        self._pace_clock: SystemClock = SystemClock()
        self._rest_slower = False
        super().__init__("servo_driver", ServoDriverNodeConfig, **kwargs)
        declare_config_parameters(self, BusSettings)
        self.auth.gate_parameters()  # after the last declaration

    # ----- the hardware node's parts ------------------------------------------------------------
    def build(self, clock: SystemClock) -> tuple[ServoBusDriver, HardwareWorker]:
        calibrations = list(load_servo_table(self.node_config.servo_table).servos)
        settings = declared_config(
            self, BusSettings, poll_period_s=1.0 / self.node_config.poll_rate_hz
        )

        low_latency = self.node_config.low_latency

        def factory() -> SerialTransport:
            # a new transport on the configured path each (re)connect: a replug behind the
            # same by-id symlink is a new device node
            return SerialTransport(
                settings.port,
                settings.baud,
                clock,
                echo=settings.echo,
                rts_direction=settings.rts_direction,
                low_latency=low_latency,
            )

        log = self.get_logger()
        driver = ServoBusDriver(factory, clock, clock.sleep, settings, calibrations, log=log.info)
        worker = HardwareWorker(
            f"{self.get_name()}-bus",
            clock,
            log=log.warning,
            shutting_down=lambda: not self.context.ok(),
        )
        cfg = self.node_config
        self._fast_period_s = 1.0 / cfg.poll_rate_hz
        self._rest_period_s = 1.0 / min(cfg.rest_rate_hz, cfg.poll_rate_hz)
        self._pacer = RestPacer(
            self._rest_period_s, cfg.rest_after_s, slack_s=0.5 * self._fast_period_s
        )
        self._pace_clock = clock
        self._rest_slower = cfg.rest_rate_hz < cfg.poll_rate_hz  # else: every turn polls
        # At rest the loop itself slows down (a thread woken 50 times a second to skip 40 of
        # them costs the companion computer about as much as the polls); a command brings it
        # back at once (_apply).
        self._poll_task = worker.every(self._fast_period_s, lambda: self._poll(driver))
        worker.every(
            self.node_config.diagnostics_period_s, lambda: self._publish_diagnostics(driver)
        )
        return driver, worker

    def create_interfaces(self) -> None:
        self._states_pub = self.own_publisher(ServoStates, names.SERVO_STATES)
        self.own(
            self.create_subscription(
                ServoCommands,
                names.SERVO_COMMANDS,
                self._on_commands,
                qos.of(names.SERVO_COMMANDS),
                callback_group=self._group,
            )
        )
        self.own_service(SetServoTorque, names.SERVO_SET_TORQUE, self._on_set_torque)
        self.own_service(ClearServoErrors, names.SERVO_CLEAR_ERRORS, self._on_clear_errors)

    def open_device(self, driver: ServoBusDriver) -> None:
        # A missing port is not a failure: the driver keeps retrying with backoff.
        driver.open()
        if not driver.connected:
            self.get_logger().warning(f"servo bus not connected yet: {driver.last_error}")

    def close_device(self, driver: ServoBusDriver) -> None:
        driver.close(torque_off=True)  # every servo freed, then the port released

    def on_deactivated(self, driver: ServoBusDriver, worker: HardwareWorker) -> None:
        worker.submit(lambda: self._torque_off(driver))  # queued, not waited for

    def on_released(self) -> None:
        self._states_pub = None

    def _torque_off(self, driver: ServoBusDriver) -> None:
        if driver.connected:
            try:
                driver.set_torque([], False)
            except HopperError as e:
                self.get_logger().warning(f"torque off on deactivate failed: {e}")

    # ----- worker thread ----------------------------------------------------------------------
    def _poll(self, driver: ServoBusDriver) -> None:
        if not self._active:
            return
        resting = self._rest_slower and at_rest(driver.states)
        due = self._pacer.due(self._pace_clock.monotonic(), resting)
        self._poll_task.period_s = (
            self._rest_period_s if self._pacer.resting else self._fast_period_s
        )
        if not due:
            return  # at rest: this turn of the loop is skipped
        try:
            driver.step()
        except HopperError as e:  # the driver handles bus faults; this is a last guard
            self.get_logger().error(f"poll failed: {e}")
        self._publish_states(driver.states)
        level, _ = driver.health()
        if level != self._last_level:
            self._publish_diagnostics(driver)

    def _stamp(self, t_mono: float) -> Time:
        now_ns = self.get_clock().now().nanoseconds
        if not math.isfinite(t_mono):
            return Time()
        ns = now_ns - int((self._wall.monotonic() - t_mono) * 1e9)
        return Time(sec=max(ns, 0) // 1_000_000_000, nanosec=max(ns, 0) % 1_000_000_000)

    def _publish_states(self, readings: Sequence[ServoReading]) -> None:
        pub = self._states_pub
        if pub is None:
            return
        msg = ServoStates()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.node_config.frame_id
        msg.servos = [self._state_msg(r) for r in readings]
        pub.publish(self.auth.sign(names.SERVO_STATES, msg))

    def _state_msg(self, r: ServoReading) -> ServoState:
        return servo_state(r, self._stamp(r.stamp), self._stamp(r.slow_stamp))

    # ----- ROS callbacks: convert, enqueue, never touch the port ------------------------------
    def _on_commands(self, msg: ServoCommands) -> None:
        refused = self.auth.refuse_stream(names.SERVO_COMMANDS, msg, NODE)
        if refused is not None:  # dropped: the screw and the pawl obey the cycle only
            self.last_refusal = f"refused: {refused}"
            return
        driver, worker = self._driver, self._worker
        if not self._active or driver is None or worker is None:
            self.get_logger().warning("servo/commands ignored: node not active")
            return
        batch = [setpoint(c) for c in msg.commands]
        try:
            worker.submit(lambda: self._apply(driver, batch))
        except CommandError as e:
            self.last_refusal = f"not executed: {e}"
            self.get_logger().warning(f"servo command not executed: {e}")

    def _apply(self, driver: ServoBusDriver, batch: list[ServoSetpoint]) -> None:
        now = self._pace_clock.monotonic()
        self._pacer.commanded(now)
        self._poll_task.period_s = self._fast_period_s  # polled right after this job, then fast
        self._poll_task.next_t = min(self._poll_task.next_t, now)
        try:
            driver.apply(batch)
        except CommandError as e:
            self.last_refusal = f"refused: {e}"
            self.get_logger().warning(f"servo command refused: {e}")
        except HopperError as e:
            self.last_refusal = f"not executed: {e}"
            self.get_logger().warning(f"servo command not executed: {e}")
        for readings in driver.take_command_readings():  # a wheel's step, read on both sides
            self._publish_states(readings)

    async def _on_set_torque(
        self, req: SetServoTorque.Request, res: SetServoTorque.Response
    ) -> Any:
        refused = self.auth.refuse_request(names.SERVO_SET_TORQUE, req, OPERATOR_OR_NODE)
        if refused is not None:
            res.error_code, res.error_msg = int(refused.code), str(refused)
            return res
        ids, enable = list(req.ids), bool(req.enable)
        res.error_code, res.error_msg = await self._service(lambda d: d.set_torque(ids, enable))
        return res

    async def _on_clear_errors(
        self, req: ClearServoErrors.Request, res: ClearServoErrors.Response
    ) -> Any:
        refused = self.auth.refuse_request(names.SERVO_CLEAR_ERRORS, req, OPERATOR_OR_NODE)
        if refused is not None:
            res.error_code, res.error_msg = int(refused.code), str(refused)
            return res
        ids = list(req.ids)
        res.error_code, res.error_msg = await self._service(lambda d: d.clear_errors(ids))
        return res

    async def _service(self, call: Any) -> tuple[int, str]:
        driver, worker = self._driver, self._worker
        if not self._active or driver is None or worker is None:
            return ErrorCode.HARDWARE_FAULT, "servo_driver is not active"
        try:
            await self.wait_for(
                worker.submit(lambda: call(driver)), self.node_config.service_timeout_s
            )
        except CommandError as e:
            return ErrorCode.INVALID_ARGUMENT, str(e)
        except TimeoutError as e:
            return ErrorCode.TIMEOUT, str(e)
        except HopperError as e:
            return ErrorCode.HARDWARE_FAULT, str(e)
        except concurrent.futures.CancelledError:
            return ErrorCode.HARDWARE_FAULT, "servo_driver stopped before the bus answered"
        return ErrorCode.NONE, ""

    def _publish_diagnostics(self, d: ServoBusDriver) -> None:
        pub = self._diag_pub
        if pub is None or not self._active:
            return
        level, message = d.health()
        self._last_level = level
        c = d.counters
        bus = DiagnosticStatus()
        bus.level = bytes([int(level)])
        bus.name = f"{self.get_name()}: bus"
        bus.hardware_id = d.settings.port
        bus.message = message
        values = {
            "connected": str(d.connected),
            "transactions": c.transactions,
            "timeouts": c.timeouts,
            "checksum_errors": c.checksum_errors,
            "retries": c.retries,
            "failures": c.failures,
            "refused": c.refused,
            "brownouts": c.brownouts,
            "reconnects": c.reconnects,
            "disconnects": c.disconnects,
            "commands_sent": c.commands_sent,
            "commands_refused": c.commands_refused,
            "latency_mean_ms": f"{c.latency_mean_s * 1e3:.3f}",
            "latency_max_ms": f"{c.latency_max_s * 1e3:.3f}",
            "link": d.link_info,
            "adapter_latency_floor_ms": f"{d.latency_floor_s * 1e3:.3f}",
            "adapter_latency_worst_ms": f"{d.latency_worst_s * 1e3:.3f}",
            "reply_allowance_ms": f"{d.latency_allowance_s() * 1e3:.3f}",
            "stale_replies": c.stale_replies,
            "flushes": c.flushes,
            "resyncs": c.resyncs,
            "poll_cycles": c.cycles,
            "over_budget_cycles": c.over_budget_cycles,
            "deferred_polls": c.deferred_polls,
            "poll_rate": "rest" if self._pacer.resting else "full",
            "last_refusal": self.last_refusal,
            **self.auth.diagnostic_values()[1],
        }
        bus.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [bus]
        for r in d.states:
            s = DiagnosticStatus()
            ok = r.online and not r.error
            s.level = bytes(
                [int(Health.OK if ok else Health.WARN if d.connected else Health.ERROR)]
            )
            s.name = f"{self.get_name()}: servo {r.name}"
            s.hardware_id = f"cds5500 id {r.id}"
            s.message = "ok" if ok else ("offline" if not r.online else f"alarm 0x{r.error:02X}")
            sc = d.servo_counters(r.id)
            s.values = [
                KeyValue(key=k, value=str(v))
                for k, v in {
                    "timeouts": sc.timeouts,
                    "checksum_errors": sc.checksum_errors,
                    "retries": sc.retries,
                    "brownouts": sc.brownouts,
                    "voltage_V": r.voltage,
                    "temperature_degC": r.temperature,
                }.items()
            ]
            array.status.append(s)
        pub.publish(array)


def main(args: list[str] | None = None) -> None:
    # One thread is enough: the hardware I/O runs on the node's worker thread and the services
    # await it asynchronously. The runner releases the node (torque off, port closed) however
    # it ends.
    run(ServoDriverNode, args)


if __name__ == "__main__":
    main()
