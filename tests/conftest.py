"""Test-run isolation shared by every tier.

DDS discovery stays on loopback and every pytest run gets a ROS domain of its own, set here
before anything imports rclpy, so tests never hear (or talk to) another run or the LAN.
"""

from __future__ import annotations

import atexit
import faulthandler
import gc
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import _domains  # noqa: E402

# The run's domain: claimed (a lock no concurrent run can take), the pid spreading the start.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["HOPPER_TEST_DOMAIN_ID"] = str(_domains.claim(1 + os.getpid() % 100))
os.environ["ROS_DOMAIN_ID"] = os.environ["HOPPER_TEST_DOMAIN_ID"]
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MPLBACKEND", "Agg")
# A stack's node that ignores SIGINT gets its native stacks in the launcher's output too.
from hopper_ros.stacks import NATIVE_STACKS_ENV  # noqa: E402

os.environ[NATIVE_STACKS_ENV] = "1"

# The run's development keys (docs/authorisation.md): every node of a test, in this process or
# one it starts, checks and signs with them; tests sign what they send with tests/_auth.py.
_auth_dir = tempfile.mkdtemp(prefix="hopper-test-auth-")
atexit.register(shutil.rmtree, _auth_dir, ignore_errors=True)
os.environ["HOPPER_AUTH_DIR"] = _auth_dir
os.environ.pop("HOPPER_KEY", None)
from hopper_core.auth.receiver import provision_dev  # noqa: E402

provision_dev(_auth_dir, time.time(), secrets.token_bytes)


def pytest_xdist_make_scheduler(config: Any, log: Any) -> Any:
    """``--dist loadgroup`` with a crashed worker's work handed on (tests/_xdist_sched.py:
    xdist's own deadlocks the run after it replaces a worker)."""
    if config.getvalue("dist") != "loadgroup":
        return None
    from _xdist_sched import CrashSafeLoadGroup

    return CrashSafeLoadGroup(config, log)


def pytest_collection_modifyitems(items: list[Any]) -> None:
    """Tier markers from the folder, so `-m "not system"` selects the quick tiers."""
    for item in items:
        parts = Path(str(item.fspath)).relative_to(ROOT / "tests").parts
        if parts[0] == "nodes":
            item.add_marker(pytest.mark.ros)
        elif parts[0] == "system":
            item.add_marker(pytest.mark.system)


#: A test still running this long after its start (s) is stuck where pytest-timeout's signal
#: cannot reach it (inside the DDS library, holding the interpreter): every thread's native
#: stack (tests/_stackwatch.py, shortly before) and Python stack are printed and the process
#: ends, so the run reports it (with xdist: that worker is replaced, the test counts as failed
#: and the rest of the suite runs: tests/_xdist_sched.py) instead of waiting for CI's own limit.
HARD_LIMIT_S = 420.0


def hard_limit_s(item: Any) -> float:
    """The watchdog's limit for ``item``: HARD_LIMIT_S, or past the test's own timeout marker
    (the fault matrix's 900 s) by a minute, so pytest-timeout speaks first where it can."""
    marker = item.get_closest_marker("timeout")
    own = float(marker.args[0]) if marker is not None and marker.args else 0.0
    return max(HARD_LIMIT_S, own + 60.0)


class StackWatch:
    """tests/_stackwatch.py beside this process: the running test's deadline in a file it
    reads, so that a test stuck in native code gets its native stacks printed before the
    watchdog ends it."""

    def __init__(self, fd: int) -> None:
        self.path = Path(tempfile.mkdtemp(prefix="hopper-stackwatch-")) / "deadline"
        self.write(0.0, "")
        self.proc = subprocess.Popen(
            [sys.executable, str(ROOT / "tests" / "_stackwatch.py"), str(os.getpid()),
             str(self.path), str(fd)],
            pass_fds=(fd,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        )  # fmt: skip
        atexit.register(self.close)

    def write(self, deadline: float, nodeid: str) -> None:
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(f"{deadline!r} {nodeid}", encoding="utf-8")
        tmp.replace(self.path)

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()
        shutil.rmtree(self.path.parent, ignore_errors=True)


_watch: list[StackWatch] = []


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: Any, nextitem: Any) -> Iterator[None]:
    # pytest's own copy of stderr (the test's is captured): the dump must outlive the process.
    from _pytest.faulthandler import fault_handler_stderr_fd_key

    fd = item.config.stash.get(fault_handler_stderr_fd_key, None)
    out = fd if fd is not None else 2
    if not _watch:
        _watch.append(StackWatch(out))
    limit = hard_limit_s(item)
    _watch[0].write(time.monotonic() + limit, item.nodeid)
    faulthandler.dump_traceback_later(limit, exit=True, file=out)
    try:
        return (yield)
    finally:
        if Path(str(item.fspath)).relative_to(ROOT / "tests").parts[0] != "core":
            # A test's ROS objects are freed here, under its watchdog, not by a collection
            # that happens to run inside the next test (both stuck workers of the clean-clone
            # runs were inside such a collection: a YAML parser allocating, in-process nodes
            # freed by it).
            gc.collect()
        faulthandler.cancel_dump_traceback_later()
        _watch[0].write(0.0, "")


# ----- in-process ROS fixtures (node and firmware tiers; the system tier has its own) ---------
@pytest.fixture
def ros_context() -> Any:
    """An rclpy context of its own for one test (rclpy imported here: the core tier needs none)."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context: Any) -> Any:
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        ex.shutdown()
