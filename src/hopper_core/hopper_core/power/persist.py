"""What the power monitor keeps across a restart: the energy the panel has harvested so far.

Written atomically (:mod:`hopper_core.jsonfile`) every ``state_period_s`` and when the node
stops; restored at start, so a restart (or a power cut) loses at most one period of harvest
instead of the whole day's total. The battery's charge is not kept: it is re-estimated from the
pack's voltage at start, which is what the pack holds now, whatever happened while the node
was down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hopper_core.errors import ConfigError
from hopper_core.jsonfile import read_record, write_atomic

SCHEMA = "hopper-power-state/1"


@dataclass(frozen=True)
class PowerRecord:
    """The power monitor's durable state (SI units)."""

    harvested_j: float  # solar energy harvested since the first start (J, finite, >= 0)
    saved_at_s: float = math.nan  # the writer's clock, for the reader's information


def save(path: str | Path, record: PowerRecord) -> None:
    """Write ``record`` atomically; a harvest total that is not a finite, non-negative energy
    is refused (ValueError), never written."""
    if not (math.isfinite(record.harvested_j) and record.harvested_j >= 0.0):
        raise ValueError(f"harvested energy {record.harvested_j!r} J is not a total to keep")
    saved = record.saved_at_s if math.isfinite(record.saved_at_s) else None
    write_atomic(path, SCHEMA, {"harvested_j": record.harvested_j, "saved_at_s": saved})


def load(path: str | Path) -> PowerRecord | None:
    """The saved record, None if there is none; ConfigError (with the reason) if it is bad."""
    data = read_record(path, SCHEMA, "power state")
    if data is None:
        return None
    harvested = data.get("harvested_j")
    if isinstance(harvested, bool) or not isinstance(harvested, (int, float)):
        raise ConfigError(f"power state {path}: harvested_j {harvested!r} is not a number")
    if not (math.isfinite(harvested) and harvested >= 0.0):
        raise ConfigError(f"power state {path}: harvested_j {harvested!r} J is not a total")
    saved = data.get("saved_at_s")
    saved_at = float(saved) if isinstance(saved, (int, float)) and saved is not True else math.nan
    return PowerRecord(float(harvested), saved_at)


__all__ = ["SCHEMA", "PowerRecord", "load", "save"]
