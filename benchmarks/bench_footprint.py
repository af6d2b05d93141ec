"""The onboard stack's footprint: RSS and CPU at steady state, composed in one process.

Runs the onboard nodes (servo_driver, board_link, cycle, power_monitor, monitor) composed in
one launcher process against the wire-level emulators (as profile ``emulated`` does), once per
executor (rclpy's SingleThreadedExecutor, the EventsExecutor, and one SingleThreadedExecutor
per node on threads of their own), and a bare rclpy node as the
same-run baseline. After a warm-up it samples the process with psutil: peak RSS (MB) and CPU
(% of one core) over the window. Then the cost of one takeoff prediction in its child process
(:class:`hopper_core.dynamics.worker.PredictionWorker`): spawn to result, and the child's RSS.

Each executor runs with ``auth.required`` true (as the stack ships: development keys, every
stream signed and checked) and false (nothing signed or checked), in the same run (issue 23
item 5; ``--auth on,off``).

Goals (issue 10): at most 100 MB RSS and 10 % of one core, composed, at steady state.
Usage: python benchmarks/bench_footprint.py [--warmup S] [--window S] [--auth on,off]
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

import psutil
from _procs import stop

from hopper_core.auth.receiver import AUTH_DIR_ENV, provision_dev
from hopper_ros.runner import EXECUTORS

PROFILE = """\
description: the onboard nodes against the emulators (footprint benchmark)
use_sim_time: false
parameter_files: [common.yaml, servo_driver.yaml, board_link.yaml, emulated.yaml, {auth_file}]
processes:
  - name: servo_bus_emulator
    command: [hopper-emulate, servo-bus, --link, "{run_dir}/servo"]
    ready: "{run_dir}/servo"
  - name: board_emulator
    command: [hopper-emulate, board, --link, "{run_dir}/board"]
    ready: "{run_dir}/board"
parameters:
  servo_driver.port: "{run_dir}/servo"
  board_link.port: "{run_dir}/board"
  cycle.state_file: "{run_dir}/cycle_state.json"
nodes:
  - {name: servo_driver, package: hopper_control, executable: servo_driver,
     class: "hopper_control.servo_driver:ServoDriverNode"}
  - {name: board_link, package: hopper_control, executable: board_link,
     class: "hopper_control.board_link:BoardLinkNode"}
  - {name: cycle, package: hopper_control, executable: cycle,
     class: "hopper_control.cycle:CycleNode"}
  - {name: power_monitor, package: hopper_control, executable: power_monitor,
     class: "hopper_control.power_monitor:PowerMonitorNode"}
  - {name: monitor, package: hopper_control, executable: monitor,
     class: "hopper_control.monitor:MonitorNode"}
"""

BARE = textwrap.dedent(
    """
    import rclpy
    from rclpy.node import Node
    rclpy.init()
    node = Node("bare")
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    """
)


def sample(proc: psutil.Process, warmup_s: float, window_s: float) -> tuple[float, float]:
    """(peak RSS MB, mean CPU % of one core) of ``proc`` over the window after the warm-up."""
    time.sleep(warmup_s)
    t0, c0 = time.monotonic(), proc.cpu_times()
    peak = 0.0
    while time.monotonic() - t0 < window_s:
        peak = max(peak, proc.memory_info().rss / 1e6)
        time.sleep(0.25)
    c1, t1 = proc.cpu_times(), time.monotonic()
    cpu = (c1.user + c1.system - c0.user - c0.system) / (t1 - t0) * 100.0
    return peak, cpu


def composed(profile: Path, executor: str, warmup_s: float, window_s: float) -> tuple[float, float]:
    cmd = [sys.executable, "-m", "hopper_bringup.launcher", "--profile", str(profile)]
    cmd += ["--compose", "--executor", executor, "--duration", str(warmup_s + window_s + 30)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # The launcher re-executes once (the ROS wheels' bootstrapper): sample the final process.
        time.sleep(2.0)
        return sample(psutil.Process(proc.pid), warmup_s, window_s)
    finally:
        stop(proc)


def bare(warmup_s: float, window_s: float) -> tuple[float, float]:
    proc = subprocess.Popen([sys.executable, "-c", BARE])
    try:
        time.sleep(2.0)
        return sample(psutil.Process(proc.pid), warmup_s, window_s)
    finally:
        stop(proc)


def prediction() -> tuple[float, float, float]:
    """(s from start to result with a cold child, s for the prediction alone, child RSS MB)."""
    from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
    from hopper_core.dynamics.worker import PredictionWorker
    from hopper_core.params import load_params

    params = load_params()
    worker = PredictionWorker()
    t0 = time.perf_counter()
    worker.warm()
    worker.submit(params, 0.5, EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D).result()
    cold = time.perf_counter() - t0
    t1 = time.perf_counter()
    worker.submit(params, 1.0, EARTH_GRAVITY_MPS2, DEFAULT_MU_S, DEFAULT_MU_D).result()
    warm = time.perf_counter() - t1
    children = psutil.Process().children()
    rss = max((c.memory_info().rss for c in children), default=0) / 1e6
    worker.stop()
    return cold, warm, rss


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--warmup", type=float, default=10.0, help="s before sampling")
    ap.add_argument("--window", type=float, default=15.0, help="s sampled")
    ap.add_argument("--auth", default="on,off", help="auth.required on and/or off, in this run")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with tempfile.TemporaryDirectory() as d:
        keys = Path(d) / "auth"
        provision_dev(keys, time.time(), secrets.token_bytes)
        os.environ[AUTH_DIR_ENV] = str(keys)  # the launcher's nodes read it
        nodes = ("servo_driver", "board_link", "cycle", "power_monitor", "monitor")
        profiles = {}
        for auth in args.auth.split(","):
            overlay = Path(d) / f"auth-{auth}.yaml"
            overlay.write_text(
                "".join(
                    f"/**/{n}:\n  ros__parameters:\n    auth:\n      required: {auth == 'on'}\n"
                    for n in nodes
                )
            )
            profiles[auth] = Path(d) / f"onboard-{auth}.yaml"
            profiles[auth].write_text(PROFILE.replace("{auth_file}", str(overlay)))
        rss_b, cpu_b = bare(args.warmup, args.window)
        print(f"bare rclpy node                   : {rss_b:6.1f} MB RSS, {cpu_b:5.1f} % of a core")
        for executor in EXECUTORS:
            for auth, profile in profiles.items():
                rss, cpu = composed(profile, executor, args.warmup, args.window)
                print(
                    f"onboard composed, {executor:6s} auth {auth:>3}: {rss:6.1f} MB RSS "
                    f"({rss / rss_b:.2f}x bare), {cpu:5.1f} % of a core   goal <= 100 MB, "
                    f"<= 10 %: {'met' if rss <= 100 and cpu <= 10 else 'NOT met'}"
                )
    cold, warm, rss_c = prediction()
    print(
        f"takeoff prediction in a child: {cold:.2f} s cold (spawn, kernel from cache, one hop), "
        f"{warm * 1e3:.0f} ms warm; child {rss_c:.0f} MB while it lives"
    )


if __name__ == "__main__":
    main()
