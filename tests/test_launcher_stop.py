"""The launcher's stop: a node that ignores SIGINT prints its stacks before its SIGTERM.

Real child processes (no ROS graph needed): one registers hopper_ros.runner's stack signal as
every node's main does, ignores SIGINT and sits in a function of its own; one stops on SIGINT.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path

import pytest

from hopper_bringup import launcher

STUCK = """
import signal, sys, time
from hopper_ros.runner import dump_stacks_on_signal
dump_stacks_on_signal()
signal.signal(signal.SIGINT, signal.SIG_IGN)

def stuck_in_shutdown():
    print("ready", flush=True)
    while True:
        time.sleep(1.0)

stuck_in_shutdown()
"""
FINE = """
import time
print("ready", flush=True)
try:
    while True:
        time.sleep(1.0)
except KeyboardInterrupt:
    pass
"""


def child(code: str, out: Path) -> subprocess.Popen[bytes]:
    f = out.open("wb")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=f, stderr=subprocess.STDOUT)
    f.close()
    return p


def wait_ready(out: Path, p: subprocess.Popen[bytes]) -> None:
    while b"ready" not in out.read_bytes():
        assert p.poll() is None, out.read_text()
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=0.05)


def test_a_node_that_ignores_sigint_prints_its_stacks_then_is_terminated(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    stuck_out, fine_out = tmp_path / "stuck.log", tmp_path / "fine.log"
    stuck, fine = child(STUCK, stuck_out), child(FINE, fine_out)
    wait_ready(stuck_out, stuck)
    wait_ready(fine_out, fine)
    rc = launcher._stop_children({"fine": fine, "stuck": stuck}, nodes=True)
    said = capsys.readouterr().out
    assert fine.returncode == 0
    assert stuck.returncode == -15 and rc == -15
    assert "stuck ignored SIGINT for 5.0 s (its threads' stacks are in its output above)" in said
    stacks = stuck_out.read_text()
    assert "most recent call first" in stacks and "in stuck_in_shutdown" in stacks, stacks
    # The suite sets HOPPER_NATIVE_STACKS=1 (tests/conftest.py): gdb's frames follow.
    assert "stuck's native stacks:" in said
    assert "Thread 1 " in said or "gdb is not installed" in said, said


def test_a_process_that_is_not_a_node_is_not_sent_the_stacks_signal(tmp_path: Path) -> None:
    # An auxiliary process (an emulator's own main) may not handle the signal: it would die of
    # it. It gets SIGTERM straight away.
    out = tmp_path / "aux.log"
    code = STUCK.replace("dump_stacks_on_signal()\n", "", 1)
    p = child(code, out)
    wait_ready(out, p)
    assert launcher._stop_children({"aux": p}) == -15
    assert "most recent call first" not in out.read_text()
