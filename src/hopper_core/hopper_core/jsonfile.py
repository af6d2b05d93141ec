"""One JSON record in a file, written so that a power cut leaves the old one or the new one.

The record goes to a temporary file in the same directory, is flushed and fsync'd, renamed over
the old one, and the directory is fsync'd. The cycle's durable state and the power monitor's
harvest total are written this way; each names its own schema and checks its own fields.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

from hopper_core.errors import ConfigError


def write_atomic(path: str | Path, schema: str, data: dict[str, Any]) -> None:
    """Write ``{"schema": schema, **data}`` atomically (NaN is not JSON: pass None for it)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump({"schema": schema, **data}, f, allow_nan=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    with contextlib.suppress(OSError):  # not every filesystem lets a directory be fsync'd
        fd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def read_record(path: str | Path, schema: str, what: str) -> dict[str, Any] | None:
    """The record's fields, None if there is no file; ConfigError (with the reason) if it is
    unreadable or not a ``schema`` record. ``what`` names it in the message."""
    target = Path(path)
    if not target.exists():
        return None
    try:
        data = json.loads(target.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ConfigError(f"{what} {target} unreadable: {e}") from e
    if not isinstance(data, dict) or data.get("schema") != schema:
        raise ConfigError(f"{what} {target}: not a {schema} record")
    return {k: v for k, v in data.items() if k != "schema"}


__all__ = ["read_record", "write_atomic"]
