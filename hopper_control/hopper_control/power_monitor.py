"""Power monitor: battery state of charge, solar harvest and the energy budget of the next hop.

Reads the raw ADC channels of ``board/state`` (from the board link or the simulator), folds them
into :mod:`hopper_core.power` estimators and publishes ``power/battery``
(sensor_msgs/BatteryState), ``power/solar`` and ``power/budget`` at ``publish_rate_hz``.

Every board report is checked for plausibility in the core (:class:`PowerEstimator`): an
implausible one is dropped and counted in the diagnostics with the reason, never integrated;
``error_after_samples`` in a row make the diagnostic an ERROR and the charge unknown (NaN, so
the budget refuses a hop) until a plausible report arrives.

The budget's verdict (``hop_allowed``, ``reason``, ``time_to_next_hop``) is the energy planner's
(:class:`hopper_core.lunar.gate.HopGate`: the pack's temperature limits, the per-hop budget, then
hop / wait / hibernate from the sun at the site, ``site.*``). The site's time is the node's
clock plus ``site.epoch_utc`` (``clock_zero: clock``: sim time in the simulator, UTC on the
robot with the epoch 1970-01-01), or counted from the node's start (``clock_zero: start``: a
simulator on wall time, whose sim time starts with it). Hops (``hopper/state``'s hop count)
start the planner's cadence; its phase tells the gate when a hop it allowed is under way (that
hop is not judged again until it flies or ends). The diagnostics carry the decision, the pack's
temperature and its current limits.

With ``state_file`` set, the harvested total survives a restart (:mod:`hopper_core.power.persist`:
written atomically every ``state_period_s`` of the node's clock, on a writer thread, and when
the node stops). A state file that cannot be read is said in the log and the diagnostics, and
the total counts from 0 again.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import BatteryState

from hopper_core import names
from hopper_core.config import check, param
from hopper_core.errors import ConfigError, HopperError
from hopper_core.health import Level
from hopper_core.lunar import PlannerParams, local_solar_time_h
from hopper_core.lunar.gate import GateVerdict, HopGate
from hopper_core.lunar.site import SiteParams
from hopper_core.params import load_params
from hopper_core.power import (
    BatteryParams,
    BudgetParams,
    PowerEstimator,
    SolarParams,
    energy_budget,
)
from hopper_core.power.persist import PowerRecord
from hopper_core.power.persist import load as load_record
from hopper_core.power.persist import save as save_record
from hopper_core.power.spring import SpringEnergyCurve
from hopper_msgs.msg import BoardState, EnergyBudget, HopperState, SolarState
from hopper_ros import qos
from hopper_ros.auth import NODE, NodeAuth
from hopper_ros.convert import board_reading, budget_decision
from hopper_ros.durable import BackgroundWriter
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run


@dataclass(frozen=True)
class PowerMonitorConfig:
    """The node's own parameters; the battery's, the panel's and the budget's come from
    BatteryParams, SolarParams and BudgetParams (declared from their fields under ``battery.``,
    ``solar.`` and ``budget.``)."""

    charge_level: float = param(1.0, "", "charge level the budget is for", 0.0, 1.0)
    publish_rate_hz: float = param(1.0, "Hz", "rate of power/* and diagnostics", 0.01, 100.0)
    error_after_samples: int = param(
        10, "", "implausible board reports in a row that make the diagnostic an ERROR", 1, 100000
    )
    params_file: str = param("", "", "mechanism parameter YAML; empty = packaged")
    state_file: str = param("", "", "durable harvest total (atomic JSON); empty = not kept")
    state_period_s: float = param(
        10.0, "s", "node-clock time between writes of the state file", 0.1, 3600.0
    )
    clock_zero: str = param(
        "clock",
        "",
        "what site.epoch_utc is the UTC of: clock = the node clock's zero, start = the node's "
        "first budget (a simulator on wall time)",
    )
    observe_period_s: float = param(
        600.0, "s", "mean of the panel's power per learned-scale sample", 1.0, 86400.0
    )

    def __post_init__(self) -> None:
        check(self)
        if self.clock_zero not in ("clock", "start"):
            raise ConfigError(f"clock_zero must be clock or start, got {self.clock_zero!r}")


class PowerMonitorNode(Node):
    """Thin adapter: board/state -> hopper_core.power -> power/* topics."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("power_monitor", **kwargs)

        config = declare_config(self, PowerMonitorConfig)
        battery = declare_config(self, BatteryParams, "battery.")
        solar = declare_config(self, SolarParams, "solar.")
        budget = declare_config(self, BudgetParams, "budget.")
        site = declare_config(self, SiteParams, "site.")
        planner = declare_config(self, PlannerParams, "planner.")
        self._budget = budget.resolved(
            SpringEnergyCurve(load_params(config.params_file or None)).full_j
        )
        self._gate = HopGate(
            site,
            planner,
            battery,
            solar,
            self._budget,
            charge_level=config.charge_level,
            observe_period_s=config.observe_period_s,
        )
        self._count_from_start = config.clock_zero == "start"
        self._zero_s: float | None = None if self._count_from_start else 0.0
        self._hop_count: int | None = None
        self._upright = True  # hopper/state's tilt switch (until it speaks: upright)
        self.verdict: GateVerdict | None = None  # the latest budget's
        self._charge_level = config.charge_level
        rate = config.publish_rate_hz
        self._battery_params = battery
        self._estimator = PowerEstimator(battery, solar, config.error_after_samples)
        self._state_file = os.path.expanduser(config.state_file)
        self._state_period_s = config.state_period_s
        self._saved_at_s = -math.inf
        # What the diagnostics say of the harvest total (restored, not restored and why, a write
        # that failed); a str is replaced whole, so the writer thread may set it.
        self._restored = "not kept" if not self._state_file else "new"
        if self._state_file:
            self._restore()
        self._writer = BackgroundWriter("power-durable", self.get_logger().error)
        self._gate_error = ""

        # board/state checked (a stranger's feeds no charge estimate), power/budget signed (the
        # cycle gates the hop on it); its parameters change only through a signed request. Made
        # before the subscription: a verifier accepts what was signed since it started.
        self._auth = NodeAuth(self, signs=True)
        self.create_subscription(
            BoardState, names.BOARD_STATE, self._on_board_state, qos.of(names.BOARD_STATE)
        )
        self.create_subscription(
            HopperState, names.HOPPER_STATE, self._on_hopper_state, qos.of(names.HOPPER_STATE)
        )
        self._battery_pub = self.create_publisher(
            BatteryState, names.BATTERY, qos.of(names.BATTERY)
        )
        self._solar_pub = self.create_publisher(SolarState, names.SOLAR, qos.of(names.SOLAR))
        self._budget_pub = self.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET))
        self._diag_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS, qos.of(names.DIAGNOSTICS)
        )
        self.create_timer(1.0 / rate, self._publish)
        self._auth.gate_parameters()  # after the last declaration

    def _restore(self) -> None:
        try:
            record = load_record(self._state_file)
        except ConfigError as e:
            # Kept aside, not overwritten by the next write: someone may want to read it.
            aside = f"{self._state_file}.unreadable"
            try:
                os.replace(self._state_file, aside)
            except OSError:
                aside = "left in place"
            self._restored = f"not restored ({e}; kept as {aside}); counting from 0"
            self.get_logger().error(f"harvest total {self._restored}")
            return
        if record is not None:
            self._estimator.solar_tracker.harvested_j = record.harvested_j
            self._restored = f"restored {record.harvested_j:.1f} J"
            self.get_logger().info(f"harvest total {self._restored} from {self._state_file}")

    def _record(self) -> PowerRecord | None:
        harvested = self._estimator.solar_tracker.harvested_j
        if not (math.isfinite(harvested) and harvested >= 0.0):
            return None  # never poisoned (the estimator refuses such samples); never kept either
        return PowerRecord(harvested, self.get_clock().now().nanoseconds * 1e-9)

    def _persist(self) -> None:
        """Every state_period_s of the node clock: the harvest total, on the writer thread."""
        if not self._state_file:
            return
        now_s = self.get_clock().now().nanoseconds * 1e-9
        if now_s - self._saved_at_s < self._state_period_s and now_s >= self._saved_at_s:
            return
        record = self._record()
        if record is None:
            return
        self._saved_at_s = now_s
        path = self._state_file
        self._writer.submit(
            "power state write", lambda: save_record(path, record), failed=self._write_failed
        )

    def _write_failed(self, text: str) -> None:
        """(writer thread) Said in the diagnostics as well as the log; the next period retries."""
        self._restored = text

    def _on_board_state(self, msg: BoardState) -> None:
        if self._auth.refuse_stream(names.BOARD_STATE, msg, NODE) is not None:
            return
        try:
            reading = board_reading(msg)
        except (HopperError, ValueError, OverflowError) as e:
            self._estimator.reject(f"unreadable board/state: {e}")
            return
        self._estimator.update(reading)

    def _clock_s(self) -> float:
        """The node's clock as the site's epoch counts it (see the module docstring), s."""
        now = self.get_clock().now().nanoseconds * 1e-9
        if self._zero_s is None:
            self._zero_s = now
        return now - self._zero_s

    def _on_hopper_state(self, msg: HopperState) -> None:
        self._upright = bool(msg.upright)
        count = int(msg.hop_count)
        if self._hop_count is not None and count > self._hop_count:
            self._gate.on_hop(self._clock_s())
        self._hop_count = count
        # A hop the gate allowed is under way from its first phase: not judged again until it
        # flies or ends (hopper_core.lunar.gate, "A hop under way").
        self._gate.on_phase(self._clock_s(), int(msg.phase))

    @property
    def estimator(self) -> PowerEstimator:
        return self._estimator

    @property
    def gate(self) -> HopGate:
        return self._gate

    def _verdict(self, soc: float, solar_w: float, load_w: float) -> GateVerdict | None:
        """The gate's verdict now; None (said in the diagnostics) if the core refused."""
        clock_s = self._clock_s()
        est = self._estimator
        try:
            self._gate.observe(clock_s, solar_w, upright=self._upright)
            return self._gate.decide(
                clock_s,
                soc=soc,
                temperature_c=est.temperature_c,
                solar_power_w=solar_w,
                load_power_w=load_w,
            )
        except HopperError as e:
            self._gate_error = f"energy planner refused: {e}"
            return None

    def _publish(self) -> None:
        self._persist()
        now = self.get_clock().now().to_msg()
        est = self._estimator
        b, s = est.battery, est.solar
        soc = est.soc  # NaN while unknown, or while the reports are persistently implausible
        if b is not None and s is not None:
            battery = BatteryState()
            battery.header.stamp = now
            battery.header.frame_id = "battery"
            battery.voltage = b.voltage_v
            battery.current = b.current_a
            battery.temperature = est.temperature_c
            battery.charge = soc * self._battery_params.capacity_ah
            battery.capacity = self._battery_params.capacity_ah
            battery.design_capacity = self._battery_params.capacity_ah
            battery.percentage = soc  # 0..1, NaN while unknown
            battery.power_supply_status = (
                BatteryState.POWER_SUPPLY_STATUS_CHARGING
                if b.charging
                else BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
            )
            battery.power_supply_health = BatteryState.POWER_SUPPLY_HEALTH_UNKNOWN
            battery.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
            battery.present = True
            battery.cell_voltage = [
                b.voltage_v / self._battery_params.cells
            ] * self._battery_params.cells
            self._battery_pub.publish(battery)

            solar = SolarState(
                voltage=s.voltage_v,
                current=s.current_a,
                power=s.power_w,
                irradiance=s.irradiance_w_m2,
                temperature=est.temperature_c,
                harvested_energy=s.harvested_j,
                charging=s.charging,
            )
            solar.header.stamp = now
            solar.header.frame_id = "solar_panel"
            self._solar_pub.publish(solar)

            load = s.power_w - b.voltage_v * b.current_a
            self._gate_error = ""
            verdict = self.verdict = self._verdict(soc, s.power_w, load)
            budget = (
                verdict.budget
                if verdict is not None
                else energy_budget(
                    self._budget,
                    charge_level=self._charge_level,
                    soc=soc,
                    battery_energy_full_j=self._battery_params.energy_j,
                    solar_power_w=s.power_w,
                    load_power_w=load,
                )
            )
            out = EnergyBudget(
                energy_per_hop=budget.energy_per_hop_j,
                charge_level=budget.charge_level,
                spring_energy=budget.spring_energy_j,
                battery_energy=budget.battery_energy_j,
                solar_power=budget.solar_power_w,
                load_power=budget.load_power_w,
                net_power=budget.net_power_w,
                time_to_next_hop=verdict.time_to_next_hop_s if verdict else math.inf,
                hops_available=budget.hops_available,
                hop_allowed=verdict.hop_allowed if verdict else False,
                decision=budget_decision(verdict.decision if verdict else None),
                reason=verdict.reason if verdict else self._gate_error,
            )
            out.header.stamp = now
            self._budget_pub.publish(self._auth.sign(names.BUDGET, out))
        status = DiagnosticStatus(
            level=bytes([int(est.level)]),  # hopper_core.health.Level = DiagnosticStatus levels
            name=f"{self.get_name()}: battery",
            hardware_id="battery",
            message=est.message,
            values=[
                KeyValue(key="soc", value=f"{soc:.3f}"),
                KeyValue(key="accepted", value=str(est.accepted)),
                KeyValue(key="dropped", value=str(est.dropped)),
                KeyValue(key="dropped_in_a_row", value=str(est.consecutive_dropped)),
                KeyValue(key="last_drop_reason", value=est.last_reason),
                KeyValue(key="harvest_total", value=self._restored),
                *(KeyValue(key=k, value=v) for k, v in self._auth.diagnostic_values()[1].items()),
            ],
        )
        array = DiagnosticArray(status=[status, self._energy_status()])
        array.header.stamp = now
        self._diag_pub.publish(array)

    def _energy_status(self) -> DiagnosticStatus:
        """The planner's decision, the pack's temperature and its current limits."""
        v, est = self.verdict, self._estimator
        temp = est.temperature_c
        values = [KeyValue(key="pack_temperature_c", value=f"{temp:.1f}")]
        if v is None:
            level = Level.WARN
            message = self._gate_error or "no budget yet"
        else:
            lim = v.limits
            derated = lim.discharge_a < self._gate.params.hop_current_a or bool(lim.reason)
            level = Level.WARN if derated else Level.OK
            message = "hop allowed" if v.hop_allowed else v.reason
            d = v.decision
            values += [
                KeyValue(key="charge_limit_a", value=f"{lim.charge_a:.2f}"),
                KeyValue(key="discharge_limit_a", value=f"{lim.discharge_a:.2f}"),
                KeyValue(key="pack_limits", value=lim.reason or "full rate"),
                KeyValue(key="decision", value=str(d) if d is not None else "not asked"),
                KeyValue(key="hop_under_way", value=str(v.under_way)),
                KeyValue(key="time_to_next_hop_s", value=f"{v.time_to_next_hop_s:.0f}"),
                KeyValue(
                    key="local_solar_time_h",
                    value=f"{local_solar_time_h(self._gate.planner.site, v.sun_time_s):.2f}",
                ),
                KeyValue(key="panel_scale", value=f"{self._gate.planner.scale:.3f}"),
            ]
        return DiagnosticStatus(
            level=bytes([int(level)]),
            name=f"{self.get_name()}: energy",
            hardware_id="battery",
            message=message,
            values=values,
        )

    def destroy_node(self) -> None:
        """The last harvest total is on disk before the node goes (then the writer stops)."""
        record = self._record() if self._state_file else None
        if record is not None:
            path = self._state_file
            self._writer.submit("power state write", lambda: save_record(path, record))
        self._writer.drain()
        self._auth.close()
        super().destroy_node()

    def summary(self) -> str:
        """One line on the battery, the sun and the next hop, printed when the node stops."""
        est = self._estimator
        b, s = est.battery, est.solar
        if b is None or s is None:
            return f"no estimate: {est.message}"
        return (
            f"battery {b.voltage_v:.2f} V, {est.soc * 100:.0f} %; solar {s.power_w:.2f} W, "
            f"harvested {s.harvested_j:.1f} J; {est.dropped} implausible report(s) dropped; "
            f"next hop: {self._next_hop_words()}"
        )

    def _next_hop_words(self) -> str:
        v = self.verdict
        if v is None:
            return self._gate_error or "no budget yet"
        return "now" if v.hop_allowed else v.reason


def main(args: list[str] | None = None) -> None:
    run(PowerMonitorNode, args, summary=True)
