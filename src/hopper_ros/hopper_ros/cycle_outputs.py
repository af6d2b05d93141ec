"""The cycle node's publishers and what each one publishes of the supervisor.

The node says when (an effect, a timer); this says what: each output converted from the
:class:`~hopper_core.cycle.supervisor.CycleSupervisor`'s view and stamped with the node's clock.
What the driver obeys (servo/commands) goes out signed with the node's key; the diagnostics carry
the node's authentication counts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.event_handler import PublisherEventCallbacks

from hopper_core import names
from hopper_core.cycle.supervisor import Clocks, CycleSupervisor, Prediction
from hopper_core.robot.servo import ServoSetpoint
from hopper_msgs.msg import HopperState, ServoCommands, TakeoffReport
from hopper_ros.auth import NodeAuth
from hopper_ros.convert import servo_commands
from hopper_ros.convert_cycle import diagnostics, hopper_state, prediction_report
from hopper_ros.convert_nav import odometry_msg, path_msg
from hopper_ros.node import Node


class CycleOutputs:
    """``commands_matched(info)`` runs when a reader of servo/commands comes or goes."""

    def __init__(
        self,
        node: Node,
        supervisor: CycleSupervisor,
        auth: NodeAuth,
        commands_matched: Callable[[Any], None],
    ) -> None:
        self._node = node
        self._sup = supervisor
        self._auth = auth
        self._commands = node.publisher(
            ServoCommands,
            names.SERVO_COMMANDS,
            event_callbacks=PublisherEventCallbacks(
                matched=commands_matched, use_default_callbacks=False
            ),
        )
        self._state = node.publisher(HopperState, names.HOPPER_STATE)
        self._takeoff = node.publisher(TakeoffReport, names.TAKEOFF)
        self._diagnostics = node.publisher(DiagnosticArray, names.DIAGNOSTICS)
        self._odometry = node.publisher(Odometry, names.ODOM)
        self._path = node.publisher(PathMsg, names.PATH)

    def _now(self) -> Any:
        return self._node.get_clock().now().to_msg()

    def setpoints(self, setpoints: list[ServoSetpoint]) -> None:
        if setpoints:
            msg = servo_commands(setpoints, self._now())
            self._commands.publish(self._auth.sign(names.SERVO_COMMANDS, msg))

    def takeoffs(self, predictions: list[Prediction]) -> None:
        now = self._now()
        for p in predictions:
            self._takeoff.publish(prediction_report(p, now))

    def state(self, t: Clocks) -> None:
        self._state.publish(hopper_state(self._sup.state(t), self._now()))
        self._sup.state_sent(t)

    def odometry(self) -> None:
        self._odometry.publish(odometry_msg(self._sup.odometry, self._now()))

    def path(self) -> None:
        self._path.publish(path_msg(self._sup.path_poses(), self._now()))

    def diagnostics(self) -> None:
        level, message, values = self._sup.diagnostics()
        auth_level, auth_values = self._auth.diagnostic_values()
        values = [*values, *auth_values.items()]
        if auth_level != "ok" and level == "ok":
            level, message = auth_level, f"{message}; {auth_values.get('auth last refusal', '')}"
        name = f"{self._node.get_name()}: cycle"
        self._diagnostics.publish(diagnostics(name, level, message, values, self._now()))
