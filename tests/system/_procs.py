"""Processes as /proc shows them: alive or not, children of a pid (system-tier helpers)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

from hopper_bringup.launcher import _die_with_launcher as die_with


def _proc_stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) of ``pid``, or None when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


def alive(pid: int) -> bool:
    stat = _proc_stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")


def children_of(pid: int) -> dict[int, str]:
    """Live children of ``pid``: pid -> command line."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        stat = _proc_stat(int(entry.name))
        if stat is None or stat[1] != pid or stat[0] in ("Z", "X"):
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        found[int(entry.name)] = cmdline
    return found


def child(argv: list[str], **kwargs: Any) -> subprocess.Popen[Any]:
    """A process of this test that the kernel kills if the test process dies: the hard
    watchdog's exit (tests/conftest.py) runs no teardown, and a stack left running would load
    the rest of the suite (one did, for 40 minutes). The launcher's own children die with it."""
    return subprocess.Popen(argv, preexec_fn=die_with(os.getpid()), **kwargs)  # noqa: PLW1509
