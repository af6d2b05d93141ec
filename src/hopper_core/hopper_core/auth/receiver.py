"""One node's side of authorisation: where its keys are, what it accepts, what it refused.

A node of the stack builds one :class:`NodeGuard` from its :class:`AuthConfig` and hands every
signed request and stream message it receives to :meth:`NodeGuard.check` before it converts
anything; the guard decides (the key table, the two verifiers, the counts, which refusal to log,
the diagnostics, the reload of the table). The node only converts: it gives the guard the
request and its ``auth`` field and answers an :class:`AuthError` with UNAUTHORIZED and its words.

Two verifiers share the key table: **requests** (services, goals; their counters written through
before the request is acted on) and **streams** (topics at up to 50 Hz; written at most every
``stream_flush_s`` by the node's background writer). A node that signs (its streams, the cycle's
servo commands, teleop, the mission) gets a :class:`Signer` on its own key and counter record.

Where the files are (:func:`resolve_paths`): each of ``key_table``, ``key_file`` and
``counter_dir`` that is set is taken as it is (the robot profile sets them); one left empty comes
from the *development key directory* (``HOPPER_AUTH_DIR``, which ``make run`` and the test
fixtures create with :func:`provision_dev`): ``table.yaml``, ``<node>.yaml`` (or the shared
``node.yaml``), ``counters/``. With neither, a node that must check refuses to start.
"""

from __future__ import annotations

import datetime as dt
import os
from collections import Counter
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Final

from hopper_core.auth.canonical import Struct
from hopper_core.auth.config import AuthConfig
from hopper_core.auth.counters import CounterReserve, SeenCounters
from hopper_core.auth.keys import KeyFileError, KeyStore, Role, load_key, new_key, save_keys
from hopper_core.auth.sign import Signer
from hopper_core.auth.verify import Accepted, AuthError, Check, Verifier
from hopper_core.errors import ConfigError

#: The development key directory's environment variable (``make run``, the test fixtures).
AUTH_DIR_ENV: Final = "HOPPER_AUTH_DIR"
#: The operator's key file's environment variable (the ``hopper`` command, teleop, the mission).
KEY_ENV: Final = "HOPPER_KEY"
TABLE_NAME: Final = "table.yaml"
SHARED_NODE_KEY: Final = "node.yaml"
COUNTERS_NAME: Final = "counters"
#: A refusal this recent (s) keeps the node's diagnostics at WARN.
RECENT_REFUSAL_S: Final = 10.0
#: The development keys: file stem -> (key id, role, holder). ``operator`` is the ``hopper``
#: command's (``HOPPER_KEY``); teleop and the mission sign with keys of their own (an operator's
#: role: they send what an operator asks), each node of the stack with its own node key.
DEV_KEYS: Final[dict[str, tuple[str, Role, str]]] = {
    "operator": ("dev-operator", Role.OPERATOR, "development operator (hopper command)"),
    "teleop": ("dev-teleop", Role.OPERATOR, "development teleop"),
    "mission": ("dev-mission", Role.OPERATOR, "development mission"),
    "observer": ("dev-observer", Role.OBSERVER, "development observer"),
    "node": ("dev-node", Role.NODE, "development node key (shared fallback)"),
    **{
        name: (f"dev-{name}", Role.NODE, f"development key of node {name}")
        for name in ("cycle", "servo_driver", "board_link", "sim_node", "power_monitor")
    },
}
#: How long a development key is valid (days).
DEV_DAYS: Final = 3650


@dataclass(frozen=True)
class AuthPaths:
    """Where one node's key table, own key and counters are (empty: none)."""

    key_table: str
    key_file: str
    counter_dir: str


def resolve_paths(config: AuthConfig, node_name: str, auth_dir: str = "") -> AuthPaths:
    """The node's files: each set in ``config`` as it is (``~`` expanded), the rest from the
    development key directory ``auth_dir`` (empty: none)."""

    def dev(*parts: str) -> str:
        return str(Path(auth_dir, *parts)) if auth_dir else ""

    key_file = config.key_file
    if not key_file and auth_dir:
        own = Path(auth_dir, f"{node_name}.yaml")
        key_file = str(own) if own.exists() else dev(SHARED_NODE_KEY)
    return AuthPaths(
        os.path.expanduser(config.key_table or dev(TABLE_NAME)),
        os.path.expanduser(key_file),
        os.path.expanduser(config.counter_dir or dev(COUNTERS_NAME)),
    )


def provision_dev(
    directory: str | Path, now_s: float, random_bytes: Callable[[int], bytes]
) -> list[str]:
    """Create the development keys (:data:`DEV_KEYS`) and their table in ``directory`` unless
    they are there: the file names written (none when the table exists). 0700 / 0600."""
    root = Path(directory)
    table = root / TABLE_NAME
    if table.exists():
        return []
    root.mkdir(parents=True, exist_ok=True, mode=0o700)
    (root / COUNTERS_NAME).mkdir(exist_ok=True, mode=0o700)
    not_after = dt.datetime.fromtimestamp(now_s, tz=dt.UTC).date() + dt.timedelta(days=DEV_DAYS)
    keys = []
    written = []
    for stem, (key_id, role, who) in DEV_KEYS.items():
        key = new_key(key_id, who, role, not_after, random_bytes)
        save_keys(root / f"{stem}.yaml", [key])
        keys.append(key)
        written.append(f"{stem}.yaml")
    save_keys(table, keys)  # last: a table never names a key whose file is missing
    written.append(TABLE_NAME)
    return written


@dataclass(frozen=True)
class RobotKeyPlan:
    """Where a robot's parameter file puts its keys: the one table every checking node reads
    and each signing node's own key file (``~`` not yet expanded)."""

    table: str
    key_files: dict[str, str]  # node name -> its auth.key_file


def robot_key_plan(parameters: Mapping[str, object]) -> RobotKeyPlan:
    """The key files and the table a ROS parameter file (``/**/node: ros__parameters: auth:``)
    names; ConfigError if two nodes name different tables or none names one."""
    tables: dict[str, str] = {}
    files: dict[str, str] = {}
    for section, body in parameters.items():
        params = body.get("ros__parameters", {}) if isinstance(body, Mapping) else {}
        auth = params.get("auth", {}) if isinstance(params, Mapping) else {}
        if not isinstance(auth, Mapping):
            continue
        node = str(section).rsplit("/", 1)[-1]
        if auth.get("key_table"):
            tables[node] = str(auth["key_table"])
        if auth.get("key_file"):
            files[node] = str(auth["key_file"])
    named = set(tables.values())
    if len(named) != 1:
        said = ", ".join(f"{n}: {t}" for n, t in sorted(tables.items())) or "none"
        raise ConfigError(f"the nodes must read one key table; they name {said}")
    return RobotKeyPlan(named.pop(), files)


def provision_robot(
    plan: RobotKeyPlan,
    now_s: float,
    random_bytes: Callable[[int], bytes],
    days: int,
) -> list[str]:
    """A node key for every node of ``plan`` whose key file is missing (id ``<node>-<date>``,
    role node, valid ``days``), each added to the table (made if missing); files already there
    are left as they are. The paths written, each key file before the table."""
    if days < 1:
        raise KeyFileError(f"days {days}: a key is valid for at least one day")
    table = Path(os.path.expanduser(plan.table))
    store = KeyStore.load(table) if table.exists() else KeyStore()
    today = dt.datetime.fromtimestamp(now_s, tz=dt.UTC).date()
    written = []
    for node, file in sorted(plan.key_files.items()):
        path = Path(os.path.expanduser(file))
        if path.exists():
            continue
        key_id = f"{node}-{today:%Y%m%d}"
        key = new_key(
            key_id, f"node {node}", Role.NODE, today + dt.timedelta(days=days), random_bytes
        )
        store.add(key)  # a taken id is refused: a new key never reuses one
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        save_keys(path, [key])
        written.append(str(path))
    if written or not table.exists():
        table.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        store.save(table)  # last: a table never names a key whose file is missing
        written.append(str(table))
    return written


def signer_for(
    key_file: str | Path,
    counters: str | Path | None,
    namespace: str,
    now: Callable[[], float],
    block: int = 256,
) -> Signer:
    """A signer on ``key_file`` (its only or first key), its counters in ``counters`` (None:
    ``<key_file>.next.json``)."""
    path = Path(os.path.expanduser(str(key_file)))
    record = Path(counters) if counters is not None else path.with_name(path.name + ".next.json")
    return Signer(load_key(path), CounterReserve(record, block=block), namespace, now)


class NodeGuard:
    """Checks what one node receives, signs what it sends; counts and explains refusals."""

    def __init__(
        self,
        config: AuthConfig,
        node_name: str,
        namespace: str,
        now: Callable[[], float],
        *,
        auth_dir: str = "",
        run_write: Callable[[Callable[[], None]], None] | None = None,
        signs: bool = False,
        checks: bool = True,
        key_env: str = "",
    ) -> None:
        """``now()`` the wall clock (s since the epoch, UTC); ``run_write`` runs the streams'
        counter writes (the node's background writer); ``signs``: load the node's own key
        (``key_env``: a key file named by the environment, ahead of the development
        directory's: teleop and the mission take ``HOPPER_KEY``); ``checks``: the node receives
        signed messages (teleop and the mission only sign). ConfigError (naming the file and the
        way to fix it) when a needed file is missing."""
        self.config = config
        self.required = config.required
        self.node_name = node_name
        self.now = now
        if key_env and not config.key_file:
            config = replace(config, key_file=key_env)
        self.paths = resolve_paths(config, node_name, auth_dir)
        self.refused: Counter[str] = Counter()  # "<interface>: <check>" -> count
        self.last_refusal = ""
        self._last_refusal_at: float | None = None
        self._table_error = ""
        self.requests: Verifier | None = None
        self.streams: Verifier | None = None
        self.signer: Signer | None = None
        counter_dir = Path(self.paths.counter_dir) if self.paths.counter_dir else None
        if self.required and checks:
            if not self.paths.key_table:
                raise ConfigError(
                    f"{node_name}: auth.key_table is not set and {AUTH_DIR_ENV} names no "
                    "development key directory: this node cannot check who signs what it "
                    "obeys (docs/authorisation.md; make run creates development keys)"
                )
            keys = KeyStore.load(self.paths.key_table)

            def seen(
                kind: str, flush_s: float, write: Callable[[Callable[[], None]], None] | None
            ) -> SeenCounters:
                path = counter_dir / f"{node_name}-{kind}.json" if counter_dir else None
                return SeenCounters(path, flush_s, write)

            self.requests = Verifier(
                keys, seen("requests", 0.0, None), namespace, now, config.window_s
            )
            self.streams = Verifier(
                keys,
                seen("streams", config.stream_flush_s, run_write),
                namespace,
                now,
                config.stream_window_s,
            )
            self.keys: KeyStore | None = keys
        else:
            self.keys = None
        if signs and self.required:
            if not self.paths.key_file:
                raise ConfigError(
                    f"{node_name}: auth.key_file is not set and {AUTH_DIR_ENV} names no "
                    "development key directory: this node has no key to sign with"
                )
            record = counter_dir / f"{node_name}-signer.json" if counter_dir is not None else None
            try:
                self.signer = signer_for(self.paths.key_file, record, namespace, now)
            except KeyFileError as e:
                raise ConfigError(f"{node_name}: auth.key_file: {e}") from e

    # ----- checking --------------------------------------------------------------------------
    def check_request(
        self,
        interface: str,
        schema: Struct,
        request: object,
        auth: object,
        roles: Collection[Role] = (Role.OPERATOR,),
    ) -> Accepted | None:
        """Accept a service request or a goal, or raise AuthError (counted); None when
        ``auth.required`` is false."""
        return self._check(self.requests, interface, schema, request, auth=auth, roles=roles)

    def check_stream(
        self,
        interface: str,
        schema: Struct,
        message: object,
        auth: object,
        roles: Collection[Role] = (Role.NODE,),
    ) -> Accepted | None:
        """Accept a stream's message, or raise AuthError (counted)."""
        return self._check(self.streams, interface, schema, message, auth=auth, roles=roles)

    def _check(
        self,
        verifier: Verifier | None,
        interface: str,
        schema: Struct,
        request: object,
        *,
        auth: object,
        roles: Collection[Role],
    ) -> Accepted | None:
        if not self.required or verifier is None:
            return None
        try:
            return verifier.verify(interface, schema, request, auth, roles)
        except AuthError as e:
            self.refused[f"{interface}: {e.check.value}"] += 1
            self.last_refusal = f"{interface}: {e}"
            self._last_refusal_at = self.now()
            raise

    def first_of_its_cause(self, interface: str, error: AuthError) -> bool:
        """True the first time this interface was refused for this check (log it then)."""
        return self.refused[f"{interface}: {error.check.value}"] == 1

    # ----- the table and the counters --------------------------------------------------------
    def reload(self) -> tuple[str, str] | None:
        """Reread the key table if its file changed; (level, text) to log once, or None. A
        table that does not load leaves the old one in force (ERROR until one loads)."""
        if self.keys is None:
            return None
        try:
            changed = self.keys.reload_if_changed()
        except (KeyFileError, ConfigError, OSError) as e:
            text = f"key table {self.paths.key_table} not reloaded, the old one stays: {e}"
            first = text != self._table_error
            self._table_error = text
            return ("error", text) if first else None
        self._table_error = ""
        if changed:
            return ("info", f"key table {self.paths.key_table} reloaded: {len(self.keys)} keys")
        return None

    def flush(self) -> None:
        """Write the streams' counters (at shutdown)."""
        for v in (self.requests, self.streams):
            if v is not None:
                v.flush()

    # ----- diagnostics -----------------------------------------------------------------------
    def diagnostics(self) -> tuple[str, dict[str, str]]:
        """(level "ok" | "warn" | "error", values): accepted and refused counts by check, the
        last refusal; WARN while a refusal happened in the last :data:`RECENT_REFUSAL_S`, ERROR
        while the key table does not load."""
        values: dict[str, str] = {"auth required": str(self.required).lower()}
        if not self.required:
            return "ok", values
        accepted = sum(v.accepted for v in (self.requests, self.streams) if v is not None)
        values["auth accepted"] = str(accepted)
        by_check: Counter[Check] = Counter()
        for v in (self.requests, self.streams):
            if v is not None:
                by_check.update(v.refusals)
        for check in Check:
            if by_check[check]:
                values[f"auth refused {check.value}"] = str(by_check[check])
        if self.last_refusal:
            values["auth last refusal"] = self.last_refusal
        if self._table_error:
            values["auth key table"] = self._table_error
            return "error", values
        recent = (
            self._last_refusal_at is not None
            and self.now() - self._last_refusal_at < RECENT_REFUSAL_S
        )
        return ("warn" if recent else "ok"), values


__all__ = [
    "AUTH_DIR_ENV",
    "DEV_KEYS",
    "KEY_ENV",
    "AuthPaths",
    "NodeGuard",
    "provision_dev",
    "resolve_paths",
    "signer_for",
]
