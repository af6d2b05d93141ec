"""The power monitor's hop gate: the energy planner's decision as the budget's verdict.

:class:`HopGate` is what the power monitor runs each time it publishes the budget: the clock's
time made the site's (the epoch, :class:`~hopper_core.lunar.site.SiteParams`), the pack's
temperature limits (:func:`~hopper_core.lunar.thermal.lipo_limits`), the per-hop budget
(:func:`~hopper_core.power.budget.energy_budget`) and the planner's hop / wait / hibernate
(:class:`~hopper_core.lunar.planner.EnergyPlanner`), in that order:

1. the charge unknown: refused (the budget's words), no time;
2. a pack too cold or too hot to give the hop's current: refused with the limit's reason, to be
   asked again one forecast step later (the temperature is not forecast);
3. the planner's decision: a HOP is allowed if the per-hop budget agrees (battery above its
   reserve by the charge's energy); a WAIT or a HIBERNATE is refused with the decision's words
   (``str(decision)``) and the time to its ``until_s``.

The panel's learned scale takes the measured power's mean over ``observe_period_s`` (one
sample a second would teach a shadow or a fall in seconds). The panel is taken upright (its
normal the terrain's up, whatever the heading): a hop starts upright; a fallen robot's light is
not the forecast's, so what it measures is not learned (the period starts again once it is up).
The cadence counts from :meth:`HopGate.on_hop`.

A hop under way is not judged again. The planner allowed it with its cost counted against the
pack; from the first step of the cycle's hop (:meth:`HopGate.on_phase`: steering, retract,
charge, locked, release and on) the screw pays that cost, and a planner asked again counts it a
second time: a pack allowed near its floor fell under it halfway through the charge, and the
verdict turned to "wait 0.4 h" (or, at the evening's sleep time, "hibernate until dawn") with
the spring locked. The simulator leaps on such a verdict while the robot is still, so the
release came a week later, at -180 degC with the pack empty. Until the hop flies
(:meth:`HopGate.on_hop`), the cycle leaves the hop's phases, or ``under_way_max_s`` passes, the
verdict stays the one that allowed it (``under_way`` says so).

Pure: times are the caller's clock (s) and every measurement is passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from hopper_core.cycle.machine import Phase
from hopper_core.errors import ConfigError
from hopper_core.lunar.planner import Action, Decision, EnergyPlanner, PlannerParams
from hopper_core.lunar.site import SiteParams
from hopper_core.lunar.thermal import CurrentLimits, lipo_limits
from hopper_core.power.battery import BatteryParams
from hopper_core.power.budget import BudgetParams, EnergyBudget, energy_budget
from hopper_core.power.solar import SolarParams

__all__ = ["HOP_PHASES", "GateVerdict", "HopGate"]

_UP = (0.0, 0.0, 1.0)

#: The cycle's phases of a hop, from the first step it takes for it to the landing.
HOP_PHASES = frozenset(
    {
        Phase.STEERING,
        Phase.RETRACT,
        Phase.CHARGE,
        Phase.LOCKED,
        Phase.RELEASE,
        Phase.TAKEOFF,
        Phase.FLIGHT,
        Phase.LANDING,
    }
)


@dataclass(frozen=True)
class GateVerdict:
    """The budget's answer: may the robot hop now, why not, and when."""

    hop_allowed: bool
    reason: str  # empty when allowed
    time_to_next_hop_s: float  # 0 = now; inf = not in the forecast
    sun_time_s: float  # the site's time (s since 2000-01-01T12:00:00 UTC)
    budget: EnergyBudget
    limits: CurrentLimits
    decision: Decision | None  # None when the planner was not asked (charge unknown, cold)
    under_way: bool = False  # a hop allowed before is under way: this is its verdict, kept


class HopGate:
    """See the module docstring. ``budget`` must be resolved (its spring energy known)."""

    def __init__(
        self,
        site: SiteParams,
        planner: PlannerParams,
        battery: BatteryParams,
        solar: SolarParams,
        budget: BudgetParams,
        *,
        charge_level: float = 1.0,
        observe_period_s: float = 600.0,
        under_way_max_s: float = 600.0,
    ) -> None:
        if not under_way_max_s >= 0.0:
            raise ConfigError(f"under_way_max_s must be >= 0, got {under_way_max_s}")
        self.site = site
        self.under_way_max_s = under_way_max_s
        self.battery = battery
        self.budget_params = budget
        self.charge_level = charge_level
        self.observe_period_s = observe_period_s
        if planner.hop_cost_j == 0.0:
            # The spring's energy through the screw: the planner counts the awake load apart.
            spring = budget.spring_energy_full_j * charge_level
            planner = replace(planner, hop_cost_j=spring / budget.charge_efficiency)
        self.planner = EnergyPlanner(
            site.site,
            planner,
            battery.energy_j,
            solar=solar,
            battery_capacity_ah=battery.capacity_ah,
        )
        self.last_hop_s = -math.inf  # site time
        self.last: GateVerdict | None = None  # the latest verdict
        self._held: GateVerdict | None = None  # the verdict of the hop under way
        self._held_since_s = math.nan  # clock s
        self._sum_w = 0.0
        self._samples = 0
        self._period_start_s = math.nan

    @property
    def params(self) -> PlannerParams:
        return self.planner.params

    def on_hop(self, clock_s: float) -> None:
        """A hop happened at ``clock_s`` (the cadence counts from it; the hop is no longer
        under way)."""
        self.last_hop_s = self.site.at(clock_s)
        self._held = None
        self.last = None  # it was this hop's: the hop's later phases hold nothing

    def on_phase(self, clock_s: float, phase: Phase | int) -> None:
        """The cycle's phase at ``clock_s`` (``hopper/state``'s): entering a hop's phases
        (:data:`HOP_PHASES`) on the heels of an allowed verdict makes that hop under way; any
        other phase ends it."""
        if int(phase) not in HOP_PHASES:
            self._held = None
        elif self._held is None and self.last is not None and self.last.hop_allowed:
            if self.last.under_way:
                return  # the verdict of a hop that just ended starts no other
            self._held = replace(self.last, under_way=True)
            self._held_since_s = clock_s

    @property
    def hop_under_way(self) -> bool:
        """A hop this gate allowed is under way (its verdict is kept)."""
        return self._held is not None

    def observe(self, clock_s: float, solar_power_w: float, *, upright: bool = True) -> float:
        """One measurement of the panel's delivered power; folds the period's mean into the
        planner's learned scale once ``observe_period_s`` has passed. The scale. A fallen
        robot's measurement (``upright`` False) is not learned and restarts the period."""
        if not upright:
            self._period_start_s = math.nan
            return self.planner.scale
        if not (math.isfinite(solar_power_w) and solar_power_w >= 0.0):
            return self.planner.scale
        t = self.site.at(clock_s)
        if math.isnan(self._period_start_s) or t < self._period_start_s:
            self._period_start_s, self._sum_w, self._samples = t, 0.0, 0
        self._sum_w += solar_power_w
        self._samples += 1
        if t - self._period_start_s >= self.observe_period_s:
            middle = 0.5 * (t + self._period_start_s)
            self.planner.observe(middle, self._sum_w / self._samples, _UP)
            self._period_start_s, self._sum_w, self._samples = t, 0.0, 0
        return self.planner.scale

    def decide(
        self,
        clock_s: float,
        *,
        soc: float,
        temperature_c: float,
        solar_power_w: float,
        load_power_w: float,
    ) -> GateVerdict:
        """The verdict at ``clock_s`` (see the module docstring)."""
        self.last = self._decide(
            clock_s,
            soc=soc,
            temperature_c=temperature_c,
            solar_power_w=solar_power_w,
            load_power_w=load_power_w,
        )
        return self.last

    def _decide(
        self,
        clock_s: float,
        *,
        soc: float,
        temperature_c: float,
        solar_power_w: float,
        load_power_w: float,
    ) -> GateVerdict:
        now = self.site.at(clock_s)
        p = self.planner.params
        budget = energy_budget(
            self.budget_params,
            charge_level=self.charge_level,
            soc=soc,
            battery_energy_full_j=self.battery.energy_j,
            solar_power_w=solar_power_w,
            load_power_w=load_power_w,
        )
        limits = lipo_limits(temperature_c, self.battery.capacity_ah)

        def verdict(
            allowed: bool, reason: str, wait_s: float, decision: Decision | None = None
        ) -> GateVerdict:
            return GateVerdict(allowed, reason, wait_s, now, budget, limits, decision)

        held = self._held
        if held is not None:
            if clock_s - self._held_since_s <= self.under_way_max_s:
                return replace(held, sun_time_s=now, budget=budget, limits=limits)
            self._held = None  # a hop that neither flew nor ended: judged again from now
        if math.isnan(soc):
            return verdict(False, budget.reason, math.inf)
        if limits.discharge_a < p.hop_current_a:
            return verdict(
                False,
                f"the pack at {temperature_c:.1f} degC cannot give the hop's "
                f"{p.hop_current_a:g} A ({limits.reason})",
                p.forecast_step_s,
            )
        decision = self.planner.decide(
            now,
            soc * self.battery.energy_j,
            normal_enu=_UP,
            last_hop_s=self.last_hop_s,
            core_c=temperature_c,
        )
        if decision.action is Action.HOP:
            if budget.hop_allowed:
                return verdict(True, "", 0.0, decision)
            return verdict(False, budget.reason, budget.time_to_next_hop_s, decision)
        wait = decision.until_s - now
        return verdict(False, str(decision), max(wait, 0.0), decision)
