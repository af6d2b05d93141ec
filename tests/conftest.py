"""Test-run isolation shared by every tier.

DDS discovery stays on loopback and every pytest run gets a ROS domain of its own, set here
before anything imports rclpy, so tests never hear (or talk to) another run or the LAN.
"""

from __future__ import annotations

import atexit
import faulthandler
import os
import secrets
import shutil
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

# The run's development keys (docs/authorisation.md): every node of a test, in this process or
# one it starts, checks and signs with them; tests sign what they send with tests/_auth.py.
_auth_dir = tempfile.mkdtemp(prefix="hopper-test-auth-")
atexit.register(shutil.rmtree, _auth_dir, ignore_errors=True)
os.environ["HOPPER_AUTH_DIR"] = _auth_dir
os.environ.pop("HOPPER_KEY", None)
from hopper_core.auth.receiver import provision_dev  # noqa: E402

provision_dev(_auth_dir, time.time(), secrets.token_bytes)


def pytest_collection_modifyitems(items: list[Any]) -> None:
    """Tier markers from the folder, so `-m "not system"` selects the quick tiers."""
    for item in items:
        parts = Path(str(item.fspath)).relative_to(ROOT / "tests").parts
        if parts[0] == "nodes":
            item.add_marker(pytest.mark.ros)
        elif parts[0] == "system":
            item.add_marker(pytest.mark.system)


#: A test still running this long after its start (s) is stuck where pytest-timeout's signal
#: cannot reach it (inside the DDS library, holding the interpreter): every thread's stack is
#: printed and the process ends, so the run reports it (with xdist: that worker is replaced and
#: the rest of the suite runs) instead of waiting for CI's own limit.
HARD_LIMIT_S = 420.0


def hard_limit_s(item: Any) -> float:
    """The watchdog's limit for ``item``: HARD_LIMIT_S, or past the test's own timeout marker
    (the fault matrix's 900 s) by a minute, so pytest-timeout speaks first where it can."""
    marker = item.get_closest_marker("timeout")
    own = float(marker.args[0]) if marker is not None and marker.args else 0.0
    return max(HARD_LIMIT_S, own + 60.0)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: Any, nextitem: Any) -> Iterator[None]:
    # pytest's own copy of stderr (the test's is captured): the dump must outlive the process.
    from _pytest.faulthandler import fault_handler_stderr_fd_key

    fd = item.config.stash.get(fault_handler_stderr_fd_key, None)
    faulthandler.dump_traceback_later(
        hard_limit_s(item), exit=True, file=fd if fd is not None else 2
    )
    try:
        return (yield)
    finally:
        faulthandler.cancel_dump_traceback_later()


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
