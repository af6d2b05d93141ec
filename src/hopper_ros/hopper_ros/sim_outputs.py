"""The simulation node's publishers, and what each one publishes of a frame or a jump.

The node says when (a tick, a stamp on the pace topic); this says what, in the hardware's order:
per frame the inputs first (``servo/states``, ``board/state`` when due, the ground truth), then
``/clock``, so a node whose clock reaches a frame has its inputs. What the drivers would sign
goes out signed with the node's key; the held frame sent again while sim time stands still is
signed anew (a resend of the same message would be a replay).
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from hopper_core import names
from hopper_core.cycle.odometry import Pose2D
from hopper_core.world.hopper import JumpRecord
from hopper_core.world.pacing import Frame
from hopper_core.world.reporting import WorldStatus
from hopper_msgs.msg import BoardState, ServoStates, TakeoffReport
from hopper_ros import qos
from hopper_ros.auth import NodeAuth
from hopper_ros.convert import board_state, servo_state, takeoff_report, time_msg
from hopper_ros.convert_nav import ground_truth_msg
from hopper_ros.node import Node


def jump_line(jump: JumpRecord) -> str:
    """The log line of a jump the world played."""
    r = jump.result
    return (
        f"jump {jump.number}: charge {jump.charge:.2f}, {r.takeoff_speed_mps:.2f} m/s at "
        f"{math.degrees(r.takeoff_angle_rad):.1f} deg, lands {r.landing_x_m:.2f} m ahead "
        f"{'upright' if r.landed_upright else 'on its side'}"
    )


class SimOutputs:
    """The stand-in drivers' streams, /clock, the takeoff reports and the world's diagnostics."""

    def __init__(self, node: Node, auth: NodeAuth) -> None:
        self._node = node
        self._auth = auth
        # Reliable (qos.of): matches both rclpy's best-effort time source and reliable tools.
        self._clock = self._publisher(Clock, names.CLOCK)
        self._servos = self._publisher(ServoStates, names.SERVO_STATES)
        self._board = self._publisher(BoardState, names.BOARD_STATE)
        self._diagnostics = self._publisher(DiagnosticArray, names.DIAGNOSTICS)
        self._takeoff = self._publisher(TakeoffReport, names.TAKEOFF)
        # Ground truth for tests and plots (never for the robot's own nodes): odom frame.
        self._truth = self._publisher(Odometry, names.GROUND_TRUTH)
        # The last frame's messages by publisher (and the interface they are signed for, ""
        # for none), sent again, signed anew, while sim time stands still.
        self._held: dict[Any, tuple[str, Any]] = {}

    def _publisher(self, msg_type: Any, topic: str) -> Any:
        return self._node.create_publisher(msg_type, topic, qos.of(topic))

    def _send(self, pub: Any, interface: str, msg: Any) -> None:
        pub.publish(self._auth.sign(interface, msg) if interface else msg)
        self._held[pub] = (interface, msg)

    def frame(self, frame: Frame) -> None:
        """Inputs first, then /clock: a node whose clock reaches a frame has its inputs."""
        stamp = time_msg(frame.time_s)
        states = ServoStates()
        states.header.stamp = stamp
        states.header.frame_id = "servo_bus"
        states.servos = [servo_state(r, stamp) for r in frame.servos]
        self._send(self._servos, names.SERVO_STATES, states)
        if frame.board is not None:
            self._send(self._board, names.BOARD_STATE, board_state(frame.board, stamp))
            self._truth.publish(ground_truth_msg(Pose2D(*frame.pose), stamp))
        self._send(self._clock, "", Clock(clock=stamp))

    def heartbeat(self) -> None:
        """The same instant again: no timer fires, but a node (re)started while time stands
        still learns the time, stamps its messages with it, and the pacing can go on."""
        for pub, (interface, msg) in self._held.items():
            pub.publish(self._auth.sign(interface, msg) if interface else msg)

    def takeoff(self, jump: JumpRecord) -> None:
        self._takeoff.publish(
            takeoff_report(
                jump.played,
                TakeoffReport.SOURCE_SIMULATED,
                jump.number,
                time_msg(jump.release_time_s),
            )
        )

    def diagnostics(self, status: WorldStatus, time_s: float) -> None:
        msg = DiagnosticStatus(
            level=DiagnosticStatus.OK if status.ok else DiagnosticStatus.WARN,
            name=f"{self._node.get_name()}: world",
            hardware_id="sim",
            message=status.message,
            values=[KeyValue(key=k, value=v) for k, v in status.values],
        )
        array = DiagnosticArray(status=[msg])
        array.header.stamp = time_msg(time_s)
        self._diagnostics.publish(array)


__all__ = ["SimOutputs", "jump_line"]
