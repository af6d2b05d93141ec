"""``hopper keys``: an operator's key files and the robot's table of accepted keys.

No ROS graph: the files are handed around by hand (``scp``), never over ROS
(docs/authorisation.md, "Keys"). Every file is written 0600, atomically
(:func:`hopper_core.auth.keys.save_keys`), and nothing printed ever holds a secret.

- ``new --id ID --who TEXT [--role R] [--days N]``: a fresh key (the OS's CSPRNG) in its holder's
  file, and its entry added to the robot's table (created if there is none).
- ``list [FILE]``: every key of a file (the table by default) with its role, holder and
  validity, soonest to lapse first; keys that lapse within ``--soon`` days are flagged.
- ``revoke ID``: the table refuses the key from now on (the entry stays, so a refusal says
  "revoked", not "unknown"; the nodes reload the table when the file changes).
- ``rotate OLD --id NEW``: a new key for OLD's holder and role, OLD revoked, the holder's file
  replaced by the new key.
- ``dev [--dir DIR]``: a development key directory (``$HOPPER_AUTH_DIR``): a table, an operator
  key for the ``hopper`` command, keys for teleop and the mission, one node key per node of the
  stack (hopper_core.auth.receiver.DEV_KEYS), unless it is there. ``make run`` and the test
  fixtures make one; never on a robot.
- ``robot [--config FILE] [--days N]``: on the robot, a node key for every node whose
  ``auth.key_file`` the robot's parameter file (hopper_bringup ``config/robot.yaml``) names and
  that is missing, each added to the table it names; existing files are kept. Then add the
  operators' keys with ``new``.

Default places: the key files under ``$HOPPER_KEY_DIR`` (``~/.config/hopper/keys``), the table at
``$HOPPER_KEY_TABLE`` (``robot-table.yaml`` in that directory).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import secrets
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import get_package_share_directory

from hopper_core.auth.keys import (
    Key,
    KeyFileError,
    KeyStore,
    Role,
    load_keys,
    new_key,
    save_keys,
    utc_date,
)
from hopper_core.auth.receiver import (
    AUTH_DIR_ENV,
    provision_dev,
    provision_robot,
    robot_key_plan,
)
from hopper_core.cycle.machine import ErrorCode
from hopper_core.errors import ConfigError
from hopper_tools.common import Out

#: How long a new key is valid unless told (days).
DEFAULT_DAYS = 180
#: ``list`` flags the keys that lapse within this many days.
DEFAULT_SOON_DAYS = 14


def key_dir() -> Path:
    return Path(os.environ.get("HOPPER_KEY_DIR", "~/.config/hopper/keys")).expanduser()


def default_table() -> Path:
    table = os.environ.get("HOPPER_KEY_TABLE", "")
    return Path(table).expanduser() if table else key_dir() / "robot-table.yaml"


def add_parser(commands: Any, parser_class: type[argparse.ArgumentParser]) -> None:
    """The ``keys`` verb and its actions, on the ``hopper`` command's subparsers."""
    p = commands.add_parser(
        "keys",
        help="new | list | revoke | rotate | dev | robot: keys and the robot's table (no ROS)",
        description="operators' key files and the robot's table of accepted keys",
    )
    sub = p.add_subparsers(dest="action", required=True, parser_class=parser_class)
    table = {
        "type": Path,
        "default": None,
        "help": "the robot's table (default: $HOPPER_KEY_TABLE)",
    }
    a = sub.add_parser("new", help="a new key in its holder's file, added to the table")
    a.add_argument("--id", required=True, dest="key_id", help="[A-Za-z0-9._-], never reused")
    a.add_argument("--who", required=True, help="the holder, for the logs and the list")
    a.add_argument("--role", choices=[r.value for r in Role], default=Role.OPERATOR.value)
    a.add_argument("--days", type=int, default=DEFAULT_DAYS, help="valid for this many days")
    a.add_argument("--out", type=Path, default=None, help="the holder's file (default: ID.yaml)")
    a.add_argument("--table", **table)
    a = sub.add_parser("list", help="the keys of a file (default: the table), no secrets")
    a.add_argument("file", type=Path, nargs="?", default=None)
    a.add_argument("--soon", type=int, default=DEFAULT_SOON_DAYS, help="flag lapsing within, d")
    a = sub.add_parser("revoke", help="the table refuses a key from now on")
    a.add_argument("key_id", metavar="ID")
    a.add_argument("--table", **table)
    a = sub.add_parser("rotate", help="a new key for a holder; the old one revoked")
    a.add_argument("old_id", metavar="OLD")
    a.add_argument("--id", required=True, dest="key_id", help="the new key's id")
    a.add_argument("--days", type=int, default=DEFAULT_DAYS)
    a.add_argument("--out", type=Path, default=None, help="the holder's file (default: NEW.yaml)")
    a.add_argument("--table", **table)
    a = sub.add_parser("dev", help="a development key directory (make run, tests), if missing")
    a.add_argument("--dir", type=Path, default=None, help=f"where (default: ${AUTH_DIR_ENV})")
    a = sub.add_parser("robot", help="the robot's node keys its parameter file names, if missing")
    a.add_argument(
        "--config", type=Path, default=None, help="the parameter file (default: robot.yaml)"
    )
    a.add_argument("--days", type=int, default=DEFAULT_DAYS, help="valid for this many days")


def _entry(key: Key, now_s: float, soon_days: int) -> dict[str, Any]:
    days_left = (key.not_after - utc_date(now_s)).days
    return {
        "key_id": key.key_id,
        "role": key.role.value,
        "who": key.who,
        "not_after": key.not_after.isoformat(),
        "revoked": key.revoked,
        "expired": key.expired(now_s),
        "lapses_soon": not key.revoked and 0 <= days_left <= soon_days,
    }


def _line(e: dict[str, Any]) -> str:
    state = (
        "REVOKED"
        if e["revoked"]
        else "EXPIRED"
        if e["expired"]
        else f"valid through {e['not_after']}" + (" (lapses soon)" if e["lapses_soon"] else "")
    )
    return f"{e['key_id']:<24} {e['role']:<9} {state:<36} {e['who']}"


def run(
    args: argparse.Namespace,
    out: Out,
    now_s: Callable[[], float] = time.time,
    random_bytes: Callable[[int], bytes] = secrets.token_bytes,
) -> int:
    """``hopper keys ACTION``; the clock and the CSPRNG are the caller's (tests pass theirs)."""
    prog = f"hopper keys {args.action}"
    try:
        if args.action == "list":
            return _list(args, out, now_s())
        if args.action == "dev":
            return _dev(args, out, now_s(), random_bytes)
        if args.action == "robot":
            return _robot(args, out, now_s(), random_bytes)
        table_path = args.table or default_table()
        store = KeyStore.load(table_path) if table_path.exists() else KeyStore()
        if args.action == "revoke":
            revoked = store.revoke(args.key_id)
            store.save(table_path)
            out.answer(
                {"error_code": 0, "revoked": revoked.key_id, "table": str(table_path)},
                f"{revoked.key_id} revoked in {table_path}",
            )
            return 0
        today = utc_date(now_s())
        if args.action == "new":
            role, who = Role(args.role), args.who
        else:  # rotate: the old key's holder and role
            old = store.get(args.old_id)
            if old is None:
                raise KeyFileError(f"no key {args.old_id} in {table_path}")
            role, who = old.role, old.who
        if args.days < 1:
            raise KeyFileError(f"--days {args.days}: a key is valid for at least one day")
        key = new_key(args.key_id, who, role, today + dt.timedelta(days=args.days), random_bytes)
        if args.action == "new":
            store.add(key)
        else:
            store.rotate(args.old_id, key)
        holder = args.out or key_dir() / f"{key.key_id}.yaml"
        if holder.exists():
            raise KeyFileError(f"{holder} exists: give --out, or move it away first")
        holder.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        save_keys(holder, [key])  # the holder's file first: a table never names a lost key
        table_path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        store.save(table_path)
    except KeyFileError as e:
        return out.error(ErrorCode.INVALID_ARGUMENT, str(e), prog)
    entry = _entry(key, now_s(), DEFAULT_SOON_DAYS)
    said = f"; {args.old_id} revoked" if args.action == "rotate" else ""
    out.answer(
        {"error_code": 0, **entry, "file": str(holder), "table": str(table_path)},
        f"{key.describe()}\n  key file {holder} (mode 0600: give it to {who} only)\n"
        f"  added to {table_path}{said}",
    )
    return 0


def _dev(
    args: argparse.Namespace, out: Out, now: float, random_bytes: Callable[[int], bytes]
) -> int:
    where = args.dir or Path(os.environ.get(AUTH_DIR_ENV, ""))
    if not str(where) or str(where) == ".":
        raise KeyFileError(f"hopper keys dev: give --dir DIR or set ${AUTH_DIR_ENV}")
    written = provision_dev(where, now, random_bytes)
    out.answer(
        {"error_code": 0, "dir": str(where), "written": written},
        f"development keys in {where}: " + (", ".join(written) if written else "already there"),
    )
    return 0


def robot_config() -> Path:
    """The installed robot profile's parameter file (hopper_bringup ``config/robot.yaml``)."""
    return Path(get_package_share_directory("hopper_bringup"), "config", "robot.yaml")


def _robot(
    args: argparse.Namespace, out: Out, now: float, random_bytes: Callable[[int], bytes]
) -> int:
    path = args.config or robot_config()
    try:
        parameters = yaml.safe_load(path.read_text(encoding="utf-8"))
        plan = robot_key_plan(parameters if isinstance(parameters, dict) else {})
    except (OSError, yaml.YAMLError, ConfigError) as e:
        raise KeyFileError(f"{path}: {e}") from e
    written = provision_robot(plan, now, random_bytes, args.days)
    out.answer(
        {"error_code": 0, "config": str(path), "table": plan.table, "written": written},
        f"robot keys from {path}: "
        + (", ".join(written) if written else "every node key is there")
        + f"\n  table {plan.table}; add the operators' keys with: hopper keys new",
    )
    return 0


def _list(args: argparse.Namespace, out: Out, now: float) -> int:
    path = args.file or default_table()
    keys = sorted(load_keys(path), key=lambda k: (k.revoked, k.not_after, k.key_id))
    entries = [_entry(k, now, args.soon) for k in keys]
    text = "\n".join(_line(e) for e in entries) or f"no keys in {path}"
    out.answer({"error_code": 0, "file": str(path), "keys": entries}, text)
    return 0
