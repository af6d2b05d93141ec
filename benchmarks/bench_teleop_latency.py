"""Teleop command to servo command: latency through the cycle node, against a bare echo.

Starts the simulator at 1x (the robot's real rate) with the cycle node, and a bare rclpy echo
node (republishes what it gets), each as its own process. This process sends teleop STEER
commands (deadman held) alternating between two headings and times each one until the cycle's
``servo/commands`` carries the new steering goal; it also times a message through the echo, on
the same machine in the same run. Prints p50/p99 of both and their ratio, for the cycle on
each executor (``--executors``, default both: rclpy's SingleThreadedExecutor and the
EventsExecutor, the stack's default).

With ``--auth on,off`` (the default: both, in the same run) the stack runs once with
authorisation as it ships (every teleop command signed with a development operator key, checked
by the cycle; the cycle's servo/commands signed, checked by the sim; the sim's streams signed,
checked by the cycle) and once with ``auth.required: false`` on every node (nothing signed or
checked), issue 23 item 5.

Goal (issue 10): teleop to servo command p99 <= 10 ms at 1x.
Usage: python benchmarks/bench_teleop_latency.py [--samples N] [--executors events,single]
       [--auth on,off]
"""

from __future__ import annotations

import argparse
import os
import secrets
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import rclpy
from _procs import stop
from rclpy.node import Node
from std_msgs.msg import Header

from hopper_core import names
from hopper_core.auth import Signer
from hopper_core.auth.receiver import AUTH_DIR_ENV, provision_dev, signer_for
from hopper_msgs.msg import HopperState, ServoCommands, TeleopCommand
from hopper_ros import qos
from hopper_ros.auth import sign_into

PROFILE = """\
description: teleop latency benchmark (sim at 1x, cycle, no mission)
use_sim_time: true
parameter_files: [common.yaml, sim.yaml, {auth_file}]
parameters:
  sim_node.time_scale: "1.0"
  cycle.state_file: "{run_dir}/cycle_state.json"
nodes:
  - {name: sim_node, package: hopper_sim, executable: sim_node,
     class: "hopper_sim.sim_node:SimNode", clock_source: true, required: true}
  - {name: cycle, package: hopper_control, executable: cycle,
     class: "hopper_control.cycle:CycleNode"}
"""

ECHO = textwrap.dedent(
    """
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Header
    rclpy.init()
    node = Node("echo")
    pub = node.create_publisher(Header, "bench/echo_out", 10)
    node.create_subscription(Header, "bench/echo_in", pub.publish, 10)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    """
)


def percentile(xs: list[float], q: float) -> float:
    return float(np.percentile(np.array(xs) * 1e3, q))


class Bench(Node):
    def __init__(self) -> None:
        super().__init__("teleop_bench")
        self.teleop = self.create_publisher(TeleopCommand, names.TELEOP, qos.of(names.TELEOP))
        self.echo_in = self.create_publisher(Header, "bench/echo_in", 10)
        self.steer_goal = float("nan")
        self.phase = -1
        self.echoed = 0
        self.create_subscription(
            ServoCommands, names.SERVO_COMMANDS, self._commands, qos.of(names.SERVO_COMMANDS)
        )
        self.create_subscription(
            HopperState, names.HOPPER_STATE, self._state, qos.of(names.HOPPER_STATE)
        )
        self.create_subscription(Header, "bench/echo_out", self._echo, 10)
        self.seq = 0
        self.signer: Signer | None = None  # None: auth off

    def _commands(self, msg: ServoCommands) -> None:
        for c in msg.commands:
            if c.id == 4:
                self.steer_goal = c.goal

    def _state(self, msg: HopperState) -> None:
        self.phase = msg.phase

    def _echo(self, _msg: Header) -> None:
        self.echoed += 1

    def steer(self, heading: float) -> None:
        self.seq += 1
        m = TeleopCommand(sequence=self.seq, action=TeleopCommand.ACTION_STEER)
        m.heading, m.deadman = heading, True
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = "bench"
        if self.signer is not None:
            sign_into(self.signer, names.TELEOP, m)
        self.teleop.publish(m)


def spin_until(node: Node, cond: object, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.001)
        if cond():  # type: ignore[operator]
            return True
    return False


def measure(node: Bench, samples: int) -> list[float]:
    """Teleop STEER -> the steering goal on servo/commands, s, for ``samples`` commands."""
    assert spin_until(node, lambda: node.phase == HopperState.PHASE_IDLE, 60.0), "no IDLE"
    lat: list[float] = []
    for i in range(samples):
        heading = 0.1 if i % 2 == 0 else -0.1
        if not spin_until(node, lambda: node.phase == HopperState.PHASE_IDLE, 5.0):
            continue
        t0 = time.perf_counter()
        node.steer(heading)
        got = spin_until(node, lambda h=heading: abs(node.steer_goal - h) < 0.02, 1.0)
        if got:
            lat.append(time.perf_counter() - t0)
        spin_until(node, lambda: node.phase != HopperState.PHASE_IDLE, 0.5)
    return lat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--executors", default="events,single", help="the cycle's, comma separated")
    ap.add_argument("--auth", default="on,off", help="auth.required on and/or off, in this run")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with tempfile.TemporaryDirectory() as d:
        keys = Path(d) / "auth"
        provision_dev(keys, time.time(), secrets.token_bytes)
        os.environ[AUTH_DIR_ENV] = str(keys)  # the launcher's nodes read it
        profiles = {}
        for auth in args.auth.split(","):
            overlay = Path(d) / f"auth-{auth}.yaml"
            overlay.write_text(
                "".join(
                    f"/**/{n}:\n  ros__parameters:\n    auth:\n      required: {auth == 'on'}\n"
                    for n in ("sim_node", "cycle")
                )
            )
            profiles[auth] = Path(d) / f"teleop-{auth}.yaml"
            profiles[auth].write_text(PROFILE.replace("{auth_file}", str(overlay)))
        echo = subprocess.Popen([sys.executable, "-c", ECHO])
        rclpy.init()
        node = Bench()
        try:
            echo_lat: list[float] = []
            assert spin_until(node, lambda: node.count_publishers("bench/echo_out") > 0, 30.0)
            for _ in range(args.samples):
                n = node.echoed
                t0 = time.perf_counter()
                node.echo_in.publish(Header())
                if spin_until(node, lambda n=n: node.echoed > n, 1.0):
                    echo_lat.append(time.perf_counter() - t0)
            ec50, ec99 = percentile(echo_lat, 50), percentile(echo_lat, 99)
            print(
                f"bare echo (round trip)          : p50 {ec50:6.2f} ms, p99 {ec99:6.2f} ms, "
                f"n={len(echo_lat)}"
            )
            for executor in args.executors.split(","):
                for auth, profile in profiles.items():
                    node.signer = (
                        signer_for(keys / "teleop.yaml", None, "/", time.time)
                        if auth == "on"
                        else None
                    )
                    launcher = subprocess.Popen(
                        [
                            sys.executable,
                            "-m",
                            "hopper_bringup.launcher",
                            "--profile",
                            str(profile),
                            "--executor",
                            executor,
                        ],
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                    )
                    try:
                        teleop_lat = measure(node, args.samples)
                    finally:
                        stop(launcher)
                    node.phase = -1
                    te50, te99 = percentile(teleop_lat, 50), percentile(teleop_lat, 99)
                    print(
                        f"teleop -> servo/commands {executor:>6} auth {auth:>3}: p50 {te50:6.2f} "
                        f"ms, p99 {te99:6.2f} ms, n={len(teleop_lat)}; ratio p99 "
                        f"{te99 / ec99:.2f}x echo; goal p99 <= 10 ms: "
                        f"{'met' if te99 <= 10.0 else 'NOT met'}"
                    )
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
            stop(echo)


if __name__ == "__main__":
    main()
