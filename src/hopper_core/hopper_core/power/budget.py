"""The energy budget of the next hop: what it costs, what the battery holds, when it can go."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from hopper_core.config import check, param
from hopper_core.errors import ConfigError


@dataclass(frozen=True)
class BudgetParams:
    """What a hop costs. ``spring_energy_full_j`` 0 means "from the mechanism model": the node
    resolves it (:meth:`resolved`) before any budget is computed."""

    spring_energy_full_j: float = param(
        0.0, "J", "spring energy at charge level 1; 0 = from the mechanism model", 0.0, 1e3
    )
    charge_efficiency: float = param(
        0.25, "", "battery-to-spring efficiency (servo motor x power screw x gears)", 0.01, 1.0
    )
    charge_time_s: float = param(60.0, "s", "time the charge takes at charge level 1", 0.0, 3600.0)
    electronics_power_w: float = param(
        0.8, "W", "computer, radio and board load while charging", 0.0, 100.0
    )
    reserve_fraction: float = param(
        0.2, "", "state of charge kept for self-righting and the radio", 0.0, 0.99
    )

    def resolved(self, model_full_j: float) -> BudgetParams:
        """These parameters with the model's full-charge spring energy where 0 asks for it."""
        if self.spring_energy_full_j > 0.0:
            return self
        return dataclasses.replace(self, spring_energy_full_j=model_full_j)

    def __post_init__(self) -> None:
        check(self)
        if not 0.0 < self.charge_efficiency <= 1.0:
            raise ConfigError(f"charge_efficiency must be in (0, 1], got {self.charge_efficiency}")
        if not 0.0 <= self.reserve_fraction < 1.0:
            raise ConfigError(f"reserve_fraction must be in [0, 1), got {self.reserve_fraction}")
        for name in ("spring_energy_full_j", "charge_time_s", "electronics_power_w"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class EnergyBudget:
    charge_level: float
    spring_energy_j: float
    energy_per_hop_j: float
    battery_energy_j: float  # above the reserve
    solar_power_w: float
    load_power_w: float
    net_power_w: float
    time_to_next_hop_s: float  # 0 = now, inf = never at the present net power
    hops_available: int
    hop_allowed: bool
    reason: str


def energy_budget(
    params: BudgetParams,
    *,
    charge_level: float,
    soc: float,
    battery_energy_full_j: float,
    solar_power_w: float,
    load_power_w: float,
) -> EnergyBudget:
    """Budget for a hop at ``charge_level`` (0..1) given the battery's ``soc`` and power flows.

    Spring energy is taken as proportional to the charge level (the screw extends bar 5 at
    constant force ratio); the dynamics model can supply a finer curve through
    ``spring_energy_full_j``.
    """
    if not 0.0 <= charge_level <= 1.0:
        raise ConfigError(f"charge_level must be in [0, 1], got {charge_level}")
    if not params.spring_energy_full_j > 0.0:
        raise ConfigError("spring_energy_full_j is 0 (from the model): resolve it first")
    spring = params.spring_energy_full_j * charge_level
    per_hop = (
        spring / params.charge_efficiency
        + params.electronics_power_w * params.charge_time_s * charge_level
    )
    net = solar_power_w - load_power_w
    if math.isnan(soc):
        available, hops = math.nan, 0
        wait, allowed, reason = math.inf, False, "battery state of charge unknown"
    else:
        available = max(0.0, soc - params.reserve_fraction) * battery_energy_full_j
        hops = int(available // per_hop) if per_hop > 0.0 else 0
        if available >= per_hop:
            wait, allowed, reason = 0.0, True, ""
        elif net > 0.0:
            wait = (per_hop - available) / net
            allowed, reason = (
                False,
                f"needs {per_hop - available:.0f} J more: {wait / 60.0:.1f} min of sun",
            )
        else:
            wait, allowed, reason = math.inf, False, "battery at reserve and no net solar power"
    return EnergyBudget(
        charge_level=charge_level,
        spring_energy_j=spring,
        energy_per_hop_j=per_hop,
        battery_energy_j=available,
        solar_power_w=solar_power_w,
        load_power_w=load_power_w,
        net_power_w=net,
        time_to_next_hop_s=wait,
        hops_available=hops,
        hop_allowed=allowed,
        reason=reason,
    )
