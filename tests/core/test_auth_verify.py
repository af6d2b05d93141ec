"""Signing and verification: every refusal names its check and answers UNAUTHORIZED; counters
survive a restart of either side."""

from __future__ import annotations

import copy
import datetime as dt
import json
import math
import struct
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_auth_canonical import schema, servo_commands

from hopper_core.auth import (
    AuthConfig,
    Authenticator,
    AuthError,
    Check,
    CounterReserve,
    Key,
    KeyStore,
    ParameterGate,
    Role,
    SeenCounters,
    Signer,
    Stamp,
    Verifier,
)
from hopper_core.auth.canonical import CanonicalError
from hopper_core.auth.gate import UNSIGNED_SET
from hopper_core.cycle.machine import ErrorCode
from hopper_core.errors import ConfigError

T0 = dt.datetime(2026, 12, 23, 12, 0, tzinfo=dt.UTC).timestamp()
NS = "/hopper1"
COMMANDS = "servo/commands"
SERVOS = schema("hopper_msgs/ServoCommands")
TORQUE = schema("hopper_msgs/SetServoTorque_Request")


class Wall:
    """A wall clock a test moves by hand (s since the epoch)."""

    def __init__(self, t: float = T0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def key(key_id: str, role: Role = Role.OPERATOR, fill: int = 1, **kw: Any) -> Key:
    return Key(key_id, bytes([fill]) * 32, f"holder of {key_id}", role, dt.date(2027, 6, 30), **kw)


ALICE = key("alice")
CYCLE = key("cycle", Role.NODE, fill=2)
WATCHER = key("watcher", Role.OBSERVER, fill=3)
OLD = key("old", fill=4, revoked=True)
LAPSED = Key("lapsed", bytes([5]) * 32, "x", Role.OPERATOR, dt.date(2026, 12, 22))


def store() -> KeyStore:
    return KeyStore([ALICE, CYCLE, WATCHER, OLD, LAPSED])


def signer(k: Key, clock: Wall, path: Path | None = None) -> Signer:
    return Signer(k, CounterReserve(path), NS, clock)


def verifier(clock: Wall, seen: SeenCounters | None = None, window_s: float = 2.0) -> Verifier:
    return Verifier(store(), seen or SeenCounters(None), NS, clock, window_s)


def refused(v: Verifier, request: object, auth: object, **kw: Any) -> AuthError:
    with pytest.raises(AuthError) as e:
        v.verify(COMMANDS, SERVOS, request, auth, **kw)
    assert e.value.code is ErrorCode.UNAUTHORIZED
    assert e.value.reason and e.value.check.value in str(e.value)
    return e.value


NODE = (Role.NODE,)


# ----- acceptance ---------------------------------------------------------------------------------


def test_a_signed_request_is_accepted_and_says_who() -> None:
    clock = Wall()
    s, v = signer(CYCLE, clock), verifier(clock)
    request = servo_commands()
    auth = s.sign(COMMANDS, SERVOS, request)
    assert auth.counter == 1 and auth.stamp == Stamp.from_seconds(T0) and len(auth.mac) == 32
    accepted = v.verify(COMMANDS, SERVOS, request, auth.to_fields(), roles=NODE)
    assert accepted.key == CYCLE and accepted.counter == 1
    assert v.accepted == 1 and not v.refusals


def test_the_authenticator_as_rosidl_hands_it_over() -> None:
    clock = Wall()
    auth = signer(ALICE, clock).sign(COMMANDS, SERVOS, servo_commands())
    fields = auth.to_fields()
    fields["mac"] = np.frombuffer(auth.mac, dtype=np.uint8)  # a uint8[32] field is a numpy array

    class Time:
        sec, nanosec = auth.stamp.sec, auth.stamp.nanosec

    fields["stamp"] = Time()
    assert Authenticator.from_fields(fields) == auth
    assert "mac" not in repr(auth).split("stamp")[1]


# ----- each refusal -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda a: None, "no authenticator"),
        (lambda a: {**a, "key_id": ""}, "key_id is not a key id"),
        (lambda a: {**a, "counter": True}, "counter is not an integer"),
        (lambda a: {**a, "counter": 2**64}, "does not fit uint64"),
        (lambda a: {**a, "stamp": {"sec": 1}}, "stamp is not sec and nanosec"),
        (lambda a: {**a, "stamp": {"sec": 1, "nanosec": 10**9}}, "nanosec"),
        (lambda a: {**a, "mac": a["mac"][:31]}, "31 bytes, not 32"),
        (lambda a: {**a, "mac": [256] * 32}, "range"),
        (lambda a: {**a, "mac": "ab"}, "not a byte array"),
    ],
)
def test_a_malformed_authenticator(change: Any, words: str) -> None:
    clock = Wall()
    request = servo_commands()
    auth = signer(ALICE, clock).sign(COMMANDS, SERVOS, request).to_fields()
    e = refused(verifier(clock), request, change(auth))
    assert e.check is Check.MALFORMED and words in e.reason


def test_a_request_that_does_not_fit_its_schema() -> None:
    clock = Wall()
    request = servo_commands()
    auth = signer(ALICE, clock).sign(COMMANDS, SERVOS, request)
    request["commands"][0]["id"] = 300
    e = refused(verifier(clock), request, auth)
    assert e.check is Check.MALFORMED and "outside uint8" in e.reason


@pytest.mark.parametrize(
    ("k", "check", "words"),
    [
        (key("mallory", fill=9), Check.UNKNOWN_KEY, "key mallory is not in this robot's key table"),
        (OLD, Check.REVOKED, "key old (holder of old) is revoked"),
        (LAPSED, Check.EXPIRED, "key lapsed (x) expired after 2026-12-22"),
        (WATCHER, Check.ROLE, "key watcher is a observer key; servo/commands needs operator"),
    ],
)
def test_a_key_the_robot_does_not_accept(k: Key, check: Check, words: str) -> None:
    clock = Wall()
    request = servo_commands()
    # The signer refuses a revoked or expired key itself; forge with an unchecked copy.
    auth = Signer(
        Key(k.key_id, k.secret, k.who, k.role, dt.date(2099, 1, 1)), CounterReserve(None), NS, clock
    ).sign(COMMANDS, SERVOS, request)
    e = refused(verifier(clock), request, auth)
    assert e.check is check and words in e.reason


def test_the_role_must_be_one_the_interface_allows() -> None:
    clock = Wall()
    request = servo_commands()
    auth = signer(ALICE, clock).sign(COMMANDS, SERVOS, request)
    e = refused(verifier(clock), request, auth, roles=NODE)
    assert e.check is Check.ROLE and "needs node" in e.reason


def test_a_bad_mac() -> None:
    clock = Wall()
    request = servo_commands()
    auth = signer(ALICE, clock).sign(COMMANDS, SERVOS, request)
    v = verifier(clock)
    forged = Authenticator(auth.key_id, auth.counter, auth.stamp, bytes(32))
    assert refused(v, request, forged).check is Check.BAD_MAC
    wrong_key = Signer(key("alice", fill=7), CounterReserve(None), NS, clock).sign(
        COMMANDS, SERVOS, request
    )
    assert refused(v, request, wrong_key).check is Check.BAD_MAC
    other_robot = Signer(ALICE, CounterReserve(None), "/hopper2", clock).sign(
        COMMANDS, SERVOS, request
    )
    assert refused(v, request, other_robot).check is Check.BAD_MAC
    # A signature for one interface is worthless on another.
    torque = {"ids": [], "enable": False}
    on_torque = signer(ALICE, clock).sign("servo/set_torque", TORQUE, torque)
    with pytest.raises(AuthError) as e:
        v.verify("servo/clear_errors", TORQUE, torque, on_torque)
    assert e.value.check is Check.BAD_MAC
    # The counter and the stamp are signed too: moving either breaks the mac.
    bumped = Authenticator(auth.key_id, auth.counter + 1, auth.stamp, auth.mac)
    assert refused(v, request, bumped).check is Check.BAD_MAC
    later = Authenticator(auth.key_id, auth.counter, Stamp(auth.stamp.sec + 1, 0), auth.mac)
    assert refused(v, request, later).check is Check.BAD_MAC
    assert v.accepted == 0


@pytest.mark.parametrize("offset_s", [-2.5, 2.5, -3600.0])
def test_a_stamp_outside_the_window(offset_s: float) -> None:
    clock = Wall()
    request = servo_commands()
    auth = signer(ALICE, Wall(T0 + offset_s)).sign(COMMANDS, SERVOS, request)
    e = refused(verifier(clock), request, auth)
    assert e.check is Check.STAMP and f"{offset_s:+.3f} s" in e.reason and "+-2 s" in e.reason


def test_a_stamp_inside_the_window_passes_both_ways() -> None:
    clock, signer_clock = Wall(), Wall(T0 - 1.9)
    s, v = signer(ALICE, signer_clock), verifier(clock)
    request = servo_commands()
    v.verify(COMMANDS, SERVOS, request, s.sign(COMMANDS, SERVOS, request))
    signer_clock.t = T0 + 1.9
    v.verify(COMMANDS, SERVOS, request, s.sign(COMMANDS, SERVOS, request))
    assert v.accepted == 2


def test_a_replay_and_a_lower_counter() -> None:
    clock = Wall()
    s, v = signer(ALICE, clock), verifier(clock)
    request = servo_commands()
    first = s.sign(COMMANDS, SERVOS, request)
    second = s.sign(COMMANDS, SERVOS, request)
    v.verify(COMMANDS, SERVOS, request, second)
    e = refused(v, request, second)
    assert e.check is Check.REPLAY and "counter 2 from key alice is not above 2" in e.reason
    assert refused(v, request, first).check is Check.REPLAY
    third = s.sign(COMMANDS, SERVOS, request)
    assert v.verify(COMMANDS, SERVOS, request, third).counter == 3


def test_counters_are_per_key() -> None:
    clock = Wall()
    v = verifier(clock)
    request = servo_commands()
    v.verify(COMMANDS, SERVOS, request, signer(ALICE, clock).sign(COMMANDS, SERVOS, request))
    v.verify(COMMANDS, SERVOS, request, signer(CYCLE, clock).sign(COMMANDS, SERVOS, request), NODE)
    assert v.accepted == 2


def test_counters_are_per_interface_too() -> None:
    """A signer's counter grows across interfaces; the receiver may check a later service call
    before an earlier topic message (two callback groups): both are accepted, replays are not."""
    clock = Wall()
    s, v = signer(ALICE, clock), verifier(clock)
    request = servo_commands()
    torque = {"ids": [1], "enable": True}
    earlier = s.sign(COMMANDS, SERVOS, request)
    later = s.sign("servo/set_torque", TORQUE, torque)
    v.verify("servo/set_torque", TORQUE, torque, later)
    v.verify(COMMANDS, SERVOS, request, earlier)
    assert refused(v, request, earlier).check is Check.REPLAY
    with pytest.raises(AuthError) as e:
        v.verify("/servo/set_torque", TORQUE, torque, later)  # one spelling of a name
    assert e.value.check is Check.REPLAY and "on servo/set_torque" in e.value.reason


def test_a_refused_message_moves_no_counter_and_is_counted_once_per_cause() -> None:
    clock = Wall()
    s, v = signer(ALICE, clock), verifier(clock)
    request = servo_commands()
    good = s.sign(COMMANDS, SERVOS, request)
    forged = Authenticator("alice", 2**64 - 1, good.stamp, bytes(32))
    firsts = []
    for _ in range(3):
        e = refused(v, request, forged)
        firsts.append(v.first_refusal(e))
    assert firsts == [True, False, False]
    assert v.refusals[Check.BAD_MAC] == 3
    assert v.verify(COMMANDS, SERVOS, request, good).counter == 1  # still accepted


def test_the_signer_refuses_a_key_the_robot_would_refuse() -> None:
    clock = Wall()
    with pytest.raises(AuthError, match="revoked"):
        signer(OLD, clock).sign(COMMANDS, SERVOS, servo_commands())
    with pytest.raises(AuthError, match="expired after 2026-12-22"):
        signer(LAPSED, clock).sign(COMMANDS, SERVOS, servo_commands())


def test_a_misfit_request_spends_no_counter() -> None:
    clock = Wall()
    s = signer(ALICE, clock)
    with pytest.raises(CanonicalError):
        s.sign(COMMANDS, SERVOS, {"header": {}})
    assert s.sign(COMMANDS, SERVOS, servo_commands()).counter == 1


def test_a_verifier_needs_a_window() -> None:
    with pytest.raises(ConfigError, match="window_s"):
        verifier(Wall(), window_s=0.0)


# ----- the MAC follows every field ----------------------------------------------------------------


def _leaves(value: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _leaves(v, (*path, k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in _leaves(v, (*path, i))]
    return [path]


def _set(value: Any, path: tuple[Any, ...], new: Any) -> None:
    for step in path[:-1]:
        value = value[step]
    value[path[-1]] = new


def _changed(old: Any, draw: Any) -> Any:
    if isinstance(old, bool):
        return not old
    if isinstance(old, int):
        return draw(st.integers(0, 255).filter(lambda x: x != old))
    if isinstance(old, float):
        bits = struct.pack(">d", old)
        return draw(st.floats().filter(lambda x: struct.pack(">d", x) != bits))
    return old + draw(st.text(min_size=1, max_size=3))


_goal = st.floats(-10.0, 10.0)


@settings(max_examples=200, deadline=None)
@given(st.data(), _goal)
def test_a_field_change_changes_the_mac(data: st.DataObject, goal: float) -> None:
    clock = Wall()
    request = servo_commands(goal)
    auth = signer(CYCLE, clock).sign(COMMANDS, SERVOS, request)
    path = data.draw(st.sampled_from(_leaves(request)))
    tampered = copy.deepcopy(request)
    old: Any = request
    for step in path:
        old = old[step]
    _set(tampered, path, _changed(old, data.draw))
    again = Signer(CYCLE, CounterReserve(None), NS, clock).sign(COMMANDS, SERVOS, tampered)
    assert again.counter == auth.counter and again.stamp == auth.stamp
    assert again.mac != auth.mac
    e = refused(verifier(clock), tampered, auth, roles=NODE)
    assert e.check is Check.BAD_MAC


def test_adding_or_dropping_an_element_changes_the_mac() -> None:
    clock = Wall()
    request = servo_commands()
    auth = signer(CYCLE, clock).sign(COMMANDS, SERVOS, request)
    v = verifier(clock)
    fewer = copy.deepcopy(request)
    fewer["commands"].pop()
    more = copy.deepcopy(request)
    more["commands"].append(copy.deepcopy(request["commands"][0]))
    for changed in (fewer, more):
        assert refused(v, changed, auth, roles=NODE).check is Check.BAD_MAC


# ----- counters across restarts -------------------------------------------------------------------


def test_a_replay_after_the_receiver_restarts(tmp_path: Path) -> None:
    clock = Wall()
    path = tmp_path / "seen.json"
    s = signer(ALICE, clock)
    request = servo_commands()
    captured = s.sign(COMMANDS, SERVOS, request)
    verifier(clock, SeenCounters(path)).verify(COMMANDS, SERVOS, request, captured)
    clock.t += 0.5
    restarted = verifier(clock, SeenCounters(path))
    e = refused(restarted, request, captured)
    assert e.check is Check.REPLAY
    assert (
        restarted.verify(COMMANDS, SERVOS, request, s.sign(COMMANDS, SERVOS, request)).counter == 2
    )
    assert json.loads(path.read_text())["counters"]["alice"][COMMANDS]["counter"] == 2


def test_a_lagging_receiver_refuses_what_was_signed_before_it_restarted(tmp_path: Path) -> None:
    """A 50 Hz receiver writes its counters at most every flush_interval_s: after a crash the
    file may hold an older counter; messages stamped before the restart are refused anyway."""
    clock = Wall()
    path = tmp_path / "seen.json"
    s = signer(CYCLE, clock)
    request = servo_commands()
    v = verifier(clock, SeenCounters(path, flush_interval_s=10.0))
    sent = []
    for _ in range(5):
        clock.t += 0.02
        sent.append(s.sign(COMMANDS, SERVOS, request))
        v.verify(COMMANDS, SERVOS, request, sent[-1], NODE)
    assert v.seen.writes == 1  # the first only: the others wait for the interval
    assert json.loads(path.read_text())["counters"]["cycle"][COMMANDS]["counter"] == 1
    clock.t += 0.3  # crash, no flush; back up within the window of the captured messages
    back = verifier(clock, SeenCounters(path, flush_interval_s=10.0))
    for old in sent:
        e = refused(back, request, old, roles=NODE)
        assert e.check is Check.STAMP and "before this receiver started" in e.reason
    fresh = s.sign(COMMANDS, SERVOS, request)
    assert back.verify(COMMANDS, SERVOS, request, fresh, NODE).counter == 6
    assert refused(back, request, sent[-1], roles=NODE).check is Check.REPLAY
    back.flush()
    assert json.loads(path.read_text())["counters"]["cycle"][COMMANDS]["counter"] == 6


def test_the_signer_resumes_above_every_counter_it_used(tmp_path: Path) -> None:
    clock = Wall()
    path = tmp_path / "next.json"
    v = verifier(clock, SeenCounters(tmp_path / "seen.json"))
    request = servo_commands()
    first = Signer(ALICE, CounterReserve(path, block=4), NS, clock)
    used = [first.sign(COMMANDS, SERVOS, request).counter for _ in range(6)]
    assert used == [1, 2, 3, 4, 5, 6] and first.counters.writes == 2
    # The signer dies (a crash: counters 7 and 8 reserved, never used) and starts again.
    again = Signer(ALICE, CounterReserve(path, block=4), NS, clock)
    auth = again.sign(COMMANDS, SERVOS, request)
    assert auth.counter == 9
    v.verify(COMMANDS, SERVOS, request, auth)
    # One command after another from the same key file (the CLI) keeps counting up.
    for expected in (13, 14):
        cli = Signer(ALICE, CounterReserve(path, block=1), NS, clock)
        auth = cli.sign(COMMANDS, SERVOS, request)
        assert auth.counter == expected
        v.verify(COMMANDS, SERVOS, request, auth)


def test_a_malformed_counter_file_is_an_error(tmp_path: Path) -> None:
    bad = tmp_path / "seen.json"
    bad.write_text(json.dumps({"schema": "hopper-auth-seen/1", "counters": {"a": {"counter": -1}}}))
    with pytest.raises(ConfigError, match="a on counter: malformed entry"):
        SeenCounters(bad)
    bad.write_text(json.dumps({"schema": "hopper-auth-next/1", "next": "7"}))
    with pytest.raises(ConfigError, match="next: malformed"):
        CounterReserve(bad).next()
    with pytest.raises(ConfigError, match="not a hopper-auth-seen/1"):
        SeenCounters(bad)
    with pytest.raises(ConfigError):
        SeenCounters(None, flush_interval_s=-1.0)
    with pytest.raises(ConfigError):
        CounterReserve(None, block=0)


def test_the_counter_space_ends(tmp_path: Path) -> None:
    path = tmp_path / "next.json"
    path.write_text(json.dumps({"schema": "hopper-auth-next/1", "next": 2**64 - 2}))
    with pytest.raises(ConfigError, match="rotate the key"):
        CounterReserve(path, block=4).next()


# ----- parameter sets -----------------------------------------------------------------------------


def test_only_an_approved_parameter_set_passes_once() -> None:
    gate = ParameterGate()
    assert gate.check({"lock_settle_s": 0.3}) == UNSIGNED_SET
    with gate.approve({"lock_settle_s": 0.3}):
        assert gate.check({"lock_settle_s": 0.4}) == UNSIGNED_SET
        assert gate.check({"lock_settle_s": 0.3, "x": 1}) == UNSIGNED_SET
        assert gate.check({"lock_settle_s": 0.3}) is None
        assert gate.check({"lock_settle_s": 0.3}) == UNSIGNED_SET  # consumed
    with gate.approve({"gains": [1.0, math.nan], "flag": True}):
        assert gate.check({"flag": 1, "gains": [1.0, math.nan]}) == UNSIGNED_SET  # 1 is not True
        assert gate.check({"flag": True, "gains": [1.0, math.nan]}) is None
    with gate.approve({"a": 1}):
        pass
    assert gate.check({"a": 1}) == UNSIGNED_SET  # approval ends with the block
    assert gate.refused == 6


def test_a_strangers_set_on_another_thread_is_refused_while_one_is_approved() -> None:
    gate = ParameterGate()
    results: list[str | None] = []
    with gate.approve({"a": 1.0}):
        t = threading.Thread(target=lambda: results.append(gate.check({"b": 2.0})))
        t.start()
        t.join()
        assert gate.check({"a": 1.0}) is None
    assert results == [UNSIGNED_SET]


def test_a_lagging_store_can_write_on_another_thread(tmp_path: Path) -> None:
    queued: list[Any] = []
    seen = SeenCounters(tmp_path / "seen.json", flush_interval_s=1.0, run_write=queued.append)
    seen.record("cycle", COMMANDS, 1, T0, now_s=0.0)
    seen.record("cycle", COMMANDS, 2, T0, now_s=0.5)
    assert len(queued) == 1 and not (tmp_path / "seen.json").exists()
    queued.pop()()  # the background writer runs it
    assert SeenCounters(tmp_path / "seen.json").last("cycle", COMMANDS) == 1
    seen.flush(1.0)
    queued.pop()()
    assert SeenCounters(tmp_path / "seen.json").last("cycle", COMMANDS) == 2


def test_the_node_settings_are_checked() -> None:
    assert AuthConfig().window_s == 2.0 and AuthConfig().required
    with pytest.raises(ConfigError, match="window_s"):
        AuthConfig(window_s=0.0)
