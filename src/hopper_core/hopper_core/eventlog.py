"""Append-only event log: the durable record of what the robot did (JSON lines, fsync'd).

One event per line, written with a single ``write`` on an ``O_APPEND`` descriptor (no user-space
buffer to flush) and ``fsync``'d before :meth:`EventLog.append` returns: after a power cut or
``kill -9`` every line that was appended parses, and at most the line being written is torn.
:func:`read_events` parses every complete line and ignores a torn last one; opening a log again
cuts a torn tail off first, so the next line never fuses with it.

Time is the caller's: every call takes ``t`` (seconds, on whatever clock the caller documents,
e.g. the node's steady clock); this module never reads a clock. The file is bounded: when a
line would take it past ``max_bytes`` it is rotated (``events.jsonl`` -> ``events.jsonl.1`` ->
... -> ``events.jsonl.<backups>``, the oldest dropped), each rename made durable with an fsync
of the directory. Sequence numbers run on across rotations and restarts, so a reader sees a
gap if a whole file was lost. Non-finite floats (unknown values) are written as ``null``: the
file is strict JSON any tool can read.

    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "events.jsonl"
    >>> with EventLog(path) as log:
    ...     _ = log.phase(12.5, "IDLE", "RETRACT")
    ...     _ = log.refusal(13.0, 7, "charge 0.9 exceeds the energy budget")
    ...     _ = log.energy(20.0, hop=1, spring_j=7.4, electrical_j=31.0)
    >>> [(e["seq"], e["kind"]) for e in read_events(path)]
    [(0, 'phase'), (1, 'refusal'), (2, 'energy')]
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, TypeAlias

from hopper_core.closing import Closing

#: A JSON value as the log stores it.
EventValue: TypeAlias = "bool | int | float | str | list[EventValue] | dict[str, EventValue] | None"
Event = dict[str, EventValue]

#: Event kinds the stack writes (``kind`` is open: other components may add their own).
PHASE: Final = "phase"
REFUSAL: Final = "refusal"
FAULT: Final = "fault"
ENERGY: Final = "energy"
TAKEOFF: Final = "takeoff"
DROPPED: Final = "dropped"
OVERRIDE: Final = "override"
HIBERNATION: Final = "hibernation"

#: Keys every line carries; event fields may not reuse them.
RESERVED: Final = frozenset({"t", "seq", "kind"})

DEFAULT_MAX_BYTES: Final = 8 * 1024 * 1024
DEFAULT_BACKUPS: Final = 3


def _clean(value: object) -> EventValue:
    """``value`` as strict JSON: non-finite floats become ``None`` (unknown), tuples lists."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if hasattr(value, "__float__"):  # numpy scalars
        return _clean(float(value))
    raise TypeError(f"cannot log a {type(value).__name__} ({value!r})")


def encode(t: float, seq: int, kind: str, fields: Mapping[str, object]) -> bytes:
    """One log line (UTF-8, newline-terminated, no newline inside)."""
    clash = RESERVED & fields.keys()
    if clash:
        raise ValueError(f"event fields may not be named {sorted(clash)}")
    if not math.isfinite(t):
        raise ValueError(f"event time must be finite (t={t!r})")
    record: dict[str, EventValue] = {"t": float(t), "seq": seq, "kind": kind}
    record.update({k: _clean(v) for k, v in fields.items()})
    return (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")


@dataclass
class LogScan:
    """What a read found: the events in order, and what it skipped."""

    events: list[Event] = field(default_factory=list)
    torn_tail: bool = False  # the last line of the newest file was incomplete (ignored)
    bad_lines: int = 0  # complete lines that did not parse (should stay 0)


def _parse_lines(data: bytes, scan: LogScan, last_file: bool) -> None:
    lines = data.split(b"\n")
    tail = lines.pop()  # text after the last newline: empty, or a line cut short
    for raw in lines:
        if not raw.strip():
            continue
        try:
            event = json.loads(raw)
        except ValueError:
            scan.bad_lines += 1
            continue
        if isinstance(event, dict):
            scan.events.append(event)
        else:
            scan.bad_lines += 1
    if tail.strip():
        if last_file:
            scan.torn_tail = True
        else:
            scan.bad_lines += 1


def log_files(path: Path, backups: int = DEFAULT_BACKUPS) -> list[Path]:
    """The files of the log at ``path``, oldest first (rotated ones, then ``path``)."""
    rotated = [path.with_name(f"{path.name}.{i}") for i in range(backups, 0, -1)]
    return [p for p in [*rotated, path] if p.exists()]


def scan_log(path: Path | str, backups: int = DEFAULT_BACKUPS) -> LogScan:
    """Read every file of the log, oldest first; see :class:`LogScan`."""
    files = log_files(Path(path), backups)
    scan = LogScan()
    for i, f in enumerate(files):
        _parse_lines(f.read_bytes(), scan, last_file=i == len(files) - 1)
    return scan


def read_events(path: Path | str, backups: int = DEFAULT_BACKUPS) -> list[Event]:
    """Every complete event of the log at ``path`` (rotated files included), oldest first."""
    return scan_log(path, backups).events


def _complete_length(fd: int, size: int, block: int = 65536) -> int:
    """Length of the file's complete lines: up to and including its last newline."""
    end = size
    while end > 0:
        start = max(0, end - block)
        chunk = os.pread(fd, end - start, start)
        newline = chunk.rfind(b"\n")
        if newline >= 0:
            return start + newline + 1
        end = start
    return 0


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class EventLog(Closing):
    """Appends events to ``path``; see the module docstring.

    Each append costs one ``write`` and one ``fsync`` (milliseconds on flash): meant for events
    (phase changes, refusals, faults, one summary per hop), not for sensor streams.
    """

    def __init__(
        self,
        path: Path | str,
        max_bytes: int = DEFAULT_MAX_BYTES,
        backups: int = DEFAULT_BACKUPS,
    ) -> None:
        if max_bytes < 1024:
            raise ValueError(f"max_bytes must be at least 1024 (got {max_bytes})")
        if backups < 0:
            raise ValueError(f"backups must be >= 0 (got {backups})")
        self.path = Path(path)
        self.max_bytes = max_bytes
        self.backups = backups
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = None
        self._size = 0
        self._open()
        self._seq = self._next_seq()

    # -- file handling ------------------------------------------------------------------

    def _open(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        size = os.fstat(fd).st_size
        keep = _complete_length(fd, size)
        if keep != size:
            # A torn last line (power cut mid-write) would fuse with the next one: cut it off.
            os.ftruncate(fd, keep)
            os.fsync(fd)
            size = keep
        self._fd, self._size = fd, size

    def _next_seq(self) -> int:
        for f in reversed(log_files(self.path, self.backups)):
            scan = LogScan()
            _parse_lines(f.read_bytes(), scan, last_file=True)
            seqs = [seq for e in scan.events if isinstance(seq := e.get("seq"), int)]
            if seqs:
                return max(seqs) + 1
        return 0

    def _rotate(self) -> None:
        assert self._fd is not None
        os.close(self._fd)
        self._fd = None
        if self.backups == 0:
            self.path.unlink()
        else:
            for i in range(self.backups - 1, 0, -1):
                older = self.path.with_name(f"{self.path.name}.{i}")
                if older.exists():
                    older.replace(self.path.with_name(f"{self.path.name}.{i + 1}"))
            self.path.replace(self.path.with_name(f"{self.path.name}.1"))
        _fsync_dir(self.path.parent)
        self._open()
        _fsync_dir(self.path.parent)

    # -- writing ------------------------------------------------------------------------

    @property
    def next_seq(self) -> int:
        """The sequence number the next event will carry."""
        return self._seq

    def append(self, kind: str, t: float, **fields: object) -> Event:
        """Write one event durably (written and fsync'd on return); returns what was logged."""
        if self._fd is None:
            raise ValueError(f"event log {self.path} is closed")
        line = encode(t, self._seq, kind, fields)
        if self._size and self._size + len(line) > self.max_bytes:
            self._rotate()
        assert self._fd is not None
        view = memoryview(line)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        os.fsync(self._fd)
        self._size += len(line)
        self._seq += 1
        event: Event = json.loads(line)
        return event

    def phase(self, t: float, old: str, new: str, **fields: object) -> Event:
        """A phase change of the cycle (``old`` -> ``new``, the machine's state names)."""
        return self.append(PHASE, t, old=old, new=new, **fields)

    def refusal(self, t: float, code: int, reason: str, **fields: object) -> Event:
        """A refused command or goal: its ``ErrorCode`` value and the message the caller got."""
        return self.append(REFUSAL, t, code=code, reason=reason, **fields)

    def fault(self, t: float, code: int, text: str, **fields: object) -> Event:
        """A latched fault: its code and text."""
        return self.append(FAULT, t, code=code, text=text, **fields)

    def energy(self, t: float, hop: int, **joules: object) -> Event:
        """Energy of one hop (J; e.g. ``spring_j``, ``electrical_j``; NaN when unknown)."""
        return self.append(ENERGY, t, hop=hop, **joules)

    def takeoff(self, t: float, hop: int, source: str, **report: object) -> Event:
        """A takeoff report (``source`` predicted or simulated; speed m/s, angle rad, ...)."""
        return self.append(TAKEOFF, t, hop=hop, source=source, **report)

    def override(self, t: float, operation: str, said: str, **fields: object) -> Event:
        """The operator overrode a refusal for ``operation`` (what the refusal would have
        said: the energy planner's words)."""
        return self.append(OVERRIDE, t, operation=operation, said=said, **fields)

    def hibernation(self, t: float, state: str, words: str, **fields: object) -> Event:
        """The night's hibernation: ``state`` asked, asleep (the board's ACK) or awake."""
        return self.append(HIBERNATION, t, state=state, words=words, **fields)

    def dropped(self, t: float, stream: str, reason: str, count: int, **fields: object) -> Event:
        """Implausible samples dropped from ``stream`` (``count`` since the last such event)."""
        return self.append(DROPPED, t, stream=stream, reason=reason, count=count, **fields)

    def close(self) -> None:
        """Close the file; safe to call twice."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
