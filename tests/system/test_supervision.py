"""Supervision by the rclpy-only launcher: respawnable nodes come back after a kill -9, with
backoff and a limit; the launcher's children die with it, even when it is SIGKILLed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from _procs import _proc_stat, alive, child, children_of
from _ros_helpers import spin_until
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hopper_bringup.launcher import ProcessLauncher
from hopper_bringup.profile import ProfileError, load_profile
from hopper_core import names
from hopper_ros import qos

LAUNCHER = [sys.executable, "-m", "hopper_bringup.launcher"]
MONITOR = (
    "  - {name: monitor, package: hopper_control, executable: monitor,"
    " class: 'hopper_control.monitor:MonitorNode'%s}\n"
)
POWER = (
    "  - {name: power_monitor, package: hopper_control, executable: power_monitor,"
    " class: 'hopper_control.power_monitor:PowerMonitorNode'}\n"
)
SLEEPER = (
    "processes:\n"
    "  - name: sleeper\n"
    f'    command: [{sys.executable}, -c, \'import time; print("ready", flush=True);'
    " time.sleep(3600)']\n"
    "    ready: ready\n"
)


def wait_for(predicate: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


class Launcher:
    """A launcher process whose output is drained by a thread (a full pipe would stall it)."""

    def __init__(self, profile: Path) -> None:
        self.proc = child(
            [*LAUNCHER, "--profile", str(profile)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: list[str] = []
        self._pump = threading.Thread(target=self._drain, daemon=True)
        self._pump.start()

    def _drain(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)

    @property
    def text(self) -> str:
        return "".join(self.lines)

    def node_pid(self, name: str) -> int | None:
        for pid, cmdline in children_of(self.proc.pid).items():
            if f"__node:={name}" in cmdline:
                return pid
        return None


@pytest.fixture
def launched() -> Iterator[list[Launcher]]:
    started: list[Launcher] = []
    yield started
    for launcher in started:
        pids = list(children_of(launcher.proc.pid))
        if launcher.proc.poll() is None:
            launcher.proc.send_signal(signal.SIGINT)
            try:
                launcher.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                launcher.proc.kill()
                launcher.proc.wait()
        for pid in pids:  # never leave a stray node behind, whatever the test did
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_kill_9_of_the_launcher_leaves_no_child_running(
    tmp_path: Path, launched: list[Launcher]
) -> None:
    profile = tmp_path / "two.yaml"
    profile.write_text(
        "description: two nodes and a process\nnodes:\n" + MONITOR % "" + POWER + SLEEPER,
        encoding="utf-8",
    )
    launcher = Launcher(profile)
    launched.append(launcher)
    assert wait_for(
        lambda: launcher.node_pid("monitor") and launcher.node_pid("power_monitor"), 120.0
    ), launcher.text
    assert wait_for(lambda: len(children_of(launcher.proc.pid)) == 3, 60.0), launcher.text
    pids = list(children_of(launcher.proc.pid))
    launcher.proc.send_signal(signal.SIGKILL)
    launcher.proc.wait(timeout=30)
    try:
        assert wait_for(lambda: not any(alive(p) for p in pids), 60.0), [
            (p, _proc_stat(p)) for p in pids if alive(p)
        ]
    finally:
        for pid in pids:  # on failure: orphans of this test, killed by pid
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_a_respawnable_node_killed_comes_back_until_its_limit(
    tmp_path: Path,
    launched: list[Launcher],
    ros_context: Context,
    executor: SingleThreadedExecutor,
) -> None:
    profile = tmp_path / "respawn.yaml"
    profile.write_text(
        "description: one respawnable node\nnodes:\n"
        + MONITOR % ", respawn: true, respawn_delay_s: 0.2, respawn_max: 2"
        + SLEEPER,
        encoding="utf-8",
    )
    probe = Node("probe", context=ros_context)
    heard: list[DiagnosticArray] = []
    probe.create_subscription(
        DiagnosticArray, names.DIAGNOSTICS, heard.append, qos.of(names.DIAGNOSTICS)
    )
    executor.add_node(probe)
    launcher = Launcher(profile)
    launched.append(launcher)

    previous = None
    for restart in (1, 2):
        assert wait_for(
            lambda old=previous: launcher.node_pid("monitor") not in (None, old), 120.0
        ), launcher.text
        pid = launcher.node_pid("monitor")
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        assert wait_for(lambda dead=pid: not alive(dead), 30.0)
        heard.clear()
        # The new process is a working node again: it publishes (the old one is dead).
        assert spin_until(executor, lambda: bool(heard), 120.0), launcher.text
        assert f"respawning monitor ({restart}/2)" in launcher.text
        assert launcher.node_pid("monitor") not in (None, pid)
        previous = pid
    # The limit: a third kill is final, and with no node left the launcher stops.
    pid = launcher.node_pid("monitor")
    assert pid is not None
    os.kill(pid, signal.SIGKILL)
    assert wait_for(lambda: launcher.proc.poll() is not None, 60.0), launcher.text
    assert "monitor exited with -9: respawn limit 2 reached" in launcher.text
    assert "respawn 1/2 in 0.2 s" in launcher.text and "respawn 2/2 in 0.4 s" in launcher.text


def test_respawn_keys_are_read_and_checked(tmp_path: Path) -> None:
    good = tmp_path / "good.yaml"
    good.write_text(
        "nodes:\n" + MONITOR % ", respawn: true, respawn_delay_s: 0.5, respawn_max: -1" + POWER,
        encoding="utf-8",
    )
    monitor, power = load_profile(str(good)).nodes
    assert (monitor.respawn, monitor.respawn_delay_s, monitor.respawn_max) == (True, 0.5, -1)
    assert not power.respawn
    launcher = ProcessLauncher(load_profile(str(good)), "", {})
    delays = []
    for _ in range(10):
        delays.append(launcher.respawn_delay(monitor))
        launcher.restarts["monitor"] += 1
    assert delays[:4] == [0.5, 1.0, 2.0, 4.0] and max(delays) == 30.0  # doubled, capped
    for extra, message in [
        (", respawn: 'yes'", "respawn must be true or false"),
        (", respawn_delay_s: -1", "respawn_delay_s must be"),
        (", respawn_max: 1.5", "respawn_max must be an integer"),
        (", respawn_max: -2", "respawn_max must be an integer"),
    ]:
        bad = tmp_path / "bad.yaml"
        bad.write_text("nodes:\n" + MONITOR % extra, encoding="utf-8")
        with pytest.raises(ProfileError, match=message):
            load_profile(str(bad))


def test_the_robot_profile_respawns_its_onboard_nodes() -> None:
    nodes = {n.name: n for n in load_profile("robot").nodes}
    for name in ("servo_driver", "board_link", "cycle", "power_monitor", "monitor"):
        assert nodes[name].respawn and nodes[name].respawn_max > 0, name
    # A driver killed in CHARGE left the screw turning with the stack stopped (required, no
    # respawn); now it comes back, and only a driver that keeps dying stops the robot.
    assert nodes["servo_driver"].required and nodes["board_link"].required
