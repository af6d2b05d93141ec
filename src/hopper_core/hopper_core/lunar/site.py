"""Where and when the robot is, as parameters: the site, and the UTC instant of a clock's zero.

:class:`SiteParams` is declared once here; the simulated world takes its fields flat under
``site_`` (:func:`field_like`: the same default, unit, range and text) and the power monitor
under ``site.``, so the world's sun and the planner's forecast come from one declaration.

The default is a site where the sun is up at the default epoch, so the two-hop mission of
``make run`` flies in daylight: the Earth (the simulator's default gravity is the Earth's) at
0 N 0 E on the 2026 March equinox at 09:00 UTC: 08:53 local solar time, the sun 43 deg up in
the east and climbing (2.0 W on the upright panel, 3.2 W at noon). A lunar site is ``body: moon`` (and the Moon's gravity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

from hopper_core.config import check, field_like, param
from hopper_core.errors import ConfigError
from hopper_core.lunar.sun import Body, Site, j2000_seconds

__all__ = ["SiteParams", "field_like", "parse_utc"]


def parse_utc(text: str) -> datetime:
    """A timezone-aware datetime from ISO 8601 text (``Z`` or an offset required)."""
    try:
        when = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError as e:
        raise ConfigError(f"not an ISO 8601 date and time: {text!r}") from e
    if when.tzinfo is None:
        raise ConfigError(f"a UTC instant needs its offset (Z or +00:00): {text!r}")
    return when


@dataclass(frozen=True)
class SiteParams:
    """The robot's site and the UTC instant of its clock's zero (see the module docstring)."""

    body: str = param("earth", "", "body the robot stands on: moon, earth or mars")
    latitude_deg: float = param(0.0, "deg", "site latitude, planetocentric, north +", -90.0, 90.0)
    longitude_deg: float = param(0.0, "deg", "site longitude, east +", -360.0, 360.0)
    slope_deg: float = param(0.0, "deg", "terrain slope from level", 0.0, 89.0)
    slope_azimuth_deg: float = param(
        0.0, "deg", "direction the slope falls to, clockwise from north", -360.0, 360.0
    )
    epoch_utc: str = param("2026-03-20T09:00:00Z", "", "UTC instant (ISO 8601) of the clock's zero")

    def __post_init__(self) -> None:
        check(self)
        if self.body not in {b.value for b in Body}:
            raise ConfigError(f"body must be one of moon, earth, mars; got {self.body!r}")
        parse_utc(self.epoch_utc)

    @property
    def site(self) -> Site:
        return Site(
            Body(self.body),
            self.latitude_deg,
            self.longitude_deg,
            self.slope_deg,
            self.slope_azimuth_deg,
        )

    @property
    def epoch_s(self) -> float:
        """The clock's zero as seconds since 2000-01-01T12:00:00 UTC (the sun's time)."""
        return j2000_seconds(parse_utc(self.epoch_utc))

    def at(self, clock_s: float) -> float:
        """The sun's time (seconds since 2000-01-01T12:00:00 UTC) at ``clock_s`` of the clock."""
        if not math.isfinite(clock_s):
            raise ConfigError(f"clock time must be finite, got {clock_s}")
        return self.epoch_s + clock_s
