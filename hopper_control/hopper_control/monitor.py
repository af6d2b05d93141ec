"""Monitor node: watches the hardware-facing streams and reports their health as diagnostics.

It is the smallest useful onboard node: an operator sees at once whether the servo bus and the
board (or the simulator standing in for them) are alive, at what rate, and since when silent.

Staleness is judged on a steady clock, and the diagnostics run on it too, in every profile: on
``use_sim_time`` the node clock is the simulator's ``/clock``, which stops when the simulator
dies and would freeze the very report that should say so. Every message is checked for
plausibility (:mod:`hopper_core.robot.plausibility`); an implausible one does not keep its
stream alive, is counted, and ``error_after_samples`` of them in a row is an ERROR.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from hopper_core import names
from hopper_core.config import check, param
from hopper_core.errors import HopperError
from hopper_core.health import HealthReport, StreamHealth
from hopper_core.robot import load_servo_table
from hopper_core.robot.plausibility import Verdict, check_board, check_servo_readings
from hopper_msgs.msg import BoardState, ServoStates
from hopper_ros import qos
from hopper_ros.auth import NODE, NodeAuth
from hopper_ros.convert import board_reading, servo_reading
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run


@dataclass(frozen=True)
class MonitorConfig:
    """The monitor's parameters."""

    servo_rate_hz: float = param(
        10.0,
        "Hz",
        "least rate servo/states keeps (the servo driver's rest rate); WARN below half of it",
        0.1,
        1000.0,
    )
    board_rate_hz: float = param(
        10.0,
        "Hz",
        "least rate board/state keeps (the board link's publish rate); WARN below half of it",
        0.1,
        1000.0,
    )
    stale_after_s: float = param(
        0.5,
        "s",
        "a stream is STALE after this long without a plausible message (steady clock)",
        0.01,
        60.0,
    )
    diagnostics_period_s: float = param(
        1.0, "s", "period of the diagnostics (steady clock)", 0.05, 60.0
    )
    error_after_samples: int = param(
        10, "", "implausible messages in a row that make a stream ERROR", 1, 100000
    )
    servo_table: str = param("", "", "servo table YAML; empty = hopper_core's")

    def __post_init__(self) -> None:
        check(self)


class MonitorNode(Node):
    """Subscribes to ``servo/states`` and ``board/state``; publishes ``diagnostics``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("monitor", **kwargs)
        c = declare_config(self, MonitorConfig)
        self._table = load_servo_table(c.servo_table)
        self._streams = {
            names.SERVO_STATES: StreamHealth(
                c.servo_rate_hz, c.stale_after_s, error_after=c.error_after_samples
            ),
            names.BOARD_STATE: StreamHealth(
                c.board_rate_hz, c.stale_after_s, error_after=c.error_after_samples
            ),
        }
        period = c.diagnostics_period_s
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Before the subscriptions (a verifier accepts what was signed since it started, after a
        # restart): a stranger's stream is dropped before it counts, neither health nor rate his.
        self._auth = NodeAuth(self)
        self.create_subscription(
            ServoStates, names.SERVO_STATES, self._on_servo_states, qos.of(names.SERVO_STATES)
        )
        self.create_subscription(
            BoardState, names.BOARD_STATE, self._on_board_state, qos.of(names.BOARD_STATE)
        )
        self._diagnostics = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS, qos.of(names.DIAGNOSTICS)
        )
        self.create_timer(period, self._publish_diagnostics, clock=self._steady)
        self._auth.gate_parameters()  # after the last declaration

    def _now_s(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _record(self, topic: str, verdict: Verdict) -> None:
        health = self._streams[topic]
        if verdict.ok:
            health.arrived(self._now_s())
        else:
            health.rejected(self._now_s(), verdict.reason)

    def _on_servo_states(self, msg: ServoStates) -> None:
        if self._auth.refuse_stream(names.SERVO_STATES, msg, NODE) is not None:
            return
        try:
            verdict = check_servo_readings(self._table, [servo_reading(s) for s in msg.servos])
        except (HopperError, ValueError, OverflowError) as e:
            verdict = Verdict(False, f"unreadable message: {e}")
        self._record(names.SERVO_STATES, verdict)

    def _on_board_state(self, msg: BoardState) -> None:
        if self._auth.refuse_stream(names.BOARD_STATE, msg, NODE) is not None:
            return
        try:
            verdict = check_board(board_reading(msg))
        except (HopperError, ValueError, OverflowError) as e:
            verdict = Verdict(False, f"unreadable message: {e}")
        self._record(names.BOARD_STATE, verdict)

    def reports(self) -> dict[str, HealthReport]:
        """Health of every watched stream now (steady clock)."""
        now = self._now_s()
        return {topic: health.report(now) for topic, health in self._streams.items()}

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for topic, report in self.reports().items():
            status = DiagnosticStatus()
            status.level = bytes([int(report.level)])
            status.name = f"{self.get_name()}: {topic}"
            status.hardware_id = topic
            status.message = report.message
            status.values = [
                KeyValue(key="count", value=str(report.count)),
                KeyValue(key="rate_hz", value=f"{report.rate_hz:.2f}"),
                KeyValue(key="age_s", value=f"{report.age_s:.3f}"),
                KeyValue(key="dropped", value=str(report.dropped)),
                KeyValue(key="last_drop_reason", value=report.last_reason),
                *(KeyValue(key=k, value=v) for k, v in self._auth.diagnostic_values()[1].items()),
            ]
            array.status.append(status)
        self._diagnostics.publish(array)

    def summary(self) -> str:
        """One line per stream, printed when the node stops."""
        return "; ".join(
            f"{topic}: {r.count} msgs, {r.dropped} dropped, {r.rate_hz:.1f} Hz, {r.level.name}"
            for topic, r in self.reports().items()
        )


def main(args: list[str] | None = None) -> None:
    run(MonitorNode, args, summary=True)
