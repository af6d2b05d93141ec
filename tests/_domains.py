"""ROS domains claimed with a file lock, so concurrent test runs on one machine never share one.

A domain id alone (from the pid, say) spreads runs but does not separate them: two runs (a CI
clone beside a developer's tree, or a helper's worktree) that walk through per-test domains
meet in the same domain sooner or later, and then one run's simulator answers the other's cycle.
Here a domain belongs to whoever holds ``<tmp>/hopper-ros-domains/<id>.lock`` (``flock``; the
kernel drops it when the holder dies, so a killed run leaks nothing). ``scripts/ros_env.sh``
claims the run's domain the same way for `make run` and the benchmarks.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

#: Where the locks live: one directory for every checkout on the machine.
LOCK_DIR = Path(tempfile.gettempdir()) / "hopper-ros-domains"
#: Domain ids handed out (1..100 are valid with Fast DDS's default port mapping on any host).
LOW, HIGH = 1, 100

_held: dict[int, int] = {}


def claim(preferred: int) -> int:
    """A free domain, the first at or after ``preferred`` (wrapping); held until :func:`release`
    or the end of the process."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    span = HIGH - LOW + 1
    for k in range(span):
        domain = LOW + (preferred - LOW + k) % span
        if domain in _held:
            continue
        fd = os.open(LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        os.set_inheritable(fd, False)
        _held[domain] = fd
        return domain
    raise RuntimeError(f"every ROS domain {LOW}..{HIGH} is claimed (locks in {LOCK_DIR})")


def release(domain: int) -> None:
    """Give ``domain`` back (its processes must be gone first)."""
    fd = _held.pop(domain, None)
    if fd is not None:
        os.close(fd)


def held() -> list[int]:
    """The domains this process holds."""
    return sorted(_held)
