"""Helpers for the in-process (nodes) and process (system) test tiers."""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from typing import Any

from rclpy.executors import Executor


def spin_until(executor: Executor, predicate: Callable[[], bool], timeout_s: float) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` passes; return the predicate."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()


def _slot_value(slot: Any, seed: int, label: str) -> Any:
    from rosidl_parser import definition as d

    if isinstance(slot, d.BasicType):
        t = slot.typename
        if t == "boolean":
            return seed % 2 == 1
        if t in ("octet", "byte"):
            return bytes([seed % 256])
        if t == "char":
            return chr(65 + seed % 26)
        if t in ("float", "double"):
            return seed + 0.25
        return seed % 100 + 1
    if isinstance(slot, (d.UnboundedString, d.BoundedString, d.UnboundedWString, d.BoundedWString)):
        return f"{label}-{seed}"
    if isinstance(slot, d.NamespacedType):
        module = importlib.import_module(".".join(slot.namespaces))
        return sample_message(getattr(module, slot.name), seed + 1)
    if isinstance(slot, d.Array):
        return [_slot_value(slot.value_type, seed + i, label) for i in range(slot.size)]
    if isinstance(slot, (d.UnboundedSequence, d.BoundedSequence)):
        n = 3 if isinstance(slot, d.UnboundedSequence) else min(3, slot.maximum_size)
        # An octet sequence as rclpy hands one back (a list of one-byte bytes), so a message
        # compares equal after crossing processes (rcl_interfaces/ParameterValue has one).
        return [_slot_value(slot.value_type, seed + i, label) for i in range(n)]
    raise TypeError(f"no sample for slot type {slot!r}")


def sample_message(cls: Any, seed: int) -> Any:
    """An instance of message class ``cls`` with every field set to a non-default value."""
    msg = cls()
    for (name, _), slot in zip(
        cls.get_fields_and_field_types().items(), cls.SLOT_TYPES, strict=True
    ):
        setattr(msg, name, _slot_value(slot, seed + len(name), name))
    return msg


def fast_servo_table(stroke_s: float) -> str:
    """A copy of the packaged servo table whose screw runs the nut's stroke in ``stroke_s``
    (a coarser lead), written to a temporary file; its path."""
    import math
    import tempfile

    import yaml

    from hopper_core.params import load_params
    from hopper_core.robot import NO_LOAD_SPEED_RAD_S, default_table_path
    from hopper_core.world import nut_stroke_m

    doc = yaml.safe_load(default_table_path().read_text())
    lead = 2 * math.pi * nut_stroke_m(load_params()) / (NO_LOAD_SPEED_RAD_S * stroke_s)
    for entry in doc["servos"]:
        if entry.get("role") == "screw":
            entry["lead_m"] = lead
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        yaml.safe_dump(doc, f)
    return f.name
