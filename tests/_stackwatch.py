"""The native stacks of a test process stuck past its watchdog's limit (gdb, from outside).

tests/conftest.py ends a test still running after its hard limit with faulthandler, which
prints every thread's Python stack. A process stuck inside a C++ library (a DDS destructor, a
mutex) shows only where Python last was, which says little (the clean-clone runs' stuck
worker showed a YAML parser). This helper runs beside each pytest process, started by it: it
reads the running test's deadline from a small file the process rewrites at every test, and
shortly before the deadline it attaches gdb and prints every thread's native stack to the
stream the faulthandler dump goes to. It does nothing else, and it leaves when its parent is
gone.

Usage (by conftest only): ``python _stackwatch.py PID STATE_FILE FD``; the state file holds
``DEADLINE NODEID`` (time.monotonic of the machine, 0 when no test runs).
"""

from __future__ import annotations

import os
import sys
import time

from hopper_ros.stacks import native_stacks

#: How long before the hard limit the stacks are taken, s (gdb needs a few seconds to attach).
LEAD_S = 45.0
#: How often the state file is read, s.
POLL_S = 2.0


def main(argv: list[str]) -> int:
    pid, path, fd = int(argv[0]), argv[1], int(argv[2])
    dumped = ""
    while os.getppid() == pid:
        time.sleep(POLL_S)
        try:
            with open(path, encoding="utf-8") as f:
                deadline_text, _, nodeid = f.read().partition(" ")
            deadline = float(deadline_text)
        except (OSError, ValueError):
            continue
        key = f"{deadline_text} {nodeid}"
        if deadline > 0 and time.monotonic() > deadline - LEAD_S and key != dumped:
            dumped = key
            text = (
                f"\n+++ {nodeid.strip()} is near its hard limit: native stacks of pid {pid} "
                f"+++\n{native_stacks(pid)}+++ end of native stacks +++\n"
            )
            os.write(fd, text.encode("utf-8", "replace"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
