"""Checking an authenticator where a request arrives; every refusal says which check failed.

The checks, in this order (a cheap one first, and none that tells a stranger anything before the
MAC has shown the message is genuine):

1. ``MALFORMED``: the authenticator's fields are not a key id, a uint64, a stamp and 32 bytes,
   or the request does not fit its schema;
2. ``UNKNOWN_KEY``, ``REVOKED``, ``EXPIRED`` (after ``not_after``, UTC), ``ROLE`` (the key's
   role may not use this interface);
3. ``BAD_MAC``: HMAC-SHA256 over :func:`hopper_core.auth.canonical.signing_input`, compared in
   constant time (:func:`hmac.compare_digest`);
4. ``STAMP``: the stamp is more than the window away from the receiver's clock, or, from a key
   not yet heard in this session while the counter store lags, older than the verifier's start;
5. ``REPLAY``: the counter is not above the last one accepted from that key on that interface.

Only a message that passes all of them moves the key's counter. The clock (seconds since the
Unix epoch, UTC: the wall clock, never a simulator's) and the window are passed in.
"""

from __future__ import annotations

import hashlib
import hmac
import threading
from collections import Counter
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Final

from hopper_core.auth.canonical import CanonicalError, Stamp, Struct, signing_input
from hopper_core.auth.counters import MAX_COUNTER, SeenCounters
from hopper_core.auth.keys import KEY_ID, Key, KeyStore, Role
from hopper_core.cycle.machine import ErrorCode
from hopper_core.errors import ConfigError, HopperError

MAC_BYTES: Final = 32
#: The default window, s: a stamp further than this from the receiver's clock is refused.
DEFAULT_WINDOW_S: Final = 2.0
#: The default window of the streams (servo/states, board/state, power/budget, servo/commands,
#: teleop), s. Their senders are the robot's own nodes on the robot's clock, and a message is
#: checked when its callback runs: on the 2-core companion a starved executor held board/state
#: and servo/states 2.06 s (refused at 2 s, and the cycle then faulted on silence). Replays are
#: the counters' to stop, freshness the consumer's (every reader checks the header stamp); the
#: window only bounds how long a message captured before a receiver restart stays usable.
DEFAULT_STREAM_WINDOW_S: Final = 10.0


class Check(Enum):
    """The check a refused message failed (its value is the word the logs and counts use)."""

    MALFORMED = "malformed"
    UNKNOWN_KEY = "unknown key"
    REVOKED = "revoked key"
    EXPIRED = "expired key"
    ROLE = "role"
    BAD_MAC = "bad mac"
    STAMP = "stamp"
    REPLAY = "replay"


class AuthError(HopperError, PermissionError):
    """A message refused: ``check`` which check failed, ``reason`` in words, ``code`` the
    ErrorCode to answer with (always UNAUTHORIZED)."""

    code: Final = ErrorCode.UNAUTHORIZED

    def __init__(self, check: Check, reason: str) -> None:
        super().__init__(f"unauthorised ({check.value}): {reason}")
        self.check = check
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Authenticator:
    """hopper_msgs/Authenticator as plain data."""

    key_id: str
    counter: int
    stamp: Stamp
    mac: bytes = field(repr=False)

    @classmethod
    def from_fields(cls, value: object) -> Authenticator:
        """From the message converted by field name (``stamp`` a mapping or an object with
        ``sec``/``nanosec``, ``mac`` bytes or 32 integers); AuthError MALFORMED if not."""
        if isinstance(value, Authenticator):
            return value

        def get(obj: object, name: str) -> object:
            if isinstance(obj, Mapping):
                return obj.get(name)
            return getattr(obj, name, None)

        key_id, counter, stamp, mac = (get(value, n) for n in ("key_id", "counter", "stamp", "mac"))
        if not isinstance(key_id, str) or not KEY_ID.match(key_id):
            raise AuthError(Check.MALFORMED, "no authenticator, or its key_id is not a key id")
        if isinstance(counter, bool) or not isinstance(counter, int):
            raise AuthError(Check.MALFORMED, "counter is not an integer")
        if not 0 <= counter <= MAX_COUNTER:
            raise AuthError(Check.MALFORMED, "counter does not fit uint64")
        sec, nanosec = get(stamp, "sec"), get(stamp, "nanosec")
        if not isinstance(sec, int) or not isinstance(nanosec, int):
            raise AuthError(Check.MALFORMED, "stamp is not sec and nanosec")
        try:
            when = Stamp(sec, nanosec)
            raw = _mac_bytes(mac)
        except (CanonicalError, TypeError, ValueError, OverflowError) as e:
            raise AuthError(Check.MALFORMED, str(e)) from None
        if len(raw) != MAC_BYTES:
            raise AuthError(Check.MALFORMED, f"mac is {len(raw)} bytes, not {MAC_BYTES}")
        return cls(key_id, counter, when, raw)

    def to_fields(self) -> dict[str, object]:
        """The message's fields (``mac`` as 32 integers, as a ``uint8[32]`` takes them)."""
        return {
            "key_id": self.key_id,
            "counter": self.counter,
            "stamp": {"sec": self.stamp.sec, "nanosec": self.stamp.nanosec},
            "mac": list(self.mac),
        }


def _mac_bytes(mac: object) -> bytes:
    if isinstance(mac, bytes | bytearray | memoryview):
        return bytes(mac)
    tolist = getattr(mac, "tolist", None)
    items = tolist() if callable(tolist) else mac
    if not isinstance(items, list | tuple):
        raise TypeError("mac is not a byte array")
    return bytes(items)


def compute_mac(secret: bytes, message: bytes) -> bytes:
    """HMAC-SHA256 of ``message`` under ``secret``."""
    return hmac.new(secret, message, hashlib.sha256).digest()


@dataclass(frozen=True, slots=True)
class Accepted:
    """What a passed check tells the caller: who signed, for the event log."""

    key: Key
    counter: int
    stamp: Stamp


def _shown(key_id: str) -> str:
    return key_id if KEY_ID.match(key_id) else repr(key_id[:64])


class Verifier:
    """Checks authenticators for one receiver (one node), with its own counter store."""

    def __init__(
        self,
        keys: KeyStore,
        seen: SeenCounters,
        namespace: str,
        now: Callable[[], float],
        window_s: float = DEFAULT_WINDOW_S,
    ) -> None:
        """``now()`` seconds since the Unix epoch (UTC); ``window_s`` > 0 the largest distance
        of a stamp from ``now()`` accepted, each way."""
        if not window_s > 0.0:
            raise ConfigError(f"window_s {window_s!r} must be > 0")
        self.keys = keys
        self.seen = seen
        self.namespace = namespace
        self.now = now
        self.window_s = window_s
        self.started_at = now()
        self._heard: set[tuple[str, str]] = set()  # (key, interface) accepted this session
        self._lock = threading.Lock()  # services and topics may be checked on two threads
        self.refusals: Counter[Check] = Counter()
        self.accepted = 0

    def verify(
        self,
        interface: str,
        schema: Struct,
        request: object,
        authenticator: object,
        roles: Collection[Role] = (Role.OPERATOR,),
    ) -> Accepted:
        """Accept ``request`` (its fields without the authenticator, under ``schema``) sent on
        ``interface`` (its relative ROS name), or raise AuthError saying which check failed.
        ``roles``: the roles that may use this interface."""
        with self._lock:
            try:
                return self._verify(interface.strip("/"), schema, request, authenticator, roles)
            except AuthError as e:
                self.refusals[e.check] += 1
                raise

    def first_refusal(self, error: AuthError) -> bool:
        """True for the first refusal of its cause (log it then; count the rest)."""
        return self.refusals[error.check] == 1

    def _verify(
        self,
        interface: str,
        schema: Struct,
        request: object,
        authenticator: object,
        roles: Collection[Role],
    ) -> Accepted:
        auth = Authenticator.from_fields(authenticator)
        key = self.keys.get(auth.key_id)
        shown = _shown(auth.key_id)
        if key is None:
            raise AuthError(Check.UNKNOWN_KEY, f"key {shown} is not in this robot's key table")
        if key.revoked:
            raise AuthError(Check.REVOKED, f"key {shown} ({key.who}) is revoked")
        now = self.now()
        if key.expired(now):
            raise AuthError(
                Check.EXPIRED, f"key {shown} ({key.who}) expired after {key.not_after.isoformat()}"
            )
        if key.role not in roles:
            allowed = " or ".join(sorted(r.value for r in roles)) or "no role"
            raise AuthError(
                Check.ROLE, f"key {shown} is a {key.role.value} key; {interface} needs {allowed}"
            )
        try:
            message = signing_input(
                self.namespace,
                interface,
                schema,
                request,
                key_id=auth.key_id,
                counter=auth.counter,
                stamp=auth.stamp,
            )
        except CanonicalError as e:
            raise AuthError(Check.MALFORMED, f"the request does not fit {schema.name}: {e}") from e
        if not hmac.compare_digest(compute_mac(key.secret, message), auth.mac):
            raise AuthError(
                Check.BAD_MAC,
                f"the mac does not match this request on {interface} signed with key {shown}",
            )
        offset = auth.stamp.seconds - now
        if abs(offset) > self.window_s:
            raise AuthError(
                Check.STAMP,
                f"stamped {offset:+.3f} s from the robot's clock; the window is "
                f"+-{self.window_s:g} s (clocks out of step, or a delayed or replayed message)",
            )
        if (
            self.seen.lags
            and (auth.key_id, interface) not in self._heard
            and auth.stamp.seconds < self.started_at
        ):
            raise AuthError(
                Check.STAMP,
                f"stamped {self.started_at - auth.stamp.seconds:.3f} s before this receiver "
                "started; after a restart only messages signed since are accepted",
            )
        last = self.seen.last(auth.key_id, interface)
        if last is not None and auth.counter <= last:
            raise AuthError(
                Check.REPLAY,
                f"counter {auth.counter} from key {shown} is not above {last}, the last accepted "
                f"on {interface} (a replayed or reordered message)",
            )
        self.seen.record(auth.key_id, interface, auth.counter, auth.stamp.seconds, now)
        self._heard.add((auth.key_id, interface))
        self.accepted += 1
        return Accepted(key, auth.counter, auth.stamp)

    def flush(self) -> None:
        """Write the counters (call at shutdown when the store lags)."""
        with self._lock:
            self.seen.flush(self.now())


__all__ = [
    "DEFAULT_WINDOW_S",
    "MAC_BYTES",
    "Accepted",
    "AuthError",
    "Authenticator",
    "Check",
    "Verifier",
    "compute_mac",
]
