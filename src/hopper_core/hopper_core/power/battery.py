"""LiPo pack model and a state-of-charge estimator (coulomb counting, corrected at rest by OCV).

Current sign: positive = charging the battery (as the board's ``battery_current`` channel).

The estimator distrusts its input: a measurement the pack cannot produce (voltage outside the
cells' window, current beyond what the channel can measure, non-finite anything) is refused and
counted, so one bad sample can neither move the estimate nor make it NaN for good. A time step
outside ``0..max_dt_s`` (a gap in the samples: a board that cut the companion overnight, a wild
stamp) is not integrated, and the count is not kept across it either: the charge that went in or
out over the gap is unknown, so the estimate starts again from the sample's open-circuit voltage
(compensated for the internal resistance), as at the first sample. Kept as it was, a dusk's
count after a night asleep said 21 % of a pack the sun had filled (or full of one the heater had
emptied), and the planner hopped on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hopper_core.config import check, param
from hopper_core.errors import ConfigError
from hopper_core.robot.board import CHANNEL_BY_NAME, channel_range

#: The largest |current| the board's battery channel can report, A (the channel table's).
_CURRENT_LIMIT_A = max(abs(x) for x in channel_range(CHANNEL_BY_NAME["battery_current"]))

# Open-circuit voltage of one LiPo cell versus state of charge, V (typical 1C-rated cell at 25 degC).
_SOC_POINTS = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
_CELL_OCV_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.98, 4.06, 4.20])


def open_circuit_voltage(soc: float, cells: int) -> float:
    """Pack open-circuit voltage at ``soc`` (0..1), V."""
    return float(np.interp(min(1.0, max(0.0, soc)), _SOC_POINTS, _CELL_OCV_V)) * cells


def soc_from_ocv(voltage_v: float, cells: int) -> float:
    """State of charge (0..1) whose open-circuit voltage is ``voltage_v``."""
    return float(np.interp(voltage_v / cells, _CELL_OCV_V, _SOC_POINTS))


@dataclass(frozen=True)
class BatteryParams:
    cells: int = param(2, "", "LiPo cells in series (2S: 7.4 V nominal)", 1, 12)
    capacity_ah: float = param(1.0, "Ah", "rated capacity", 0.01, 100.0)
    internal_resistance_ohm: float = param(0.06, "ohm", "whole-pack resistance", 0.0, 5.0)
    rest_current_a: float = 0.03  # below this |I| the pack is resting and OCV is trusted
    rest_time_s: float = 30.0  # rest needed before trusting OCV
    ocv_gain_per_s: float = 0.01  # how fast the estimate follows OCV at rest, 1/s
    min_cell_voltage_v: float = 3.0
    max_cell_voltage_v: float = 4.25
    max_current_a: float = _CURRENT_LIMIT_A  # |I| beyond this is not a measurement, A
    max_dt_s: float = param(
        5.0,
        "s",
        "a longer gap between samples is not integrated; the simulator's leap (lunar profile) "
        "sends one sample per leap step, and a constant-current step integrates exactly",
        0.01,
        86400.0,
    )

    def __post_init__(self) -> None:
        check(self)
        if self.cells < 1:
            raise ConfigError(f"cells must be >= 1, got {self.cells}")
        for name in ("capacity_ah", "rest_time_s", "ocv_gain_per_s", "max_current_a", "max_dt_s"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.internal_resistance_ohm < 0.0:
            raise ConfigError(
                f"internal_resistance_ohm must be >= 0, got {self.internal_resistance_ohm}"
            )

    @property
    def nominal_voltage_v(self) -> float:
        return 3.7 * self.cells

    @property
    def energy_j(self) -> float:
        """Rated energy, J."""
        return self.capacity_ah * 3600.0 * self.nominal_voltage_v


@dataclass(frozen=True)
class BatteryEstimate:
    soc: float  # 0..1, NaN before the first valid measurement
    voltage_v: float
    current_a: float  # positive = charging
    charge_ah: float  # soc * capacity
    energy_j: float  # soc * rated energy
    charging: bool
    fault: str  # empty when the measurement is plausible


class SocEstimator:
    """Coulomb counting from the measured current, pulled towards the OCV estimate at rest.

    ``rejected`` counts the measurements refused as implausible; ``skipped`` the plausible ones
    whose time step was out of range (their charge is not integrated; the estimate starts again
    from their open-circuit voltage).
    """

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self._soc = math.nan
        self._rest_s = 0.0
        self.rejected = 0
        self.skipped = 0

    @property
    def soc(self) -> float:
        """State of charge 0..1, NaN while unknown."""
        return self._soc

    def implausible(self, voltage_v: float, current_a: float) -> str:
        """Why the pack cannot have produced this measurement; empty if it can."""
        p = self.params
        if not (math.isfinite(voltage_v) and math.isfinite(current_a)):
            return f"invalid measurement (V={voltage_v}, I={current_a})"
        if not p.min_cell_voltage_v * p.cells * 0.5 <= voltage_v <= p.max_cell_voltage_v * p.cells:
            return f"battery voltage {voltage_v:.2f} V implausible for {p.cells}S"
        if abs(current_a) > p.max_current_a:
            return f"battery current {current_a:.6g} A implausible (|I| <= {p.max_current_a:g} A)"
        return ""

    def update(self, voltage_v: float, current_a: float, dt_s: float) -> BatteryEstimate:
        """Fold one measurement taken ``dt_s`` after the previous one into the estimate.

        An implausible measurement leaves the estimate as it was (``fault`` says why); after a
        time step outside ``0..max_dt_s`` (or not finite) nothing is integrated and the estimate
        is the measurement's open-circuit one (``fault`` says so too).
        """
        p = self.params
        fault = self.implausible(voltage_v, current_a)
        if fault:
            self.rejected += 1
            return self._estimate(voltage_v, current_a, fault)
        ocv_soc = soc_from_ocv(voltage_v - current_a * p.internal_resistance_ohm, p.cells)
        fault = ""
        if math.isnan(self._soc):
            soc = ocv_soc
        elif not (math.isfinite(dt_s) and 0.0 <= dt_s <= p.max_dt_s):
            # The gap's charge is unknown: start again from the voltage (module docstring).
            self.skipped += 1
            self._rest_s = 0.0
            soc = ocv_soc
            fault = (
                f"time step {dt_s} s outside 0..{p.max_dt_s:g} s: not integrated; "
                "re-estimated from the open-circuit voltage"
            )
        else:
            soc = self._soc + current_a * dt_s / (p.capacity_ah * 3600.0)
            rest_s = self._rest_s + dt_s if abs(current_a) < p.rest_current_a else 0.0
            if rest_s >= p.rest_time_s:
                k = min(1.0, p.ocv_gain_per_s * dt_s)
                soc += k * (ocv_soc - soc)
            self._rest_s = rest_s
        if not math.isfinite(soc):  # cannot happen with the checks above; never store it
            self.rejected += 1
            return self._estimate(voltage_v, current_a, f"estimate would be {soc}: refused")
        self._soc = min(1.0, max(0.0, soc))
        return self._estimate(voltage_v, current_a, fault)

    def _estimate(self, voltage_v: float, current_a: float, fault: str) -> BatteryEstimate:
        p = self.params
        return BatteryEstimate(
            soc=self._soc,
            voltage_v=voltage_v,
            current_a=current_a,
            charge_ah=self._soc * p.capacity_ah,
            energy_j=self._soc * p.energy_j,
            charging=current_a > p.rest_current_a,
            fault=fault,
        )
