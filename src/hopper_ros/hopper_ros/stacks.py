"""Where a stuck process is: its threads' Python stacks on a signal, its native stacks by gdb.

Every node's main (hopper_ros.runner.run, the wire simulator's) registers :data:`STACKS_SIGNAL`
with faulthandler, which prints every thread's Python stack from a C signal handler: it needs
neither the interpreter lock nor the main thread, so a process stuck in native code answers
too. The launcher sends it to a node that ignored SIGINT, before its SIGTERM.

:func:`native_stacks` attaches gdb (Debian's, when installed) and returns every thread's native
frames: where in the DDS library or rclpy a thread waits, which the Python stack cannot say.
The launcher adds them when ``HOPPER_NATIVE_STACKS=1`` (the test suite sets it); the suite's
watchdog (tests/_stackwatch.py) prints them for a test near its hard limit.
"""

from __future__ import annotations

import faulthandler
import os
import shutil
import signal
import subprocess

#: The signal on which a node's process prints every thread's Python stack to its stderr.
STACKS_SIGNAL = signal.SIGUSR1
#: Set to 1: the launcher adds a stuck node's native stacks (gdb) to its output.
NATIVE_STACKS_ENV = "HOPPER_NATIVE_STACKS"
#: gdb's limit, s: attaching and walking every thread of a ROS process takes a few seconds.
GDB_TIMEOUT_S = 90.0


def dump_stacks_on_signal() -> None:
    """From now on, :data:`STACKS_SIGNAL` prints this process's stacks to its standard error
    descriptor (fd 2, whatever ``sys.stderr`` is at the time: a captured one has no fd)."""
    faulthandler.register(STACKS_SIGNAL, file=2, all_threads=True)


def native_stacks_wanted() -> bool:
    return os.environ.get(NATIVE_STACKS_ENV, "") == "1"


def native_stacks(pid: int) -> str:
    """Every thread's native frames in process ``pid`` (gdb), or a line saying why not."""
    gdb = shutil.which("gdb")
    if gdb is None:
        return "(gdb is not installed: no native stacks)\n"
    cmd = [gdb, "-p", str(pid), "-batch", "-nx", "-ex", "set pagination off",
           "-ex", "thread apply all bt 40"]  # fmt: skip
    try:
        out = subprocess.run(
            cmd, capture_output=True, text=True, timeout=GDB_TIMEOUT_S, check=False
        )
    except subprocess.TimeoutExpired:
        return f"(gdb did not finish within {GDB_TIMEOUT_S:.0f} s)\n"
    keep = [
        line
        for line in out.stdout.splitlines()
        if line.startswith(("Thread ", "#")) or not line.strip()
    ]
    if not any(line.startswith("Thread ") for line in keep):
        return f"(gdb could not read pid {pid}: {out.stderr.strip()[-300:]})\n"
    return "\n".join(keep) + "\n"
