"""hopper_core.auth.receiver: one node's guard (where its keys are, what it accepts, what it
refused, its diagnostics) and the development key directory. No ROS; a manual clock."""

from __future__ import annotations

import os
import random
import stat
from pathlib import Path

import pytest

from hopper_core.auth import AuthConfig, AuthError, Role, Struct, load_key
from hopper_core.auth.canonical import Primitive
from hopper_core.auth.receiver import (
    DEV_KEYS,
    RECENT_REFUSAL_S,
    NodeGuard,
    provision_dev,
    resolve_paths,
    signer_for,
)
from hopper_core.errors import ConfigError

T0 = 1_800_000_000.0
SCHEMA = Struct("hopper_msgs/Charge_Request", (("charge_level", Primitive("double")),))


class Clock:
    def __init__(self) -> None:
        self.t = T0

    def __call__(self) -> float:
        return self.t


def _random_bytes(seed: int = 1) -> object:
    rng = random.Random(seed)
    return lambda n: bytes(rng.getrandbits(8) for _ in range(n))


@pytest.fixture
def keys(tmp_path: Path) -> Path:
    d = tmp_path / "auth"
    written = provision_dev(d, T0, _random_bytes())  # type: ignore[arg-type]
    assert set(written) == {f"{stem}.yaml" for stem in DEV_KEYS} | {"table.yaml"}
    return d


def test_the_development_directory_is_private_and_made_once(keys: Path) -> None:
    assert stat.S_IMODE(keys.stat().st_mode) == 0o700
    for path in keys.glob("*.yaml"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert provision_dev(keys, T0, _random_bytes(2)) == []  # there: left as it is
    assert load_key(keys / "operator.yaml").role is Role.OPERATOR
    assert load_key(keys / "cycle.yaml").role is Role.NODE


def test_paths_come_from_the_config_first_then_the_directory(keys: Path) -> None:
    p = resolve_paths(AuthConfig(), "cycle", str(keys))
    assert (p.key_table, p.key_file) == (str(keys / "table.yaml"), str(keys / "cycle.yaml"))
    assert resolve_paths(AuthConfig(), "recorder", str(keys)).key_file == str(keys / "node.yaml")
    own = resolve_paths(AuthConfig(key_table="~/t.yaml"), "cycle", str(keys))
    assert own.key_table == os.path.expanduser("~/t.yaml")
    assert resolve_paths(AuthConfig(), "cycle", "").key_table == ""


def test_a_node_that_must_check_refuses_to_start_without_a_table() -> None:
    with pytest.raises(ConfigError, match="HOPPER_AUTH_DIR"):
        NodeGuard(AuthConfig(), "cycle", "/", Clock())
    NodeGuard(AuthConfig(), "teleop", "/", Clock(), checks=False)  # only signs: no table
    off = NodeGuard(AuthConfig(required=False), "cycle", "/", Clock(), signs=True)
    assert off.signer is None and off.check_request("hopper/charge", SCHEMA, {}, None) is None


def test_refusals_are_counted_by_interface_and_check_and_said_once(keys: Path) -> None:
    clock = Clock()
    guard = NodeGuard(AuthConfig(), "cycle", "/", clock, auth_dir=str(keys))
    operator = signer_for(keys / "operator.yaml", None, "/", clock)
    request = {"charge_level": 0.5}
    good = operator.sign("hopper/charge", SCHEMA, request)
    assert guard.check_request("hopper/charge", SCHEMA, request, good) is not None
    for _ in range(3):
        with pytest.raises(AuthError) as e:
            guard.check_request("hopper/charge", SCHEMA, request, good)
        first = guard.first_of_its_cause("hopper/charge", e.value)
    assert not first and guard.refused["hopper/charge: replay"] == 3
    assert "replay" in guard.last_refusal
    level, values = guard.diagnostics()
    assert level == "warn" and values["auth refused replay"] == "3"
    assert values["auth accepted"] == "1"
    clock.t += RECENT_REFUSAL_S + 1.0
    assert guard.diagnostics()[0] == "ok"


def test_a_table_that_does_not_load_keeps_the_old_one_and_says_so_once(keys: Path) -> None:
    guard = NodeGuard(AuthConfig(), "cycle", "/", Clock(), auth_dir=str(keys))
    assert guard.reload() is None
    table = keys / "table.yaml"
    table.write_text(table.read_text() + "\n  - broken\n")
    said = guard.reload()
    assert said is not None and said[0] == "error" and "the old one stays" in said[1]
    assert guard.reload() is None  # once
    assert guard.diagnostics()[0] == "error"
    assert guard.keys is not None and "dev-operator" in guard.keys


def test_a_stream_has_its_own_window_wider_than_a_requests(keys: Path) -> None:
    """A board/state held 5 s by a starved executor is still the board link's (the stream
    window, 10 s by default); a request 5 s old is refused (2 s); past the stream window, a
    stream message is refused too."""
    clock = Clock()
    config = AuthConfig()
    assert config.stream_window_s > config.window_s
    guard = NodeGuard(config, "cycle", "/", clock, auth_dir=str(keys))
    sent_at = Clock()
    node = signer_for(keys / "node.yaml", None, "/", sent_at)
    operator = signer_for(keys / "operator.yaml", None, "/", sent_at)
    request = {"charge_level": 0.5}
    stream = node.sign("board/state", SCHEMA, request)
    asked = operator.sign("hopper/charge", SCHEMA, request)
    clock.t = T0 + 5.0
    assert guard.check_stream("board/state", SCHEMA, request, stream) is not None
    with pytest.raises(AuthError) as e:
        guard.check_request("hopper/charge", SCHEMA, request, asked)
    assert e.value.check.value == "stamp" and "+-2 s" in str(e.value)
    late = node.sign("board/state", SCHEMA, request)
    clock.t = T0 + config.stream_window_s + 0.5
    with pytest.raises(AuthError) as e:
        guard.check_stream("board/state", SCHEMA, request, late)
    assert e.value.check.value == "stamp" and f"+-{config.stream_window_s:g} s" in str(e.value)
