"""Solar panel: power, harvested energy and an irradiance estimate from the panel's V and I.

The tracker distrusts its input: a voltage or current outside what the board's channels can
report, or a power the configured panel cannot deliver even in full sun above the atmosphere,
is refused and counted; a time step outside ``0..max_dt_s`` is not integrated. The harvested
energy therefore stays finite whatever arrives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hopper_core.config import check, field_like, param
from hopper_core.errors import ConfigError
from hopper_core.power.battery import BatteryParams
from hopper_core.robot.board import CHANNEL_BY_NAME, channel_range

#: The solar constant: irradiance above the atmosphere, W/m^2. No panel on Earth sees more.
PEAK_IRRADIANCE_W_M2 = 1361.0
_VOLTAGE_RANGE = channel_range(CHANNEL_BY_NAME["solar_voltage"])
_CURRENT_RANGE = channel_range(CHANNEL_BY_NAME["solar_current"])


@dataclass(frozen=True)
class SolarParams:
    area_m2: float = param(0.018, "m^2", "area of the cells on the trunk", 1e-4, 10.0)
    efficiency: float = param(0.20, "", "cell efficiency at the maximum power point", 0.01, 1.0)
    tracking_efficiency: float = 0.85  # charger's share of the maximum power it extracts
    min_voltage_v: float = 1.0  # below this the panel is dark
    # Headroom over the panel's rated peak before a power is called impossible (cold cells and
    # edge-of-cloud enhancement exceed the rating briefly).
    power_margin: float = 1.5
    # The battery's bound: both estimators take the same samples, one gap rule for both.
    max_dt_s: float = field_like(BatteryParams, "max_dt_s")

    def __post_init__(self) -> None:
        check(self)
        for name in ("area_m2", "efficiency", "tracking_efficiency", "power_margin", "max_dt_s"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be > 0, got {value}")

    @property
    def max_power_w(self) -> float:
        """Most power the panel can plausibly deliver, W."""
        return self.area_m2 * PEAK_IRRADIANCE_W_M2 * self.efficiency * self.power_margin


@dataclass(frozen=True)
class SolarEstimate:
    voltage_v: float
    current_a: float
    power_w: float  # NaN when the reading is refused
    irradiance_w_m2: float  # NaN when the panel is dark or the reading is invalid
    harvested_j: float
    charging: bool
    fault: str = ""  # empty when the measurement was accepted and integrated


class SolarTracker:
    """Integrates harvested energy; estimates irradiance from the delivered power.

    ``rejected`` counts refused measurements, ``skipped`` plausible ones not integrated.
    """

    def __init__(self, params: SolarParams) -> None:
        self.params = params
        self.harvested_j = 0.0
        self.rejected = 0
        self.skipped = 0

    def implausible(self, voltage_v: float, current_a: float) -> str:
        """Why the panel cannot have produced this measurement; empty if it can."""
        if not (math.isfinite(voltage_v) and math.isfinite(current_a)):
            return f"invalid solar measurement (V={voltage_v}, I={current_a})"
        for label, value, (lo, hi), unit in (
            ("voltage", voltage_v, _VOLTAGE_RANGE, "V"),
            ("current", current_a, _CURRENT_RANGE, "A"),
        ):
            if not lo <= value <= hi:
                return f"solar {label} {value:.6g} {unit} outside the channel's [{lo:g}, {hi:g}]"
        power = voltage_v * current_a
        if power > self.params.max_power_w:
            return (
                f"solar power {power:.6g} W beyond what the panel can deliver "
                f"({self.params.max_power_w:.2f} W)"
            )
        return ""

    def update(self, voltage_v: float, current_a: float, dt_s: float) -> SolarEstimate:
        fault = self.implausible(voltage_v, current_a)
        if fault:
            self.rejected += 1
            return SolarEstimate(
                voltage_v, current_a, math.nan, math.nan, self.harvested_j, False, fault
            )
        p = self.params
        power = max(0.0, voltage_v) * max(0.0, current_a)
        if math.isfinite(dt_s) and 0.0 <= dt_s <= p.max_dt_s:
            self.harvested_j += power * dt_s
        else:
            self.skipped += 1
            fault = f"time step {dt_s} s outside 0..{p.max_dt_s:g} s: not integrated"
        dark = voltage_v < p.min_voltage_v
        irradiance = (
            math.nan if dark else power / (p.area_m2 * p.efficiency * p.tracking_efficiency)
        )
        return SolarEstimate(
            voltage_v, current_a, power, irradiance, self.harvested_j, power > 0.0, fault
        )
