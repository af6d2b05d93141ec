"""What the cycle must not forget across a restart, written atomically.

The cycle node writes a :class:`CycleRecord` on every change that matters (phase, charge
estimate, hop count, heading, position estimate, fault): to a temporary file in the same
directory, flushed and fsync'd, renamed over the old one, and the directory fsync'd
(:mod:`hopper_core.jsonfile`), so after a power cut the file holds either the old record or the
new one, never a torn one. On start the node restores it and checks it against the switches
(:meth:`CycleController.restore`); it never releases on its own.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from hopper_core.errors import ConfigError
from hopper_core.jsonfile import read_record, write_atomic

SCHEMA = "hopper-cycle-state/1"


@dataclass(frozen=True)
class CycleRecord:
    """The cycle's durable state (SI units; NaN = unknown)."""

    phase: str
    charge_level: float  # 0..1, NaN when unknown
    charge_confidence: str  # "end stop", "integrated", "restored", "unknown"
    hop_count: int
    heading_rad: float
    steering_rad: float = math.nan  # the steering servo's angle the heading took in, NaN unknown
    x_m: float = math.nan  # the dead-reckoned position (odom frame), NaN when unknown
    y_m: float = math.nan
    travelled_m: float = 0.0  # distance dead-reckoned so far (the position's uncertainty)
    odometry_hop: int = -1  # the hop the position was last moved for (-1: none known)
    fault_code: int = 0
    fault_text: str = ""
    saved_at_s: float = math.nan  # the writer's clock, for the reader's information


def position_after_restart(record: CycleRecord, hops: int) -> tuple[float, float]:
    """The position to resume from, given the ``hops`` made by the restart: the record's,
    when it was moved for the last of them; unknown (NaN) when a hop flew that the dead
    cycle never dead-reckoned (killed in flight, or a release it did not see)."""
    if record.odometry_hop != hops:
        return math.nan, math.nan
    return record.x_m, record.y_m


def hops_after_restart(record: CycleRecord, pawl_engaged: bool) -> int:
    """Hops made by the time of a restart: the record's count, and one more if the record was
    saved in RELEASE (the pawl being tripped, the hop not yet counted) and the pawl no longer
    holds the spring: the release that cycle ordered happened after it died."""
    released = record.phase == "RELEASE" and not pawl_engaged
    return record.hop_count + (1 if released else 0)


@dataclass
class UnseenRelease:
    """A release the cycle ordered (RELEASE) but lost sight of before TAKEOFF counted it (the
    board's input died and a fault latched meanwhile): :meth:`update` says, once per release,
    when a live board report shows the pawl free (the hop happened). One that shows the pawl
    still engaged when the cycle is back in a phase of its own never happened."""

    pending: bool = False

    def update(self, phase: str, pawl_engaged: bool, board_live: bool) -> bool:
        """True exactly when an unseen release is found to have happened (count the hop)."""
        if phase == "RELEASE":
            self.pending = True
        elif phase == "TAKEOFF" or not self.pending:
            self.pending = False  # TAKEOFF counts the hop itself
        elif board_live and not pawl_engaged:
            self.pending = False
            return True
        elif phase != "FAULT":
            self.pending = False  # reset to LOCKED: the pawl held, no hop
        return False


def _encode(value: Any) -> Any:
    return None if isinstance(value, float) and math.isnan(value) else value


def save(path: str | Path, record: CycleRecord) -> None:
    """Write ``record`` atomically (see :mod:`hopper_core.jsonfile`)."""
    write_atomic(path, SCHEMA, {k: _encode(v) for k, v in asdict(record).items()})


def load(path: str | Path) -> CycleRecord | None:
    """The saved record, None if there is none; ConfigError (with the reason) if it is bad."""
    target = Path(path)
    data = read_record(target, SCHEMA, "cycle state")
    if data is None:
        return None
    values: dict[str, Any] = {}
    for f in fields(CycleRecord):
        if f.name not in data:
            continue  # an older writer: the field's default (or a TypeError below)
        v = data[f.name]
        values[f.name] = math.nan if v is None and f.type in ("float", float) else v
    try:
        record = CycleRecord(**values)
    except TypeError as e:
        raise ConfigError(f"cycle state {target}: {e}") from e
    if not isinstance(record.hop_count, int) or record.hop_count < 0:
        raise ConfigError(f"cycle state {target}: hop_count {record.hop_count!r}")
    return record
