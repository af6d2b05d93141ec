"""The power estimate from board reports: every sample checked, refused ones counted.

:class:`PowerEstimator` is what the power monitor node runs: it takes the board's reports as
:class:`~hopper_core.robot.BoardReading`, drops any the board cannot have produced
(:func:`hopper_core.robot.plausibility.check_board`, then the pack's and the panel's own
physical limits), and folds the rest into the state-of-charge and solar estimators, with the
time step from the reports' stamps. A dropped sample changes nothing but the counters; a burst
of them is a WARN; ``error_after`` in a row is an ERROR, and the charge is then reported as
unknown (NaN) until a plausible sample arrives.

A report with the board's link down (the board link's HIBERNATING: the companion is cut for the
night, or the link is lost) says the pack is no longer measured: from it until a plausible
sample arrives, the charge and the pack's temperature are unknown (NaN), so nothing judges a
pack that drained, froze or charged unseen on its last known state. The sample that ends the
silence starts the count again from its open-circuit voltage when the gap was longer than
``max_dt_s`` (:class:`~hopper_core.power.battery.SocEstimator`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hopper_core.errors import ConfigError
from hopper_core.health import Level
from hopper_core.power.battery import BatteryEstimate, BatteryParams, SocEstimator
from hopper_core.power.solar import SolarEstimate, SolarParams, SolarTracker
from hopper_core.protocol.hopperlink import AdcChannel
from hopper_core.robot.board import ADC_CHANNELS, BoardReading
from hopper_core.robot.plausibility import PLAUSIBLE, Verdict, check_board

BATTERY_VOLTAGE = "battery_voltage"
BATTERY_CURRENT = "battery_current"
SOLAR_VOLTAGE = "solar_voltage"
SOLAR_CURRENT = "solar_current"
BATTERY_TEMPERATURE = "battery_temperature"
#: The channels an estimate needs (names of the board's channel table).
REQUIRED_CHANNELS = (BATTERY_VOLTAGE, BATTERY_CURRENT, SOLAR_VOLTAGE, SOLAR_CURRENT)


class PowerEstimator:
    """Battery and solar estimates from board reports, never poisoned by one of them."""

    def __init__(
        self,
        battery: BatteryParams,
        solar: SolarParams,
        error_after: int = 10,
        channels: Sequence[AdcChannel] = ADC_CHANNELS,
    ) -> None:
        if error_after < 1:
            raise ConfigError(f"error_after must be >= 1, got {error_after}")
        self.battery_params = battery
        self.soc_estimator = SocEstimator(battery)
        self.solar_tracker = SolarTracker(solar)
        self.error_after = error_after
        self.channels = tuple(channels)
        self.battery: BatteryEstimate | None = None  # the latest accepted estimate
        self.solar: SolarEstimate | None = None
        self.temperature_c = math.nan
        self.accepted = 0
        self.dropped = 0
        self.consecutive_dropped = 0
        self.last_reason = ""  # why the latest dropped sample was dropped
        self.note = ""  # what was odd about the latest accepted sample (a skipped time step)
        self.unheard = False  # the board's link went down after the latest accepted sample
        self._last_stamp_s = math.nan

    # ----- input ----------------------------------------------------------------------------
    def reject(self, reason: str) -> Verdict:
        """Count a sample dropped before it became a reading (e.g. malformed arrays)."""
        self.dropped += 1
        self.consecutive_dropped += 1
        self.last_reason = reason
        return Verdict(False, reason)

    def update(self, reading: BoardReading) -> Verdict:
        """Fold one board report in, or drop it (the verdict says which, and why)."""
        if not reading.link_up:
            # Unmeasured from now on: the last sample's pack is not the pack (module docstring).
            self.unheard = True
            self.temperature_c = math.nan
        verdict = check_board(reading, self.channels, REQUIRED_CHANNELS)
        if not verdict:
            return self.reject(verdict.reason)
        bv, bi = reading.value(BATTERY_VOLTAGE), reading.value(BATTERY_CURRENT)
        sv, si = reading.value(SOLAR_VOLTAGE), reading.value(SOLAR_CURRENT)
        reason = self.soc_estimator.implausible(bv, bi) or self.solar_tracker.implausible(sv, si)
        if reason:
            return self.reject(reason)
        stamp = reading.stamp
        dt = math.nan
        if math.isfinite(stamp):
            dt = 0.0 if math.isnan(self._last_stamp_s) else stamp - self._last_stamp_s
            # Re-anchor on every plausible sample: a wild stamp costs one step, not all later.
            self._last_stamp_s = stamp
        self.battery = self.soc_estimator.update(bv, bi, dt)
        self.solar = self.solar_tracker.update(sv, si, dt)
        self.temperature_c = reading.value(BATTERY_TEMPERATURE)
        self.note = self.battery.fault or self.solar.fault
        self.accepted += 1
        self.consecutive_dropped = 0
        self.unheard = False
        return PLAUSIBLE

    # ----- output ---------------------------------------------------------------------------
    @property
    def persistent_trouble(self) -> bool:
        """``error_after`` or more samples in a row dropped."""
        return self.consecutive_dropped >= self.error_after

    @property
    def soc(self) -> float:
        """State of charge 0..1; NaN while unknown, while the board is not heard (link down)
        or while the samples are persistently bad."""
        if self.battery is None or self.persistent_trouble or self.unheard:
            return math.nan
        return self.battery.soc

    @property
    def level(self) -> Level:
        if self.persistent_trouble:
            return Level.ERROR
        if self.battery is None or self.consecutive_dropped or self.note:
            return Level.WARN
        return Level.OK

    @property
    def message(self) -> str:
        if self.persistent_trouble:
            return (
                f"{self.consecutive_dropped} implausible board samples in a row: {self.last_reason}"
            )
        if self.unheard:
            return f"the pack is not measured ({self.last_reason}): charge and temperature unknown"
        if self.consecutive_dropped:
            return f"implausible board sample dropped: {self.last_reason}"
        if self.battery is None:
            return "no plausible board sample yet" + (
                f" (last dropped: {self.last_reason})" if self.last_reason else ""
            )
        return self.note or "ok"
