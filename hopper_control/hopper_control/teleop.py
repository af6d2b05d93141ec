"""Teleop node: a terminal screen that shows the robot, and keys to ``teleop/command``.

Run it in a terminal next to the stack (``install/hopper_control/lib/hopper_control/teleop``).
The screen (drawn with ``rich`` on the terminal's alternate screen) shows the phase, charge,
spring energy, battery and solar, heading and the requested heading, the predicted hop for the
requested charge (from the robot's ``hopper/takeoff`` reports: the teleop runs no model), the
deadman, the last refusal with its reason, the fault with its text and whether the link to the
robot is fresh, with the key help below. Keys never become log lines. ``q``, Ctrl-C, a hang-up
or a lost terminal drop the deadman at once (one last command says so) and restore the terminal.

What to show is :mod:`hopper_core.teleop.view`, the keys :class:`hopper_core.teleop.TeleopState`;
this module converts messages and draws. Without a terminal (stdin not a tty) it draws nothing
and publishes only after :meth:`TeleopNode.press`, which is how node tests drive it.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import sys
import termios
import threading
import tty
from dataclasses import dataclass
from types import FrameType
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text
from sensor_msgs.msg import BatteryState

from hopper_core import names
from hopper_core.auth.receiver import KEY_ENV
from hopper_core.config import check, param
from hopper_core.teleop import TeleopOutput, TeleopState
from hopper_core.teleop.keys import HELP
from hopper_core.teleop.view import BAD, WARN, HopPrediction, RobotView, screen_rows
from hopper_msgs.msg import HopperState, SolarState, TakeoffReport, TeleopCommand
from hopper_ros import qos
from hopper_ros.auth import NodeAuth
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config


@dataclass(frozen=True)
class TeleopConfig:
    """The teleop node's parameters."""

    rate_hz: float = param(10.0, "Hz", "command rate", 1.0, 100.0)
    deadman_hold_s: float = param(0.6, "s", "deadman stays alive this long per press", 0.05, 5.0)
    source_id: str = param(
        "", "", "publisher id sent as header.frame_id; empty = teleop-<host>-<pid>"
    )
    link_stale_s: float = param(
        1.0,
        "s",
        "the link is shown stale after this long without hopper/state (steady clock)",
        0.1,
        60.0,
    )

    def __post_init__(self) -> None:
        check(self)


_SOURCES = {
    TakeoffReport.SOURCE_PREDICTED: "predicted",
    TakeoffReport.SOURCE_SIMULATED: "simulated",
}


class TeleopNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("teleop", **kwargs)
        c = declare_config(self, TeleopConfig)
        rate = c.rate_hz
        self.source_id = c.source_id or f"teleop-{socket.gethostname()}-{os.getpid()}"
        self._state = TeleopState(hold_s=c.deadman_hold_s)
        self.view = RobotView(stale_after_s=c.link_stale_s)
        self.note = ""  # what the last key did, for the screen
        self._lock = threading.Lock()
        # Keys, the deadman and the link are timed on a steady clock; stamps are wall time
        # (the cycle checks them against its own wall clock), never sim time.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall = Clock(clock_type=ClockType.SYSTEM_TIME)
        self._pub = self.create_publisher(TeleopCommand, names.TELEOP, qos.of(names.TELEOP))
        # Signed with the operator's key (auth.key_file, else HOPPER_KEY, else the development
        # teleop key): the cycle drops an unsigned command.
        self._auth = NodeAuth(self, signs=True, checks=False, key_env=KEY_ENV)
        self.create_subscription(
            HopperState, names.HOPPER_STATE, self._on_state, qos.of(names.HOPPER_STATE)
        )
        self.create_subscription(
            BatteryState, names.BATTERY, self._on_battery, qos.of(names.BATTERY)
        )
        self.create_subscription(SolarState, names.SOLAR, self._on_solar, qos.of(names.SOLAR))
        self.create_subscription(
            TakeoffReport, names.TAKEOFF, self._on_takeoff, qos.of(names.TAKEOFF)
        )
        self.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self._on_diagnostics, qos.of(names.DIAGNOSTICS)
        )
        self._timer = self.create_timer(1.0 / rate, self._tick, clock=self._steady)
        self.quit = threading.Event()

    def now_s(self) -> float:
        """Steady seconds (keys, deadman, link freshness)."""
        return self._steady.now().nanoseconds * 1e-9

    # ----- operator -------------------------------------------------------------------------
    def press(self, key: str) -> None:
        """One key from any front end (thread-safe); ``q`` stops."""
        if key == "q":
            self.stop()
            return
        with self._lock:
            said = self._state.press(key, self.now_s())
            if said:
                self.note = said

    def stop(self) -> None:
        """Stop the command stream now: one last command with the deadman up, then nothing."""
        if self.quit.is_set():
            return
        self.quit.set()
        self._timer.cancel()
        with self._lock:
            out = self._state.let_go()
        self._publish(out)

    def rows(self) -> list[tuple[str, str, str]]:
        with self._lock:
            return screen_rows(self.view, self._state, self.now_s(), self.note)

    def _tick(self) -> None:
        if self.quit.is_set():
            return
        with self._lock:
            out = self._state.tick(self.now_s())
        if out is not None:
            self._publish(out)

    def _publish(self, out: TeleopOutput) -> None:
        msg = TeleopCommand(
            sequence=out.sequence,
            action=out.action,
            heading=out.heading_rad,
            charge_level=out.charge_level,
            deadman=out.deadman,
        )
        msg.header.stamp = self._wall.now().to_msg()
        msg.header.frame_id = self.source_id
        self._pub.publish(self._auth.sign(names.TELEOP, msg))

    # ----- robot ----------------------------------------------------------------------------
    def _on_state(self, msg: HopperState) -> None:
        with self._lock:
            self.view.on_state(
                self.now_s(),
                phase=msg.phase,
                charge_level=msg.charge_level,
                spring_energy_j=msg.spring_energy,
                heading_rad=msg.heading,
                pawl_engaged=msg.pawl_engaged,
                upright=msg.upright,
                hop_count=msg.hop_count,
                fault_code=msg.fault_code,
                fault_text=msg.fault_text,
            )

    def _on_battery(self, msg: BatteryState) -> None:
        with self._lock:
            self.view.on_battery(msg.percentage, msg.voltage)

    def _on_solar(self, msg: SolarState) -> None:
        with self._lock:
            self.view.on_solar(msg.power, msg.charging)

    def _on_takeoff(self, msg: TakeoffReport) -> None:
        source = _SOURCES.get(msg.source)
        if source is None:
            return
        with self._lock:
            self.view.on_takeoff(HopPrediction(msg.charge_level, msg.range, msg.apex, source))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.hardware_id != "cycle":
                continue
            values = {kv.key: kv.value for kv in status.values}
            try:
                count = int(values.get("refusals", "0"))
            except ValueError:
                count = 0
            with self._lock:
                self.view.on_refusals(count, values.get("last_refusal", ""))


# ----- the terminal -------------------------------------------------------------------------
_STYLES = {BAD: "bold white on red", WARN: "yellow"}


def _screen(node: TeleopNode) -> Any:
    table = Table.grid(padding=(0, 2))
    table.add_column(style="bold", no_wrap=True)
    table.add_column()
    for label, text, level in node.rows():
        table.add_row(label, Text(text, style=_STYLES.get(level, "")))
    return Group(
        Panel(table, title=f"hopper teleop  {node.source_id}", title_align="left"),
        Text(HELP, style="dim"),
    )


def run_terminal(node: TeleopNode, executor: SingleThreadedExecutor) -> None:
    """Draw at the command rate and read keys until ``q`` or the terminal is gone.

    One thread: the executor spins between key reads, so no callback races the screen. Every
    exit path (``q``, Ctrl-C, SIGHUP/SIGTERM, EOF or an I/O error on the terminal) ends in
    :meth:`TeleopNode.stop` and the terminal's saved mode.
    """
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)

    def hang_up(_signum: int, _frame: FrameType | None) -> None:
        node.quit.set()

    signal.signal(signal.SIGHUP, hang_up)
    signal.signal(signal.SIGTERM, hang_up)
    period = 0.1
    try:
        tty.setcbreak(fd)
        console = Console()
        with Live(_screen(node), console=console, screen=True, auto_refresh=False) as live:
            next_draw = 0.0
            while not node.quit.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.02)
                readable, _, _ = select.select([fd], [], [], 0.02)
                if readable:
                    data = os.read(fd, 64)
                    if not data:
                        break  # EOF: the terminal is gone
                    for ch in data.decode(errors="ignore"):
                        node.press(ch)
                now = node.now_s()
                if now >= next_draw and not node.quit.is_set():
                    live.update(_screen(node), refresh=True)
                    next_draw = now + period
    except OSError:
        pass  # the terminal went away under us: stop all the same
    finally:
        node.stop()
        executor.spin_once(timeout_sec=0.0)  # let the last command out
        with contextlib.suppress(OSError, termios.error):
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = TeleopNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if sys.stdin.isatty():
            run_terminal(node, executor)
        else:
            while rclpy.ok() and not node.quit.is_set():
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
