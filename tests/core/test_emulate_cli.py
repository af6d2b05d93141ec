"""``hopper-emulate`` as a process: prints the pty path first, then serves until stopped."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hopper_core.cli import emulate
from hopper_core.cli.realtime import SystemClock
from hopper_core.protocol import cds5500 as p
from hopper_core.protocol import hopperlink as hl
from hopper_core.transport import SerialTransport, read_exact


def _start(*args: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "hopper_core.cli.emulate", *args],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    return proc, proc.stdout.readline().strip()


def _stop(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


def test_servo_bus_process(tmp_path: Path) -> None:
    proc, path = _start("servo-bus", "--ids", "1,2,3,4", "--baud", "115200")
    try:
        assert path.startswith("/dev/")
        clock = SystemClock()
        with SerialTransport(path, 115200, clock) as t:
            t.write(p.ping(4))
            assert read_exact(t, 6, clock, 1.0) == p.status(4)
            t0 = time.monotonic()
            for _ in range(20):
                t.write(p.read(1, 36, 6))
                read_exact(t, 12, clock, 1.0)
            per = (time.monotonic() - t0) / 20
            wire = 20 * 10 / 117647 + 500e-6
            assert per >= wire * 0.95  # byte timing at the baud (no faster than the wire)
    finally:
        _stop(proc)


def test_board_process_with_link(tmp_path: Path) -> None:
    link = tmp_path / "board"
    proc, path = _start("board", "--link", str(link))
    try:
        assert path == str(link)
        clock = SystemClock()
        with SerialTransport(path, 115200, clock) as t:
            t.write(hl.encode_frame(hl.Frame(hl.MsgType.HELLO, 1, hl.hello())))
            parser = hl.FrameParser()
            frames: list[hl.Frame] = []
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline and not any(
                f.type == hl.MsgType.SENSOR_REPORT for f in frames
            ):
                frames += parser.feed(t.read(256, 0.1))
            assert frames[0].type == hl.MsgType.HELLO_REPLY
            assert any(f.type == hl.MsgType.SENSOR_REPORT for f in frames)
    finally:
        _stop(proc)


def test_bad_arguments_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        emulate.main(["servo-bus", "--ids", "1,1"])
    with pytest.raises(SystemExit):
        emulate.main(["servo-bus", "--byte-loss", "2"])
