"""``sim_wire``: the simulator's wire face, reporting its world over ROS as the topic face does.

The world runs behind the CDS5500 bus and board emulators on pseudo-terminals
(:mod:`hopper_core.cli.simwire`, the same options), in real time, and this node publishes what
only a simulator knows, on the topic face's names: each jump the world plays on
``hopper/takeoff`` (source SIMULATED) and the world's pose on ``sim/ground_truth``. So the
mission's summary, the run plots and the bag are the same on both faces. After each step of
the face the world obeys the board's own outputs
(:func:`hopper_core.world.hibernation.follow_outputs`): DO_POWER_CUT (a hibernation) cuts the
companion's and the servos' draw and unplugs the emulated servos, DO_HEATER (the board's
thermostat) drives the world's heater. It publishes no
``/clock`` (the wire face is real time) and serves nothing: the robot's own drivers are the only
way in. The face steps on this process's main thread, as ``hopper-sim-wire`` does; the executor
spins on another.
"""

from __future__ import annotations

import contextlib
import sys
import threading

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from hopper_core import names
from hopper_core.cli.realtime import SystemClock
from hopper_core.cli.simwire import WireFace, build_parser, serve, stop_on_signals
from hopper_core.cycle.odometry import Pose2D
from hopper_core.errors import HopperError
from hopper_core.world.hibernation import follow_outputs
from hopper_msgs.msg import TakeoffReport
from hopper_ros import qos
from hopper_ros.convert import takeoff_report
from hopper_ros.convert_nav import ground_truth_msg
from hopper_ros.node import Node
from hopper_ros.stacks import dump_stacks_on_signal

#: sim/ground_truth period, s of wall time (the topic face sends it with board/state).
TRUTH_PERIOD_S = 0.1


class SimWireNode(Node):
    """Publishes the wire face's jumps and pose; see the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("sim_wire", **kwargs)  # type: ignore[arg-type]
        self._takeoff_pub = self.create_publisher(
            TakeoffReport, names.TAKEOFF, qos.of(names.TAKEOFF)
        )
        self._truth_pub = self.create_publisher(
            Odometry, names.GROUND_TRUTH, qos.of(names.GROUND_TRUTH)
        )
        self._truth_due_s = 0.0

    def report(self, face: WireFace) -> None:
        """After a step of the face: the board's outputs obeyed, its new jumps, and the pose
        when due (world time)."""
        if follow_outputs(face.world, face.board.outputs, face.bus):
            cut = "cut: companion and servos off" if face.world.power_cut else "power back"
            self.get_logger().info(f"board {cut} at {face.world.time_s:.1f} s")
        now = self.get_clock().now()
        world_s = face.world.time_s
        for jump in face.take_jumps():
            # Stamped at the release, on this node's (wall) clock.
            ago_ns = int(max(0.0, world_s - jump.release_time_s) * 1e9)
            stamp = rclpy.time.Time(nanoseconds=now.nanoseconds - ago_ns).to_msg()
            self._takeoff_pub.publish(
                takeoff_report(jump.played, TakeoffReport.SOURCE_SIMULATED, jump.number, stamp)
            )
        if world_s >= self._truth_due_s:
            self._truth_due_s = world_s + TRUTH_PERIOD_S
            w = face.world
            self._truth_pub.publish(
                ground_truth_msg(Pose2D(w.x_m, w.y_m, w.heading_rad), now.to_msg())
            )


def main(argv: list[str] | None = None) -> int:
    dump_stacks_on_signal()
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args = build_parser().parse_args(argv[: len(argv) - len(ros_args)])
    try:
        face = WireFace(args, SystemClock())
    except HopperError as e:
        print(f"sim_wire: {e}", file=sys.stderr)
        return 2
    # SIGINT and SIGTERM stop the face (it then closes its ptys and prints its summary).
    stop = stop_on_signals()
    rclpy.init(args=["sim_wire", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = SimWireNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin() -> None:
        with contextlib.suppress(ExternalShutdownException):
            executor.spin()

    spinner = threading.Thread(target=spin, name="sim-wire-executor", daemon=True)
    spinner.start()
    try:
        serve(face, args.duration, stop, node.report)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        spinner.join(timeout=2.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
