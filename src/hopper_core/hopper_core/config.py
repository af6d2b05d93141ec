"""Parameters declared once: a core config dataclass field carries its unit, range and text.

A field made with :func:`param` is a parameter of the node that owns the config; the ROS
helpers (``hopper_ros.parameters``) turn the same metadata into ROS parameter descriptors, so
a new parameter is one field here plus its YAML line. :func:`check` enforces the ranges and is
called from the config's ``__post_init__``; :func:`replace_checked` applies a change at run
time or refuses it with the reason.

    @dataclass(frozen=True)
    class PumpConfig:
        rate_hz: float = param(50.0, "Hz", "control loop rate", 1.0, 1000.0)

        def __post_init__(self) -> None:
            check(self)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hopper_core.errors import ConfigError

_KEY = "hopper_param"


@dataclass(frozen=True, slots=True)
class ParamInfo:
    """What a parameter means: unit, description, inclusive range, whether it may change live."""

    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    live: bool = False  # True: applied at run time; False: read-only once the node runs

    @property
    def text(self) -> str:
        """One line for a descriptor: description, unit and range."""
        unit = f", {self.unit}" if self.unit else ""
        rng = "" if self.low is None and self.high is None else f" [{self.low}, {self.high}]"
        return f"{self.description}{unit}{rng}"


def param(
    default: Any,
    unit: str,
    description: str,
    low: float | None = None,
    high: float | None = None,
    *,
    live: bool = False,
) -> Any:
    """A dataclass field that is a node parameter (see the module docstring)."""
    info = ParamInfo(unit, description, low, high, live)
    if isinstance(default, list | dict):
        return field(default_factory=lambda: type(default)(default), metadata={_KEY: info})
    return field(default=default, metadata={_KEY: info})


def field_like(cls: type[Any], name: str) -> Any:
    """A dataclass field with the default and parameter metadata of ``cls``'s field ``name``:
    one declaration, taken into another config (the world's ``site_*``, the solar tracker's
    ``max_dt_s``)."""
    f = {x.name: x for x in dataclasses.fields(cls)}[name]
    return dataclasses.field(default=f.default, metadata=f.metadata)


@dataclass(frozen=True, slots=True)
class ParamField:
    name: str
    default: Any
    info: ParamInfo


def param_fields(cls: type[Any]) -> list[ParamField]:
    """The parameter fields of a config dataclass, in declaration order."""
    out = []
    for f in dataclasses.fields(cls):
        info = f.metadata.get(_KEY)
        if info is None:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:  # pragma: no cover - every parameter has a default
            raise ConfigError(f"{cls.__name__}.{f.name}: a parameter needs a default")
        out.append(ParamField(f.name, default, info))
    return out


def check(config: Any) -> None:
    """ConfigError naming the field, its value and its range, for the first field out of range."""
    for pf in param_fields(type(config)):
        value = getattr(config, pf.name)
        values = value if isinstance(value, list | tuple) else [value]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float):
                continue
            lo, hi = pf.info.low, pf.info.high
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"{pf.name} = {v}: must be finite ({pf.info.text})")
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                raise ConfigError(f"{pf.name} = {v} outside [{lo}, {hi}] {pf.info.unit}".rstrip())


def coerce(cls: type[Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """Values converted to the fields' types where that loses nothing (an int for a float)."""
    defaults = {pf.name: pf.default for pf in param_fields(cls)}
    out: dict[str, Any] = {}
    for name, given in values.items():
        d = defaults.get(name)
        v = given
        if isinstance(d, float) and isinstance(given, int) and not isinstance(given, bool):
            v = float(given)
        elif isinstance(d, list) and isinstance(given, list | tuple):
            v = [float(x) if isinstance(x, int) and not isinstance(x, bool) else x for x in given]
        out[name] = v
    return out


def replace_checked(config: Any, **changes: Any) -> Any:
    """A copy with ``changes`` applied, or ConfigError saying why not (unknown, read-only, range)."""
    fields_by_name = {pf.name: pf for pf in param_fields(type(config))}
    for name in changes:
        pf = fields_by_name.get(name)
        if pf is None:
            raise ConfigError(f"{name}: not a parameter of {type(config).__name__}")
        if not pf.info.live:
            raise ConfigError(f"{name}: read-only while running (restart the node to change it)")
    try:
        return dataclasses.replace(config, **coerce(type(config), changes))
    except TypeError as e:
        raise ConfigError(str(e)) from e
