"""The hopper_msgs interfaces the cross-process test exercises: every one of them."""

from __future__ import annotations

from pathlib import Path

MSG_DIR = Path(__file__).resolve().parents[2] / "hopper_msgs"


def interface_names(kind: str) -> list[str]:
    """Names of the ``.msg``/``.srv``/``.action`` files of hopper_msgs (``kind`` = msg|srv|action)."""
    return sorted(p.stem for p in (MSG_DIR / kind).glob(f"*.{kind}"))
