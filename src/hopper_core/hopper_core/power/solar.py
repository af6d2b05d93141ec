"""Solar panel: power, harvested energy and an irradiance estimate from the panel's V and I."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hopper_core.errors import ConfigError


@dataclass(frozen=True)
class SolarParams:
    area_m2: float = 0.018  # ultra-thin monocrystalline cells on the trunk
    efficiency: float = 0.20  # cell efficiency at the maximum power point
    tracking_efficiency: float = 0.85  # charger's share of the maximum power it extracts
    min_voltage_v: float = 1.0  # below this the panel is dark

    def __post_init__(self) -> None:
        for name in ("area_m2", "efficiency", "tracking_efficiency"):
            value = getattr(self, name)
            if not value > 0.0:
                raise ConfigError(f"{name} must be > 0, got {value}")


@dataclass(frozen=True)
class SolarEstimate:
    voltage_v: float
    current_a: float
    power_w: float
    irradiance_w_m2: float  # NaN when the panel is dark or the reading is invalid
    harvested_j: float
    charging: bool


class SolarTracker:
    """Integrates harvested energy; estimates irradiance from the delivered power."""

    def __init__(self, params: SolarParams) -> None:
        self.params = params
        self.harvested_j = 0.0

    def update(self, voltage_v: float, current_a: float, dt_s: float) -> SolarEstimate:
        if not (math.isfinite(voltage_v) and math.isfinite(current_a)) or dt_s < 0.0:
            return SolarEstimate(voltage_v, current_a, math.nan, math.nan, self.harvested_j, False)
        power = max(0.0, voltage_v) * max(0.0, current_a)
        self.harvested_j += power * dt_s
        dark = voltage_v < self.params.min_voltage_v
        p = self.params
        irradiance = (
            math.nan if dark else power / (p.area_m2 * p.efficiency * p.tracking_efficiency)
        )
        return SolarEstimate(voltage_v, current_a, power, irradiance, self.harvested_j, power > 0.0)
