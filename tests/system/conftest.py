"""Process tier: tests start real processes and talk to them over DDS or pseudo-terminals."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from _procs import child

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rclpy
from _domains import claim, release
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

Spawn = Callable[..., subprocess.Popen[str]]
_next = itertools.count(1)


@pytest.fixture(autouse=True)
def own_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """A ROS domain per system test: processes a previous test left behind (or its DDS
    participants the graph still remembers for a lease period) cannot answer this one."""
    base = int(os.environ["HOPPER_TEST_DOMAIN_ID"])
    domain = claim(base + next(_next))
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    yield domain
    release(domain)  # (its processes are gone: the fixtures that started them ended first)


@pytest.fixture
def ros_context(own_domain: int) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, domain_id=own_domain)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context: Context) -> Iterator[SingleThreadedExecutor]:
    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        ex.shutdown()


@pytest.fixture
def spawn() -> Iterator[Spawn]:
    """Start a child process (same ROS domain, loopback discovery); stopped with SIGINT after."""
    children: list[subprocess.Popen[str]] = []

    def start(
        cmd: list[str], ready_line: str | None = None, timeout_s: float = 30.0
    ) -> subprocess.Popen[str]:
        proc = child(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=dict(os.environ),
        )
        children.append(proc)
        if ready_line is not None:
            deadline = time.monotonic() + timeout_s
            assert proc.stdout is not None
            while time.monotonic() < deadline:
                line = proc.stdout.readline()
                if not line and proc.poll() is not None:
                    raise RuntimeError(
                        f"{cmd[0]} exited with {proc.returncode} before {ready_line!r}"
                    )
                if ready_line in line:
                    return proc
            raise TimeoutError(f"{cmd} did not print {ready_line!r} within {timeout_s} s")
        return proc

    yield start
    for proc in children:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
