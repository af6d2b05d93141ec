"""``hopper commission`` as an operator runs it: its own process, a real pty, the emulated
mis-set bus in another process (``hopper_core.commission.emulated``, which reads the rate the
host opened the port at). No ROS. The reply allowance is wide (``--latency-ms 10``) so a
loaded machine delays, never fails, the answers: the result, not the timing, is checked."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator

import pytest
from _procs import child


@pytest.fixture
def bus_port() -> Iterator[str]:
    cmd = [sys.executable, "-m", "hopper_core.commission.emulated"]
    for spec in ("3@57600:0", "1@1000000", "1@1000000"):
        cmd += ["--servo", spec]
    proc = child(cmd, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        yield proc.stdout.readline().strip()
    finally:
        proc.terminate()
        proc.wait(timeout=5)


def commission(port: str, *argv: str) -> tuple[int, dict[str, object]]:
    cmd = [sys.executable, "-m", "hopper_tools.commission", *argv]
    cmd += ["--port", port, "--json", "--latency-ms", "10"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    return done.returncode, json.loads(done.stdout)


def test_scan_then_set_baud_over_a_pty(bus_port: str) -> None:
    scan_args = ("scan", "--baud", "1000000", "--baud", "57600", "--ids", "0-5")
    code, data = commission(bus_port, *scan_args)
    servos = data["servos"]
    assert isinstance(servos, list)
    assert [(s["id"], s["baud"], s["several"]) for s in servos] == [
        (1, 1_000_000, True),
        (3, 57_600, False),
    ]
    assert code == 8  # HARDWARE_FAULT: two servos on id 1
    code, data = commission(bus_port, "set-baud", "3", "1000000", "--baud", "57600")
    assert code == 0, data
    after = data["after"]
    assert isinstance(after, dict) and after["baud"] == 1_000_000
    code, data = commission(bus_port, *scan_args)
    servos = data["servos"]
    assert isinstance(servos, list)
    assert [(s["id"], s["baud"]) for s in servos] == [(1, 1_000_000), (3, 1_000_000)]
