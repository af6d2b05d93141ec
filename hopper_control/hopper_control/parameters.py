"""Parameters declared once, from a table: default, type, description with units, bounds.

Every node of the stack keeps one ``PARAMETERS`` table and calls :func:`declare_table`, so a
parameter's type, unit and range live in one place (STYLE rule 9) and YAML keys are checked
against the same declarations (tests/nodes/test_parameter_files.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node

#: (default, rcl_interfaces/ParameterType, description with unit, (low, high) or None)
ParamSpec = tuple[Any, int, str, tuple[float, float] | None]

T = ParameterType


def descriptor(
    name: str, ptype: int, text: str, bounds: tuple[float, float] | None
) -> ParameterDescriptor:
    """The ParameterDescriptor of one table row (a range only for numeric types)."""
    d = ParameterDescriptor(name=name, type=ptype, description=text)
    if bounds is not None and ptype == T.PARAMETER_INTEGER:
        d.integer_range = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=0)]
    elif bounds is not None and ptype == T.PARAMETER_DOUBLE:
        d.floating_point_range = [
            FloatingPointRange(from_value=bounds[0], to_value=bounds[1], step=0.0)
        ]
    return d


def declare_table(node: Node, table: Mapping[str, ParamSpec]) -> dict[str, Any]:
    """Declare every row on ``node``; return the values (overrides and YAML applied)."""
    values = {}
    for name, (default, ptype, text, bounds) in table.items():
        values[name] = node.declare_parameter(
            name, default, descriptor(name, ptype, text, bounds)
        ).value
    return values
