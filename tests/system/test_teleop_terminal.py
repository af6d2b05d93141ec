"""The teleop program in a pseudo-terminal against the stack on the simulator (no mission).

Keys go in through the pty's master side, the screen comes out of it: the teleop draws full
frames with ``rich`` on the alternate screen, each starting with cursor-home, so a frame is
the text between two ``ESC [ H`` with the ANSI codes stripped (no terminal emulator needed).
Also: a stack started in either order (simulator first, simulator last) reaches IDLE without
a reset and never shows FAULT. Every wait is for a condition with a generous bound; nothing
asserts on how long anything took.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

import pytest
from _procs import child
from _ros_helpers import fast_servo_table
from ament_index_python.packages import get_package_prefix
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hopper_bringup.launcher import executable_path, ros_args
from hopper_bringup.profile import load_profile
from hopper_core import names
from hopper_msgs.msg import BoardState, HopperState
from hopper_ros import qos

_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Z0-9]|\x1b[=>]")
WAIT_S = 90.0  # bound for conditions that need the stack to start on a loaded machine
STROKE_S = 40.0  # sim seconds per nut stroke: a charge is slow enough to stop halfway

PROFILE = """\
description: teleop test stack (the sim profile without the mission)
use_sim_time: true
parameter_files: [common.yaml, sim.yaml]
nodes:
  - {name: sim_node, package: hopper_sim, executable: sim_node,
     class: "hopper_sim.sim_node:SimNode", clock_source: true, required: true}
  - {name: power_monitor, package: hopper_control, executable: power_monitor,
     class: "hopper_control.power_monitor:PowerMonitorNode"}
  - {name: cycle, package: hopper_control, executable: cycle,
     class: "hopper_control.cycle:CycleNode"}
"""
# Deadman and operator timeouts generous enough for a loaded machine (the test presses space
# every 0.1 s; a scheduler stall must not read as an operator letting go).
# One servo table with a slow screw for both the simulator and the cycle.
_TABLE = fast_servo_table(STROKE_S)
STACK_PARAMS = [
    "cycle.teleop_timeout_s:=3.0",
    f"sim_node.servo_table:={_TABLE}",
    f"cycle.servo_table:={_TABLE}",
]


def _stop(proc: subprocess.Popen[bytes], timeout_s: float = 20.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Terminal:
    """A program on a pseudo-terminal: ``press`` keys, read the frames it draws."""

    def __init__(self, argv: list[str], rows: int = 40, cols: int = 120) -> None:
        self.master, self.slave = os.openpty()
        fcntl.ioctl(self.slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        env = dict(os.environ, TERM="xterm-256color", COLUMNS=str(cols), LINES=str(rows))
        self.proc = child(
            argv,
            stdin=self.slave,
            stdout=self.slave,
            stderr=self.slave,
            env=env,
            start_new_session=True,  # the pty becomes its controlling terminal
        )
        self._raw = bytearray()
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                ready, _, _ = select.select([self.master], [], [], 0.1)
                if ready:
                    data = os.read(self.master, 65536)
                    if not data:
                        return
                    with self._lock:
                        self._raw += data
            except OSError:
                return  # master closed, or the slave side hung up

    @property
    def raw(self) -> str:
        with self._lock:
            return self._raw.decode(errors="replace")

    def frames(self) -> list[str]:
        """Every complete frame drawn so far, as plain text."""
        parts = self.raw.split("\x1b[H")
        return [_ANSI.sub("", p) for p in parts[1:-1]]  # the last one may be half-written

    def press(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def wait(
        self,
        pattern: str,
        timeout_s: float = WAIT_S,
        since: int = 0,
        hold: bool = False,
    ) -> tuple[str, int]:
        """The first frame from index ``since`` on that matches; ``hold`` keeps the deadman
        pressed (space every 0.1 s) meanwhile. Returns the frame and the next index."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if hold:
                self.press(" ")
            frames = self.frames()
            for i in range(since, len(frames)):
                if regex.search(frames[i]):
                    return frames[i], i + 1
            since = max(since, len(frames))
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        last = self.frames()[-1:] or [self.raw[-2000:]]
        raise AssertionError(f"no frame matched {pattern!r}; last:\n{last[0]}")

    def close(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        _stop(self.proc)  # type: ignore[arg-type]


def teleop_argv(*params: str) -> list[str]:
    exe = Path(get_package_prefix("hopper_control")) / "lib" / "hopper_control" / "teleop"
    args = ["--ros-args", "-p", "deadman_hold_s:=1.5", "-p", "source_id:=pty-test"]
    for p in params:
        args += ["-p", p]
    return [str(exe), *args]


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    profile = tmp_path / "teleop.yaml"
    profile.write_text(PROFILE, encoding="utf-8")
    log = (tmp_path / "launcher.log").open("wb")
    argv = [sys.executable, "-m", "hopper_bringup.launcher", "--profile", str(profile)]
    for p in STACK_PARAMS:
        argv += ["-p", p]
    proc = child(argv, stdout=log, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        _stop(proc)
        log.close()
        print((tmp_path / "launcher.log").read_text(errors="replace")[-4000:])


@pytest.fixture
def terminals() -> Iterator[Callable[[], Terminal]]:
    opened: list[Terminal] = []

    def open_one() -> Terminal:
        t = Terminal(teleop_argv())
        opened.append(t)
        return t

    yield open_one
    for t in opened:
        t.close()


@pytest.mark.timeout(600)
def test_teleop_screen_shows_the_robot_and_drives_it(
    stack: subprocess.Popen[bytes], terminals: Callable[[], Terminal]
) -> None:
    t = terminals()
    frame, _ = t.wait(r"phase\s+IDLE")
    t.wait(r"link\s+fresh")
    assert "space: deadman" in frame and "q: quit" in frame  # the key help stays on screen
    assert re.search(r"power\s+battery \d+ %", t.wait(r"battery \d+ %")[0])

    # A refusal and its reason: a release while IDLE, deadman held.
    t.press(" r")
    frame, at = t.wait(r"refused\s+release refused in IDLE: the spring is not charged", hold=True)
    assert "WRONG_PHASE" not in frame  # words for an operator, not codes

    # A steer with the deadman held: 20 degrees to the left.
    t.press(" aaaa")
    t.wait(r"requested \+20 deg", since=at, hold=True)
    t.press("t")
    frame, at = t.wait(r"heading\s+\+20 deg\s+requested \+20 deg", since=at, hold=True)

    # A charge with the deadman held: the phase changes ...
    t.press(" c")
    frame, at = t.wait(r"phase\s+(RETRACT|CHARGE)", since=at, hold=True)
    assert re.search(r"deadman\s+HELD", frame)
    # ... and stops when the deadman is let go (no more presses).
    frame, at = t.wait(r"deadman\s+released", since=at)
    frame, at = t.wait(r"phase\s+(IDLE|LOCKED)", since=at)
    stopped = re.search(r"phase\s+(\w+)", frame)
    assert stopped is not None
    # It stays stopped: a few frames later the phase is the same, the charge has not moved.
    charge = re.search(r"charge\s+(\S+ %|unknown)", frame)
    later, _ = t.wait(r"phase\s+" + stopped.group(1), since=at + 5)
    assert charge is not None and charge.group(0) in later

    # Keys never became log lines.
    assert "[teleop]" not in t.raw and "[INFO]" not in t.raw

    # q: the program ends at once and the terminal is restored.
    t.press("q")
    assert t.proc.wait(timeout=30) == 0
    assert t.raw.rstrip().endswith("\x1b[?1049l")  # alternate screen left
    assert termios.tcgetattr(t.slave)[3] & termios.ICANON  # line mode back

    # Losing the terminal in the middle of a charge stops it too.
    lost = terminals()
    lost.wait(r"link\s+fresh")
    lost.press(" c")
    lost.wait(r"phase\s+(RETRACT|CHARGE)", hold=True)
    os.close(lost.master)
    os.close(lost.slave)
    lost.master = lost.slave = -1
    assert lost.proc.wait(timeout=30) is not None
    after = terminals()
    frame, _ = after.wait(r"link\s+fresh")
    frame, _ = after.wait(r"phase\s+(IDLE|LOCKED)")


# ----- start-up order -----------------------------------------------------------------------
def _node_cmd(name: str, overrides: dict[str, str]) -> list[str]:
    profile = load_profile("sim")
    spec = next(n for n in profile.nodes if n.name == name)
    return [str(executable_path(spec)), *ros_args(profile, spec, "", overrides)]


class Probe:
    def __init__(self, context: Context, executor: SingleThreadedExecutor) -> None:
        self.node = Node("order_probe", context=context)
        self.executor = executor
        self.states: list[HopperState] = []
        self.boards = 0
        self.node.create_subscription(HopperState, names.HOPPER_STATE, self.states.append, 100)
        self.node.create_subscription(
            BoardState, names.BOARD_STATE, self._on_board, qos.of(names.BOARD_STATE)
        )
        executor.add_node(self.node)

    def _on_board(self, _msg: BoardState) -> None:
        self.boards += 1

    def until(self, condition: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            if condition():
                return True
        return False

    def phases(self) -> set[int]:
        return {s.phase for s in self.states}


@pytest.mark.timeout(400)
@pytest.mark.parametrize("order", ["simulator-first", "simulator-last"])
def test_start_up_in_any_order_reaches_idle_without_a_fault(
    order: str, ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> None:
    probe = Probe(ros_context, executor)
    procs: list[subprocess.Popen[bytes]] = []
    logs: list[IO[bytes]] = []

    def start(name: str) -> None:
        log = (tmp_path / f"{name}.log").open("wb")
        logs.append(log)
        # A grace period far beyond any start-up here: the order, not the time, is tested.
        procs.append(
            child(
                _node_cmd(name, {"cycle.startup_grace_s": "300.0"}),
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        )

    try:
        if order == "simulator-first":
            start("sim_node")
            assert probe.until(lambda: probe.boards > 0), "the simulator never published"
            start("power_monitor")
            start("cycle")
        else:
            start("power_monitor")
            start("cycle")

            def waiting() -> bool:
                return any(
                    s.phase == HopperState.PHASE_UNKNOWN and "waiting for" in s.fault_text
                    for s in probe.states
                )

            assert probe.until(waiting), "the cycle never said what it waits for"
            said = next(s.fault_text for s in probe.states if "waiting for" in s.fault_text)
            assert names.CLOCK in said and names.BOARD_STATE in said and names.SERVO_STATES in said
            start("sim_node")
        assert probe.until(
            lambda: bool(probe.states) and probe.states[-1].phase == HopperState.PHASE_IDLE
        ), [s.fault_text for s in probe.states[-3:]]
        assert HopperState.PHASE_FAULT not in probe.phases()
        assert probe.states[-1].fault_code == 0 and probe.states[-1].fault_text == ""
    finally:
        for p in reversed(procs):
            _stop(p)
        for log in logs:
            log.close()
        for log_path in tmp_path.glob("*.log"):
            print(log_path.name, log_path.read_text(errors="replace")[-2000:])
