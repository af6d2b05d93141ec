"""The cost of authenticating one message (issue 23): sign and verify, per message and at 50 Hz.

The message is what the cycle sends the servo driver at up to 50 Hz: a ``hopper_msgs/
ServoCommands`` with one command per servo of the servo table, its schema built from rosidl's
field types as the nodes will build it. Measured, each as the median of ``--repeats`` runs of
``--n`` messages, in microseconds per message:

- ``encode``: the canonical bytes alone (from the rosidl message, read by field name);
- ``sign``: counter (reserved 256 ahead, on disk), stamp, encoding, HMAC-SHA256;
- ``verify``: the checks with the counters in memory, written through (an atomic, fsync'd JSON
  write per accepted message: what a low-rate service uses) and lagging (written at most once a
  second: what a 50 Hz stream uses);
- ``to_data``: the conversion to plain dicts (``hopper_ros.msgconv.to_data``), for comparison:
  the core reads a rosidl message by attribute, so a node need not convert.

Then each path's share of the 20 ms period at 50 Hz (the cycle signs, the driver verifies). Usage:
python benchmarks/bench_auth.py [--n N] [--repeats R] [--servos K]
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from hopper_core import names
from hopper_core.auth import (
    CounterReserve,
    Key,
    KeyStore,
    Role,
    SeenCounters,
    Signer,
    Struct,
    Verifier,
    encode,
)
from hopper_msgs.msg import ServoCommand, ServoCommands
from hopper_ros.msgconv import message_class, to_data

RATE_HZ = 50.0
Run = Callable[[object], None]


def schema_of(cls: type) -> Struct:
    def resolve(name: str) -> dict[str, str]:
        return dict(message_class(name).get_fields_and_field_types())

    return Struct.from_field_types(
        f"hopper_msgs/{cls.__name__}", cls.get_fields_and_field_types(), resolve
    )


def per_message_us(
    run: Callable[[object], None], n: int, repeats: int, setup: Callable[[int], object] = int
) -> float:
    """Median over ``repeats`` of the time of ``run(setup(n))`` (``setup`` untimed), per
    message, in microseconds."""
    times = []
    for _ in range(repeats):
        prepared = setup(n)
        t0 = time.perf_counter()
        run(prepared)
        times.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--n", type=int, default=2000, help="messages per run")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--servos", type=int, default=4, help="commands per message")
    args = ap.parse_args()

    msg = ServoCommands(
        commands=[
            ServoCommand(id=i + 1, mode=0, goal=0.1 * i, speed=1.0, torque_limit=math.nan)
            for i in range(args.servos)
        ]
    )
    schema = schema_of(ServoCommands)
    key = Key("cycle", bytes(range(32)), "the stack", Role.NODE, dt.date(2099, 1, 1))
    keys = KeyStore([key])
    roles = (Role.NODE,)
    topic = names.SERVO_COMMANDS
    tmp = Path(tempfile.mkdtemp(prefix="bench-auth-"))
    signer = Signer(key, CounterReserve(tmp / "next.json", block=256), "/", time.time)

    def signed(n: object) -> list[object]:
        assert isinstance(n, int)
        return [signer.sign(topic, schema, msg) for _ in range(n)]

    def verify_all(seen: Callable[[], SeenCounters]) -> tuple[Callable[[int], object], Run]:
        def setup(n: int) -> object:
            # started before the signing; a window of an hour: the written-through run takes
            # seconds on a busy disk, and this measures the cost, not the freshness
            verifier = Verifier(keys, seen(), "/", time.time, window_s=3600.0)
            return verifier, signed(n)

        def run(prepared: object) -> None:
            verifier, auths = prepared  # type: ignore[misc]
            for auth in auths:
                verifier.verify(topic, schema, msg, auth, roles)

        return setup, run

    fig: dict[str, float] = {}
    fig["encode"] = per_message_us(
        lambda n: [encode(schema, msg) for _ in range(int(n))],
        args.n,
        args.repeats,  # type: ignore[call-overload]
    )
    fig["to_data"] = per_message_us(
        lambda n: [to_data(msg) for _ in range(int(n))],
        args.n,
        args.repeats,  # type: ignore[call-overload]
    )
    fig["sign"] = per_message_us(signed, args.n, args.repeats)
    for label, seen in (
        ("verify, counters in memory", lambda: SeenCounters(None)),
        ("verify, counters written through", lambda: SeenCounters(tmp / "seen-wt.json")),
        ("verify, counters written <= 1 Hz", lambda: SeenCounters(tmp / "seen-1hz.json", 1.0)),
    ):
        n = args.n if "through" not in label else max(50, args.n // 10)
        setup, run = verify_all(seen)
        fig[label] = per_message_us(run, n, args.repeats, setup=setup)

    size = len(encode(schema, msg))
    print(
        f"bench_auth: hopper_msgs/ServoCommands with {args.servos} commands ({size} bytes encoded)"
    )
    print(f"  {'path':40s} {'us/msg':>9s} {'% of 50 Hz':>16s}")
    for label, us in fig.items():
        print(f"  {label:40s} {us:9.1f} {us * 1e-6 * RATE_HZ * 100:16.3f}")
    link = fig["sign"] + fig["verify, counters written <= 1 Hz"]
    print(
        f"  sign + verify (stream: lagging store)   {link:9.1f} {link * 1e-6 * RATE_HZ * 100:16.3f}"
    )
    print(
        "  (% of 50 Hz: the share of each 20 ms period spent; the written-through store's time is\n"
        "   mostly waiting for fsync, not CPU, and it blocks the callback: streams use <= 1 Hz)"
    )
    print(f"  signer writes: {signer.counters.writes} for {signer.counters.next() - 1} counters")


if __name__ == "__main__":
    main()
