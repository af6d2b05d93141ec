"""Solar panel, LiPo battery, state of charge and the energy budget per hop.

Pure models and estimators: every update takes the measurement and the time step; nothing here
reads a clock. The power monitor node feeds them from ``board/state``.
"""

from hopper_core.power.battery import (
    BatteryEstimate,
    BatteryParams,
    SocEstimator,
    open_circuit_voltage,
)
from hopper_core.power.budget import BudgetParams, EnergyBudget, energy_budget
from hopper_core.power.solar import SolarEstimate, SolarParams, SolarTracker

__all__ = [
    "BatteryEstimate",
    "BatteryParams",
    "BudgetParams",
    "EnergyBudget",
    "SocEstimator",
    "SolarEstimate",
    "SolarParams",
    "SolarTracker",
    "energy_budget",
    "open_circuit_voltage",
]
