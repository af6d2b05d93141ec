"""Signing in tests: the session's development keys (tests/conftest.py makes them and names the
directory in HOPPER_AUTH_DIR, which every node of a test reads, in-process or in a process).

``sign(msg, interface)`` signs a request, goal or stream message as the operator (or as
``key="node"`` for a stream a test stands in for), for the root namespace unless told. One
signer per key and namespace in a test process, so its counters only grow; a request signer
rereads its counter record each time (block 1), so a ``hopper`` command run by the same test
with the same key never leaves it behind.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from hopper_core.auth import Signer
from hopper_core.auth.receiver import AUTH_DIR_ENV, signer_for

_SIGNERS: dict[tuple[str, str], Signer] = {}


def auth_dir() -> Path:
    return Path(os.environ[AUTH_DIR_ENV])


def key_path(key: str = "operator") -> Path:
    """The development key file ``key`` (operator, teleop, mission, observer, node, or a node's
    name)."""
    return auth_dir() / f"{key}.yaml"


def signer(key: str = "operator", namespace: str = "/") -> Signer:
    cached = _SIGNERS.get((key, namespace))
    if cached is None:
        block = 256 if key == "node" else 1
        record = auth_dir() / f"test-{key}-{os.getpid()}.next.json" if key == "node" else None
        cached = signer_for(key_path(key), record, namespace, time.time, block=block)
        _SIGNERS[key, namespace] = cached
    return cached


def sign(msg: Any, interface: str, key: str = "operator", namespace: str = "/") -> Any:
    """``msg`` with its ``auth`` filled in (every other field set first); returns it."""
    from hopper_ros.auth import sign_into

    return sign_into(signer(key, namespace), interface, msg)


class Signed:
    """A publisher whose every message is signed first (a test standing in for a node)."""

    def __init__(self, publisher: Any, interface: str, key: str = "node") -> None:
        self.publisher = publisher
        self.interface = interface
        self.key = key

    def publish(self, msg: Any) -> None:
        self.publisher.publish(sign(msg, self.interface, key=self.key))

    def get_subscription_count(self) -> int:
        return int(self.publisher.get_subscription_count())


def signed(publisher: Any, interface: str, key: str = "node") -> Signed:
    return Signed(publisher, interface, key)
