"""How much faster than real time the simulator flies the mission, and whether every hop succeeds.

Baseline, same run, no ROS: the world alone in a loop (``HopperWorld.step`` at the physics rate
with the servo readings and the board report built once per frame, as the sim node does): the
ceiling any ROS graph around it can reach, and the cost per physics step.

Then the ``sim`` profile as ``make run`` starts it (sim_node, cycle, power and stream monitors,
recorder, the two-hop mission; nodes as processes) at each asked time scale, via the launcher
with ``-p sim_node.time_scale:=X``. The achieved factor is measured from ``/clock`` by a probe in
this process (simulated seconds per wall second between the first /clock and the mission's end,
jump pauses included) and also printed as the sim node's own summary. Goal: >= 20x achieved
with every hop succeeding.

``--auth on,off`` flies each scale with authorisation as it ships and with ``auth.required``
false on every node, in the same run (the cost of signing and checking every stream).

Per run it also prints each node process's CPU seconds per simulated second: unlike the
factor, that does not depend on what else the machine runs, and it names the bottleneck.

``--wall-timeouts`` stands in for the mission's process guards on wall time (not yet in the
mission node): ``mission.server_timeout_s`` becomes its default 30 s times the scale.

Usage: python benchmarks/bench_sim_speed.py [--scales 4,10,20,50] [--world-only]
[--wall-timeouts] [--extra P]... (``--extra`` adds a launcher ``-p`` override to every run,
e.g. ``sim_node.clock_rate_hz:=500.0``.)
"""

from __future__ import annotations

import argparse
import contextlib
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil

from hopper_core import names
from hopper_core.robot import MODE_WHEEL, NO_LOAD_SPEED_RAD_S, ServoSetpoint, load_servo_table
from hopper_core.world import HopperWorld, StandInServos

PHYSICS_HZ = 1000.0
SERVO_HZ = 50.0


def world_alone(seconds: float = 1.0, repeat: int = 5) -> dict[str, float]:
    """The world stepping a charge (the loaded screw: the busiest path) with no ROS around it."""
    table = load_servo_table()
    best_step = best_frame = float("inf")
    dt = 1.0 / PHYSICS_HZ
    substeps = round(PHYSICS_HZ / SERVO_HZ)
    for _ in range(repeat):
        servos = StandInServos(table)
        world = HopperWorld(table, servos)
        world.pawl_engaged, world.crouched, world.nut = True, False, 0.0
        servos.command(ServoSetpoint(id=1, mode=MODE_WHEEL, goal=NO_LOAD_SPEED_RAD_S))
        n = round(seconds * PHYSICS_HZ)
        t0 = time.perf_counter()
        for _ in range(n):
            world.step(dt)
        best_step = min(best_step, (time.perf_counter() - t0) / n)
        frames = n // substeps
        t0 = time.perf_counter()
        for _ in range(frames):
            for _ in range(substeps):
                world.step(dt)
            servos.readings(world.time_s)
            world.board()
        best_frame = min(best_frame, (time.perf_counter() - t0) / frames)
    return {
        "step_us": best_step * 1e6,
        "frame_us": best_frame * 1e6,
        "factor": (1.0 / SERVO_HZ) / best_frame,
    }


class ClockProbe:
    """Records (wall, sim) for every /clock message, on a thread of this process."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock

        from hopper_ros import qos

        self.samples: list[tuple[float, float]] = []
        self._ctx = Context()
        rclpy.init(context=self._ctx)
        self._node = Node("bench_clock_probe", context=self._ctx)
        self._node.create_subscription(
            Clock, names.CLOCK, self._on_clock, qos.reader(names.CLOCK, 100)
        )
        self._executor = SingleThreadedExecutor(context=self._ctx)
        self._executor.add_node(self._node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_clock(self, msg: object) -> None:
        c = msg.clock  # type: ignore[attr-defined]
        self.samples.append((time.monotonic(), c.sec + c.nanosec * 1e-9))

    def _spin(self) -> None:
        while not self._stop and self._ctx.ok():
            self._executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2.0)
        self._executor.shutdown()
        self._node.destroy_node()
        self._ctx.try_shutdown()


AUTH_NODES = ("sim_node", "cycle", "monitor", "power_monitor", "mission")


def profile_with_auth(auth: str, where: str) -> str:
    """The sim profile as it ships (``on``: every stream signed and checked), or the same graph
    with ``auth.required`` false on every node (``off``), written into ``where``."""
    if auth == "on":
        return "sim"
    params = Path(where, "auth-off.yaml")
    params.write_text(
        "".join(
            f"/**/{n}:\n  ros__parameters:\n    auth:\n      required: false\n" for n in AUTH_NODES
        )
    )
    profile = Path(where, "sim-auth-off.yaml")
    profile.write_text(
        f"extends: sim\nparameter_files: [common.yaml, mission.yaml, sim.yaml, {params}]\n"
    )
    return str(profile)


def fly(scale: float, extra: list[str], auth: str = "on") -> dict[str, object]:
    probe = ClockProbe()
    try:
        with tempfile.TemporaryDirectory() as out:
            cmd = [
                sys.executable,
                "-m",
                "hopper_bringup.launcher",
                "--profile",
                profile_with_auth(auth, out),
                "--duration",
                str(round(60 + 400 / scale)),
                "-p",
                f"sim_node.time_scale:={scale}",
                "-p",
                f"recorder.output_dir:={out}",
            ]
            for e in extra:
                cmd += ["-p", e]
            t0 = time.monotonic()
            with tempfile.TemporaryFile("w+") as log:
                proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
                cpu = _cpu_while(proc, probe)
                log.seek(0)
                text = log.read()
            wall = time.monotonic() - t0
    finally:
        probe.close()
    done = re.search(r"\[mission\] (\d+)/(\d+) hops done", text)
    sim_line = re.search(r"\[sim_node\] (.*)", text)
    played = [float(c) for c in re.findall(r"jump \d+: charge ([0-9.]+)", text)]
    errors = [
        line.strip()
        for line in text.splitlines()
        if "ERROR" in line or "FAULT" in line or "did not finish" in line
    ]
    s = probe.samples
    # Up to the mission's end: the last /clock before the launcher started stopping the graph.
    factor = float("nan")
    if len(s) > 1:
        (w0, t0s), (w1, t1s) = s[0], s[-1]
        factor = (t1s - t0s) / (w1 - w0) if w1 > w0 else float("nan")
    return {
        "scale": scale,
        "factor": factor,
        "hops": f"{done.group(1)}/{done.group(2)}" if done else "?/?",
        "ok": bool(done and done.group(1) == done.group(2) and proc.returncode == 0),
        "sim": sim_line.group(1) if sim_line else "(no sim summary)",
        "played": played,
        "wall_s": wall,
        "clock_msgs": len(s),
        "errors": errors[:6],
        "rc": proc.returncode,
        "cpu": cpu,
        "sim_s": s[-1][1] if s else 0.0,
    }


def _cpu_while(proc: subprocess.Popen[str], probe: ClockProbe) -> dict[str, float]:
    """CPU seconds (user + system) of each node process, by node name, from the first /clock
    (the start-up's imports are not the simulator's speed) to the end."""
    parent = psutil.Process(proc.pid)
    names: dict[int, str] = {}
    at_start: dict[int, float] | None = None
    last: dict[int, float] = {}
    while proc.poll() is None:
        with contextlib.suppress(psutil.Error):
            for child in parent.children(recursive=True):
                with contextlib.suppress(psutil.Error):
                    if child.pid not in names:
                        name = re.search(r"__node:=(\w+)", " ".join(child.cmdline()))
                        # A node's own child (the cycle's takeoff worker) is named after it.
                        owner = names.get(child.ppid(), child.name())
                        names[child.pid] = name.group(1) if name else f"{owner}/child"
                    t = child.cpu_times()
                    last[child.pid] = t.user + t.system
        if at_start is None and probe.samples:
            at_start = dict(last)
        time.sleep(0.2)
    out: dict[str, float] = {}
    for pid, cpu in last.items():
        used = cpu - (at_start or {}).get(pid, 0.0)
        out[names[pid]] = out.get(names[pid], 0.0) + used
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", default="4,10,20,50")
    ap.add_argument("--world-only", action="store_true", help="only the no-ROS baseline")
    ap.add_argument("--extra", action="append", default=[], help="launcher -p override")
    ap.add_argument("--wall-timeouts", action="store_true", help="mission waits as wall time")
    ap.add_argument("--auth", default="on", help="auth.required on and/or off (on,off: same run)")
    args = ap.parse_args()

    w = world_alone()
    print(
        f"baseline (no ROS): world step {w['step_us']:.2f} us, frame (20 steps + readings + "
        f"board) {w['frame_us']:.1f} us: the world alone runs {w['factor']:.0f}x real time"
    )
    if args.world_only:
        return
    print(
        "asked auth | achieved (/clock) | hops | charges played (asked 1.00, 0.60) | wall s | "
        "sim node"
    )
    results = []
    runs = [(float(x), a) for x in args.scales.split(",") for a in args.auth.split(",")]
    for scale, auth in runs:
        extra = list(args.extra)
        if args.wall_timeouts:
            extra.append(f"mission.server_timeout_s:={min(3600.0, 30.0 * scale)}")
        r = fly(scale, extra, auth)
        results.append(r)
        played = ", ".join(f"{c:.2f}" for c in r["played"])  # type: ignore[attr-defined]
        print(
            f"{scale:5g}x {auth:>3} | {r['factor']:6.2f}x ({r['factor'] / scale * 100:3.0f} %) "  # type: ignore[operator]
            f"| {r['hops']} | [{played}] | {r['wall_s']:.1f} | {r['sim']}",
            flush=True,
        )
        sim_s = float(r["sim_s"]) or float("nan")  # type: ignore[arg-type]
        cpu = r["cpu"]
        print(
            "      CPU s per sim s: "
            + ", ".join(f"{k} {v / sim_s:.3f}" for k, v in sorted(cpu.items()))  # type: ignore[attr-defined]
            + f"; all {sum(cpu.values()) / sim_s:.3f}"  # type: ignore[attr-defined]
        )
        for e in r["errors"]:  # type: ignore[attr-defined]
            print(f"      {e}")
    # The goal is the stack as it ships: authorisation on.
    shipped = [r for r, (_scale, auth) in zip(results, runs, strict=True) if auth == "on"]
    met = [r for r in shipped if r["ok"] and r["factor"] >= 20.0]  # type: ignore[operator]
    print(
        f"goal >= 20x with every hop succeeding: {'met' if met else 'NOT met'}"
        + (f" (best {max(float(r['factor']) for r in met):.1f}x)" if met else "")  # type: ignore[arg-type]
    )


if __name__ == "__main__":
    main()
