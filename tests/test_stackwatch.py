"""tests/_stackwatch.py prints a stuck process's native stacks before its deadline.

A real target process: it starts the watcher as tests/conftest.py does, writes a deadline that
is already within the watcher's lead, and then blocks in a C call (time.sleep). The dump it
wrote through the inherited pipe is read back.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import _stackwatch
import pytest

from hopper_ros import stacks

WATCH = Path(__file__).with_name("_stackwatch.py")

TARGET = """
import os, subprocess, sys, time
fd, path = int(sys.argv[1]), sys.argv[2]
with open(path, "w") as f:
    f.write(f"{time.monotonic() + float(sys.argv[3])!r} tests/x.py::test_stuck")
watch = subprocess.Popen([sys.executable, sys.argv[4], str(os.getpid()), path, str(fd)],
                         pass_fds=(fd,))
time.sleep(float(sys.argv[5]))
watch.kill()
"""


def test_a_test_near_its_limit_gets_its_native_stacks_printed(tmp_path: Path) -> None:
    r, w = os.pipe()
    # Stuck long enough for gdb to attach and print; the deadline is inside the lead already.
    target = subprocess.Popen(
        [sys.executable, "-c", TARGET, str(w), str(tmp_path / "deadline"),
         str(_stackwatch.LEAD_S - 1.0), str(WATCH), "120"],
        pass_fds=(w,),
    )  # fmt: skip
    os.close(w)
    text = b""
    with os.fdopen(r, "rb") as pipe:
        while b"end of native stacks" not in text:
            chunk = pipe.read1(65536)
            if not chunk:
                break
            text += chunk
    target.kill()
    target.wait()
    out = text.decode()
    assert "tests/x.py::test_stuck is near its hard limit" in out, out
    assert f"native stacks of pid {target.pid}" in out
    if shutil.which("gdb") is None:
        assert "gdb is not installed" in out
    else:
        # Every thread, with its native frames: the main thread is in the C sleep.
        assert "Thread 1 " in out and "#0 " in out, out
        assert "sleep" in out, out


def test_without_gdb_the_dump_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stacks.shutil, "which", lambda _name: None)
    assert "gdb is not installed" in stacks.native_stacks(os.getpid())
