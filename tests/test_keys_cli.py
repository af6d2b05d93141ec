"""``hopper keys``: new, list, revoke, rotate on files of a test's own; modes 0600, no secret
printed, ids never reused, the refusals with their code (no ROS graph)."""

from __future__ import annotations

import datetime as dt
import json
import stat
from pathlib import Path
from typing import Any

import pytest

from hopper_core.auth.keys import KeyStore, Role, load_key
from hopper_core.cycle.machine import ErrorCode
from hopper_tools import keys
from hopper_tools.cli import build_parser
from hopper_tools.common import Out

#: 2026-12-23 12:00 UTC, seconds since the epoch.
NOON = dt.datetime(2026, 12, 23, 12, tzinfo=dt.UTC).timestamp()


class Rng:
    """A CSPRNG stand-in whose bytes a test knows (so it can look for them in the output)."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self, size: int) -> bytes:
        self.n += 1
        return bytes([self.n]) * size


def hopper_keys(
    argv: list[str], capsys: pytest.CaptureFixture[str], rng: Rng, now: float = NOON
) -> tuple[int, dict[str, Any], str]:
    args = build_parser().parse_args(["--json", "keys", *argv])
    code = keys.run(args, Out(True), now_s=lambda: now, random_bytes=rng)
    printed = capsys.readouterr()
    return code, json.loads(printed.out.strip().splitlines()[-1]), printed.out + printed.err


def test_new_list_revoke_rotate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng, table = Rng(), tmp_path / "robot" / "table.yaml"
    alice = tmp_path / "alice.yaml"
    code, said, text = hopper_keys(
        [
            "new",
            "--id",
            "alice-a",
            "--who",
            "Alice",
            "--days",
            "10",
            "--out",
            str(alice),
            "--table",
            str(table),
        ],
        capsys,
        rng,
    )
    assert code == 0 and said["not_after"] == "2027-01-02" and said["role"] == "operator"
    assert bytes([1] * 32).hex() not in text  # the secret is in the files, never on screen
    for path in (alice, table):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert load_key(alice).secret == KeyStore.load(table).get("alice-a").secret  # type: ignore[union-attr]

    code, said, _ = hopper_keys(
        [
            "new",
            "--id",
            "cycle",
            "--who",
            "the cycle node",
            "--role",
            "node",
            "--out",
            str(tmp_path / "cycle.yaml"),
            "--table",
            str(table),
        ],
        capsys,
        rng,
    )
    assert code == 0
    code, said, _ = hopper_keys(["list", str(table), "--soon", "14"], capsys, rng)
    by_id = {k["key_id"]: k for k in said["keys"]}
    assert by_id["alice-a"]["lapses_soon"] and not by_id["cycle"]["lapses_soon"]
    assert by_id["cycle"]["role"] == Role.NODE.value

    # Rotate: the new key has the old one's holder and role; the old is revoked, not dropped.
    code, said, _ = hopper_keys(
        [
            "rotate",
            "alice-a",
            "--id",
            "alice-b",
            "--out",
            str(tmp_path / "alice-b.yaml"),
            "--table",
            str(table),
        ],
        capsys,
        rng,
    )
    assert code == 0 and said["who"] == "Alice" and said["role"] == "operator"
    store = KeyStore.load(table)
    assert store.get("alice-a").revoked and not store.get("alice-b").revoked  # type: ignore[union-attr]

    code, said, _ = hopper_keys(["revoke", "cycle", "--table", str(table)], capsys, rng)
    assert code == 0 and KeyStore.load(table).get("cycle").revoked  # type: ignore[union-attr]

    # Past the last valid day the list says so.
    later = NOON + 11 * 86400.0
    code, said, _ = hopper_keys(["list", str(table)], capsys, rng, now=later)
    assert {k["key_id"]: k["expired"] for k in said["keys"]}["alice-a"]


def test_refusals_say_why_and_change_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng, table = Rng(), tmp_path / "table.yaml"
    new = ["new", "--id", "bob", "--who", "Bob", "--table", str(table)]
    assert hopper_keys([*new, "--out", str(tmp_path / "bob.yaml")], capsys, rng)[0] == 0
    before = table.read_bytes()
    code, said, _ = hopper_keys([*new, "--out", str(tmp_path / "bob2.yaml")], capsys, rng)
    assert code == ErrorCode.INVALID_ARGUMENT and "exists" in said["error_msg"]  # id reused
    code, said, _ = hopper_keys(["revoke", "nobody", "--table", str(table)], capsys, rng)
    assert code == ErrorCode.INVALID_ARGUMENT and "no key nobody" in said["error_msg"]
    code, said, _ = hopper_keys(
        ["rotate", "nobody", "--id", "x", "--table", str(table)], capsys, rng
    )
    assert code == ErrorCode.INVALID_ARGUMENT and "no key nobody" in said["error_msg"]
    code, said, _ = hopper_keys(
        ["new", "--id", "c", "--who", "C", "--days", "0", "--table", str(table)], capsys, rng
    )
    assert code == ErrorCode.INVALID_ARGUMENT and "at least one day" in said["error_msg"]
    assert table.read_bytes() == before
    table.chmod(0o644)  # a table others may read is refused, as ssh refuses such a key
    code, said, _ = hopper_keys(["list", str(table)], capsys, rng)
    assert (
        code == ErrorCode.INVALID_ARGUMENT and "mode 0644 lets others read it" in said["error_msg"]
    )


ROBOT_YAML = Path(__file__).resolve().parents[1] / "hopper_bringup" / "config" / "robot.yaml"


def test_robot_makes_the_node_keys_its_parameter_file_names_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``hopper keys robot`` reads the robot's own parameter file (one home for the paths): a
    node key for each node that signs, in the file it names, all in the one table it names;
    run again it keeps what is there."""
    monkeypatch.setenv("HOME", str(tmp_path))
    rng = Rng()
    code, answer, _ = hopper_keys(["robot", "--config", str(ROBOT_YAML)], capsys, rng)
    assert code == 0, answer
    keys_dir = tmp_path / ".config" / "hopper" / "keys"
    table = KeyStore.load(keys_dir / "robot-table.yaml")
    nodes = {"servo_driver", "board_link", "cycle", "power_monitor"}
    assert {Path(p).name for p in answer["written"]} == {f"{n}.yaml" for n in nodes} | {
        "robot-table.yaml"
    }
    for n in nodes:
        key = load_key(keys_dir / f"{n}.yaml")
        assert key.role is Role.NODE and key.key_id == f"{n}-20261223"
        assert table.get(key.key_id) is not None
        assert stat.S_IMODE((keys_dir / f"{n}.yaml").stat().st_mode) == 0o600
    again = hopper_keys(["robot", "--config", str(ROBOT_YAML)], capsys, rng)
    assert again[0] == 0 and again[1]["written"] == []


def test_robot_refuses_a_file_whose_nodes_read_two_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "robot.yaml"
    config.write_text(
        "/**/cycle:\n  ros__parameters:\n    auth:\n      key_table: /a.yaml\n"
        "/**/monitor:\n  ros__parameters:\n    auth:\n      key_table: /b.yaml\n"
    )
    code, answer, _ = hopper_keys(["robot", "--config", str(config)], capsys, Rng())
    assert code != 0 and answer["error_code"] == ErrorCode.INVALID_ARGUMENT
    assert "one key table" in answer["error_msg"]
