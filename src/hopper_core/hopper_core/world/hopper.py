"""The simulated hopper: screw, spring, ratchet and pawl, the jump, self-righting, steering, power.

The world answers over the same interface as the hardware (servo readings and a board report)
and obeys servo setpoints, so the onboard nodes run unchanged against it. Its physics:

* **Charge** (paper, Section 2.2). The screw servo (wheel mode) drives nut 5'' along the power
  screw; ``nut`` is its position between the retracted end stop (0) and the full-charge stop (1).
  With the pawl free, running the nut back crouches the linkage; at the retracted stop the
  pawl (spring k1) engages. With the pawl engaged, running the nut out lengthens bar 5 and
  charges the springs: the charge level is the nut position, the spring energy comes from the
  mechanism model, and the screw slows under the spring's load.
* **Release**. The pawl servo past its trip angle frees the linkage: the takeoff DAE
  (:func:`hopper_core.dynamics.simulate_hop`) gives the jump, its duration, flight, landing
  point and whether the robot lands upright. The world replays that timeline. With
  ``defer_jumps`` the world does not compute the jump inside :meth:`HopperWorld.step`: it
  stops at the release (:attr:`HopperWorld.pending_jump`), refuses to step until
  :meth:`HopperWorld.resolve_jump` hands it the takeoff, and then goes on exactly as if the
  jump had been computed inline (the sim node computes it on a worker thread meanwhile).
* **Landing and rest** (``tumble_to_rest``, issue 25). When the takeoff result carries its
  landing (:attr:`~hopper_core.dynamics.HopResult.rest`, from
  :func:`hopper_core.dynamics.landing.simulate_landing`: flight with joint friction, the
  landing over every body's outline and the tumble), the robot touches down when that model
  says, tumbles (neither upright nor airborne) until its rest time, and comes to rest at its
  rest point along the heading, in its rest pose. Without it (or with the switch off) it
  lands one COM range ahead at the ballistic touchdown, upright as ``landed_upright`` says.
* **Self-righting** turns a fallen robot upright when the righting servo sweeps past its angle.
  With the landing model, only if the righting mechanics
  (:mod:`hopper_core.dynamics.righting`) say the servo can (within this table's torque
  limit), and not before the model's righting time from the start of the sweep; a righting
  that cannot succeed leaves the robot down (the UPRIGHT input stays off). While it rights,
  the righting servo draws the mechanics' current from the pack (their charge over their
  time, :attr:`~hopper_core.dynamics.RightingResult.mean_current_a`), not its ordinary
  speed-share. One asked for more torque than this table's servo gives stalls: the robot
  lies in the arm's way as a hard stop at the angle where the mechanics say the needed
  torque first exceeds the servo's (the start of that roll,
  :meth:`~hopper_core.dynamics.RightingResult.stall_sweep_rad`, from the arm's rest pose),
  so the servo stops there short of its goal, drives into it at its torque limit (its
  present load) and raises its OVERLOAD alarm as a CDS5500 does
  (:class:`~hopper_core.world.actuators.StandInServos`, or the wire emulator's servo); it
  draws the current of that drive. A failed righting within its torque (the arm's range ran
  out) draws the attempt's current for the attempt's time, then holds. **Steering** turns
  the robot on its foot with the steering servo.
* **Power**: the servos, the electronics and the board's heater draw current from a LiPo
  pack that the solar panel charges. The panel's power is the sun's at the site and time
  (:mod:`hopper_core.lunar`: the site and the UTC instant of sim time 0 are ``site_*``) on the
  panel in the robot's pose: upright, or lying as the landing left it (on its side, on its
  back), at its heading (odom x is east, so the compass heading is 90 deg - ``heading_rad``).
  ``solar_power_w`` >= 0 overrides it with a constant (off by default). The sun is recomputed
  every ``SUN_STEP_S`` of sim time and whenever the pose changes.
* **Hibernation**: while :attr:`HopperWorld.power_cut` is set (the board's DO_POWER_CUT), the
  companion computer and the servos draw nothing and the board ``sleep_power_w``.
* **Heat**: the two-node thermal model (:class:`~hopper_core.lunar.ThermalModel`) of the
  shell and the core (pack and electronics) under the site's sun and ground, the electronics'
  own dissipation and the heater, stepped every ``THERMAL_STEP_S``; the board's thermostat
  switches the heater. ``battery_temperature`` and ``board_temperature`` are the core's. The
  pack takes and gives current within the LiPo's limits at that temperature
  (:func:`~hopper_core.lunar.lipo_limits`): the charge is clipped (the rest of the harvest is
  spilled), and below the full-rate window the current it gives too (the load is then not
  fully served; a brown-out is not modelled).

* **The ledger**: harvest − spilled = stored + load + heater (J at the pack's terminal voltage,
  :attr:`HopperWorld.ledger_error_j`), a full pack spilling what it cannot take and an empty
  one serving the loads only what the panel gives.

Time advances only through :meth:`HopperWorld.step`, or, while the robot is still, through
:meth:`HopperWorld.rest`: the pack, the panel and the heat in large steps (the sun computed for
the whole rest at once), the slow half of a long-horizon simulator (docs/lunar-day.md).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.config import check, param
from hopper_core.dynamics import HopResult, RestState, ballistic, simulate_hop
from hopper_core.dynamics.result import RestPose
from hopper_core.errors import StateMachineError
from hopper_core.lunar.panel import (
    ON_BACK,
    ON_SIDE,
    UPRIGHT,
    Atmosphere,
    beam_and_diffuse,
    illumination,
    panel_normal_enu,
)
from hopper_core.lunar.planner import PlannerParams
from hopper_core.lunar.site import SiteParams, field_like
from hopper_core.lunar.sun import SunTrack, sun_track
from hopper_core.lunar.thermal import (
    KELVIN,
    Environment,
    HeaterThermostat,
    SurfaceTemperature,
    ThermalModel,
    ThermalParams,
    ThermalState,
    lipo_limits,
)
from hopper_core.params import HopperParams, load_params, nut_stroke_m
from hopper_core.power import battery
from hopper_core.power.solar import SolarParams
from hopper_core.power.spring import SpringEnergyCurve
from hopper_core.robot import (
    ADC_CHANNELS,
    NO_LOAD_SPEED_RAD_S,
    STALL_TORQUE_NM,
    AdcSample,
    BoardReading,
    DigitalInput,
    ServoRole,
    ServoTable,
    quantise,
)
from hopper_core.world.actuators import ServoBank

END_STOP_TOLERANCE = 1e-3  # of the stroke
# The input bits as plain ints: IntFlag arithmetic costs a microsecond per operation.
_PAWL_ENGAGED = int(DigitalInput.PAWL_ENGAGED)
_NUT_RETRACTED = int(DigitalInput.NUT_RETRACTED)
_NUT_EXTENDED = int(DigitalInput.NUT_EXTENDED)
_FOOT_CONTACT = int(DigitalInput.FOOT_CONTACT)
_UPRIGHT = int(DigitalInput.UPRIGHT)
#: Jumps the world keeps in :attr:`HopperWorld.jumps` (older ones are dropped: flat memory).
JUMPS_KEPT = 16
#: Righting servo angle (rad) past which a sweep has begun (the model's righting time runs
#: from there).
RIGHTING_START_RAD = 0.1
#: Sim time between recomputations of the sun (s): it moves 0.04 deg in 10 s on the Earth,
#: 0.0014 deg on the Moon.
SUN_STEP_S = 10.0
#: Sim time between steps of the thermal model (s): its fastest node settles in minutes.
THERMAL_STEP_S = 10.0
#: Heading change (rad) that makes the world recompute the panel's light.
_PANEL_HEADING_STEP_RAD = math.radians(0.5)


class _OcvCurve:
    """The pack's open-circuit voltage versus soc, V: battery's table, without numpy per call.

    :func:`hopper_core.power.battery.open_circuit_voltage` costs a third of a world step
    (``np.interp`` on a scalar); this is the same piecewise-linear curve by bisection.
    """

    def __init__(self, cells: int) -> None:
        self._x = [float(x) for x in battery._SOC_POINTS]
        self._y = [float(v) * cells for v in battery._CELL_OCV_V]

    def __call__(self, soc: float) -> float:
        x, y = self._x, self._y
        if soc <= x[0]:
            return y[0]
        if soc >= x[-1]:
            return y[-1]
        j = bisect.bisect_right(x, soc) - 1
        return y[j] + (y[j + 1] - y[j]) * (soc - x[j]) / (x[j + 1] - x[j])


@dataclass(frozen=True)
class WorldParams:
    """The simulated robot's electromechanics and surroundings (SI units; sim node parameters)."""

    load_slowdown: float = param(
        0.5, "1", "fraction of screw speed the spring's load takes at full charge", 0.0, 0.95
    )
    pawl_trip_rad: float = param(
        0.6, "rad", "pawl servo angle that physically trips the pawl", -2.6, 2.6
    )
    righting_angle_rad: float = param(
        2.0, "rad", "righting servo angle that tips the robot onto its foot", -2.6, 2.6
    )
    gravity_mps2: float = param(
        EARTH_GRAVITY_MPS2, "m/s^2", "gravity (hopper_core.bodies: Moon, Mars)", 0.01, 100.0
    )
    mu_s: float = param(DEFAULT_MU_S, "1", "static friction of foot on ground", 0.0, 10.0)
    mu_d: float = param(DEFAULT_MU_D, "1", "dynamic friction of foot on ground", 0.0, 10.0)
    battery_cells: int = param(2, "1", "LiPo cells in series", 1, 12)
    battery_capacity_ah: float = param(1.0, "Ah", "battery capacity", 0.01, 100.0)
    battery_resistance_ohm: float = param(0.06, "ohm", "battery internal resistance", 0.0, 10.0)
    initial_soc: float = param(0.8, "1", "battery state of charge at start", 0.01, 1.0)
    solar_power_w: float = param(
        -1.0,
        "W",
        "fixed power of the panel's charger, overriding the sun; < 0 = the sun at the site on "
        "the panel in the robot's pose",
        -1.0,
        1000.0,
    )
    site_body: str = field_like(SiteParams, "body")
    site_latitude_deg: float = field_like(SiteParams, "latitude_deg")
    site_longitude_deg: float = field_like(SiteParams, "longitude_deg")
    site_slope_deg: float = field_like(SiteParams, "slope_deg")
    site_slope_azimuth_deg: float = field_like(SiteParams, "slope_azimuth_deg")
    site_epoch_utc: str = field_like(SiteParams, "epoch_utc")
    initial_temperature_c: float = param(
        20.0, "degC", "shell and core temperature at start", -200.0, 100.0
    )
    sleep_power_w: float = field_like(PlannerParams, "sleep_power_w")
    heater_power_w: float = field_like(HeaterThermostat, "power_w")
    heater_on_below_c: float = field_like(HeaterThermostat, "on_below_c")
    heater_off_above_c: float = field_like(HeaterThermostat, "off_above_c")
    solar_voltage_v: float = param(8.4, "V", "panel voltage", 0.0, 25.0)
    electronics_current_a: float = param(
        0.10, "A", "board and companion computer share on the pack", 0.0, 10.0
    )
    servo_current_a: float = param(0.9, "A", "one servo at full duty", 0.0, 10.0)
    tumble_to_rest: bool = param(
        True,
        "",
        "land, tumble and rest where the landing model says and right by its mechanics; off: "
        "come to rest one COM range ahead, upright after a timed righting. The cycle's "
        "odometry_from_rest must agree",
    )

    def __post_init__(self) -> None:
        check(self)
        _ = (self.site_params, self.heater)  # the site's and the thermostat's checks, now

    @property
    def site_params(self) -> SiteParams:
        """The site and the UTC instant of sim time 0 (the ``site_*`` fields)."""
        return SiteParams(
            body=self.site_body,
            latitude_deg=self.site_latitude_deg,
            longitude_deg=self.site_longitude_deg,
            slope_deg=self.site_slope_deg,
            slope_azimuth_deg=self.site_slope_azimuth_deg,
            epoch_utc=self.site_epoch_utc,
        )

    @property
    def heater(self) -> HeaterThermostat:
        """A new thermostat of the board's heater (off)."""
        return HeaterThermostat(
            self.heater_on_below_c, self.heater_off_above_c, self.heater_power_w
        )


class JumpPendingError(StateMachineError):
    """The world was asked to step while a deferred jump waits for its takeoff."""


@dataclass(frozen=True)
class JumpRequest:
    """A release the world stopped at (``defer_jumps``): the takeoff model's inputs, SI units."""

    release_time_s: float
    charge: float
    gravity_mps2: float
    mu_s: float
    mu_d: float
    start_xy_m: tuple[float, float]
    heading_rad: float

    @property
    def model_inputs(self) -> tuple[float, float, float, float]:
        """What the takeoff depends on: two requests with equal inputs have the same jump."""
        return (self.charge, self.gravity_mps2, self.mu_s, self.mu_d)


@dataclass(frozen=True)
class JumpRecord:
    """One jump as the world played it."""

    number: int
    release_time_s: float
    charge: float
    result: HopResult
    start_xy_m: tuple[float, float]
    landing_xy_m: tuple[float, float]
    heading_rad: float
    #: The landing model's rest (None: the world landed by the COM range).
    rest: RestState | None = None

    @property
    def played(self) -> HopResult:
        """The takeoff as the world played it, for its SIMULATED report: the landing model's
        rest only where the world rested the robot by it (``tumble_to_rest``); without it the
        robot came to rest one COM range ahead and the report carries no rest."""
        if self.result.rest is self.rest:
            return self.result
        return replace(self.result, rest=self.rest)


class HopperWorld:
    """The whole simulated robot; see the module docstring.

    ``table`` names the servos by role; ``servos`` moves them (the topic face's
    :class:`~hopper_core.world.actuators.StandInServos` or the wire face's
    :class:`~hopper_core.world.actuators.EmulatedServos`). ``defer_jumps``: stop at each
    release instead of computing the jump inside :meth:`step` (see the module docstring).
    """

    def __init__(
        self,
        table: ServoTable,
        servos: ServoBank,
        *,
        params: WorldParams | None = None,
        hopper: HopperParams | None = None,
        predict: Callable[[HopperParams, float, float, float, float], HopResult] | None = None,
        defer_jumps: bool = False,
    ) -> None:
        self.params = params or WorldParams()
        self.hopper = hopper or load_params()
        table.require(ServoRole.SCREW, ServoRole.PAWL, ServoRole.RIGHTING, ServoRole.STEERING)
        self.table = table
        self.servo_bank = servos
        self._screw = table.by_role(ServoRole.SCREW).id
        self._pawl = table.by_role(ServoRole.PAWL).id
        righting = table.by_role(ServoRole.RIGHTING)
        self._righting = righting.id
        #: Where the righting arm's sweep starts (the mechanics' sweeps count from there).
        self._righting_rest_rad = righting.pose("rest")
        steering = table.by_role(ServoRole.STEERING)
        self._steering = steering.id
        self._steering_ratio = steering.ratio
        self.stroke_rad = table.screw_stroke_rad(nut_stroke_m(self.hopper))
        self._predict = predict or (
            lambda h, c, g, ms, md: simulate_hop(h, charge=c, gravity=g, mu_s=ms, mu_d=md)
        )
        self._spring = SpringEnergyCurve(self.hopper)
        self.nut = 1.0  # after the last jump, bar 5 is at full length
        self.crouched = False
        self.pawl_engaged = False
        self.upright = True
        self.airborne = False
        self.x_m = 0.0
        self.y_m = 0.0
        self.heading_rad = 0.0
        self._heading_servo_ref = servos.position(self._steering)
        self.soc = self.params.initial_soc
        self.jumps: list[JumpRecord] = []
        self.jump_count = 0
        # release, liftoff, touchdown, at rest (s)
        self._jump_timeline: tuple[float, float, float, float] | None = None
        self._righting_limit_nm = STALL_TORQUE_NM * table.by_role(ServoRole.RIGHTING).max_torque
        #: The landing model's rest of the last jump while the robot is down (None: upright,
        #: or righted by the servo angle alone).
        self._down: RestState | None = None
        self._righting_since: float | None = None
        #: The righting arm's angle where the robot, too heavy for it to roll, stops it (rad;
        #: None: nothing in its way).
        self.righting_stall_rad: float | None = None
        #: The righting servo's current while the righting mechanics drive it (A; None: its
        #: ordinary speed-share of the servo power model).
        self._righting_draw_a: float | None = None
        self.tumbling = False
        self._battery_current = 0.0
        self._time_s = 0.0
        self._defer = defer_jumps
        self._pending: JumpRequest | None = None
        # Per-step constants, read once (the step runs at the physics rate).
        self._servo_ids = tuple(c.id for c in table.servos)
        self._stall_slowdown = self.params.load_slowdown * STALL_TORQUE_NM
        self._capacity_as = self.params.battery_capacity_ah * 3600.0
        self._ocv = _OcvCurve(self.params.battery_cells)
        # The sun, the panel and the heat (see the module docstring).
        site_params = self.params.site_params
        self.site = site_params.site
        self.epoch_s = site_params.epoch_s
        self._atmosphere = Atmosphere.of(self.site.body)
        self._surface = SurfaceTemperature.of(self.site.body)
        self._solar = SolarParams()
        self._sun_due_s = -math.inf  # sim time of the next sun update
        self._track: SunTrack | None = None
        self._ground_k = math.nan
        self._elevation_deg = math.nan
        self._beam_w_m2 = 0.0
        self._panel_pose: tuple[RestPose, float] | None = None
        self._normal = UPRIGHT[2]  # the panel's normal (ENU), set from the pose when first asked
        self._panel_stale = True
        self._panel_w = 0.0
        t0 = self.params.initial_temperature_c + KELVIN
        self.thermal = ThermalModel(ThermalParams(), ThermalState(t0, t0))
        self.heater = self.params.heater
        self._heat_j = 0.0  # electronics' dissipation since the last thermal step
        self._heat_s = 0.0
        self._heater_step_j = 0.0
        #: The board's DO_HEATER when a board switches the heater (the wire face: the emulator's
        #: or the firmware's thermostat); None: the world's own thermostat is the board's.
        self._heater_drive: bool | None = None
        self._heater_w = self.heater.update(self.thermal.state.core_c)
        self._full_discharge_a = lipo_limits(25.0, self.params.battery_capacity_ah).discharge_a
        self._charge_limit_a, self._discharge_limit_a = self._pack_limits()
        # The energy ledger since start, J at the pack's terminal voltage (see ledger_error_j).
        self.harvest_j = 0.0  # what the panel's charger delivered
        self.spilled_j = 0.0  # of it, what the pack could not take (full, or its charge limit)
        self.stored_j = 0.0  # into the pack (negative: out of it)
        self.load_j = 0.0  # what the electronics and the servos were given
        self.heater_j = 0.0  # what the heater was given
        #: The board's DO_POWER_CUT (hibernating): the companion computer and the servos draw
        #: nothing, the board ``sleep_power_w``. Its owner (the board's face) sets it.
        self.power_cut = False

    # ----- what the hardware would report ---------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time since construction, s."""
        return self._time_s

    @property
    def pending_jump(self) -> JumpRequest | None:
        """The release the world stopped at (``defer_jumps``), until it is resolved."""
        return self._pending

    @property
    def stroke_time_s(self) -> float:
        """Nut end stop to end stop at the screw's no-load speed, s (derived)."""
        return self.stroke_rad / NO_LOAD_SPEED_RAD_S

    @property
    def charge_level(self) -> float:
        """0..1: the spring's charge (the nut position while the pawl holds the linkage)."""
        return self.nut if self.pawl_engaged else 0.0

    @property
    def spring_energy_j(self) -> float:
        """Energy in the springs now, J (at rest after a jump: the extended linkage's share)."""
        if not self.pawl_engaged:
            return self._spring(0.0) if self.crouched else 0.0
        return self._spring(self.nut)

    def digital_inputs(self) -> int:
        """The board's digital input bits now (cheap: the sim node reads it every step)."""
        bits = 0
        if self.pawl_engaged:
            bits |= _PAWL_ENGAGED
        if self.nut <= END_STOP_TOLERANCE:
            bits |= _NUT_RETRACTED
        if self.nut >= 1.0 - END_STOP_TOLERANCE:
            bits |= _NUT_EXTENDED
        if self.upright:
            bits |= _UPRIGHT if self.airborne else _UPRIGHT | _FOOT_CONTACT
        return bits

    def sensor_values(self) -> dict[str, float]:
        """The physical values behind the board's ADC channels (SI units)."""
        p = self.params
        power = self.solar_power_w
        core_c = self.thermal.state.core_c
        return {
            "solar_voltage": p.solar_voltage_v if power > 0.0 else 0.0,  # dark: no voltage
            "solar_current": power / p.solar_voltage_v,
            "battery_voltage": self.battery_voltage_v,
            "battery_current": self._battery_current,
            "battery_temperature": core_c,
            "board_temperature": core_c,
        }

    # ----- the sun, the panel and the heat --------------------------------------------------
    @property
    def sun_time_s(self) -> float:
        """The site's time now: seconds since 2000-01-01T12:00:00 UTC (epoch + sim time)."""
        return self.epoch_s + self._time_s

    @property
    def pose(self) -> RestPose:
        """How the robot lies for the panel: upright, or as the landing left it (a fall
        without the landing model's rest counts as on its side)."""
        if self.upright:
            return RestPose.UPRIGHT
        down = self._down
        return down.pose if down is not None else RestPose.ON_SIDE

    @property
    def solar_power_w(self) -> float:
        """What the panel's charger delivers now, W (see the module docstring)."""
        fixed = self.params.solar_power_w
        if fixed >= 0.0:
            return fixed
        if self._time_s >= self._sun_due_s:
            self._update_sun()
        key = self._panel_pose
        if (
            key is None
            or key[0] is not self.pose
            or abs(key[1] - self.heading_rad) > _PANEL_HEADING_STEP_RAD
        ):
            self._update_normal()
        if self._panel_stale:
            self._update_light()
        return self._panel_w

    @property
    def sun_elevation_deg(self) -> float:
        """The sun's elevation at the site at the last sun update, deg."""
        if self._track is None:
            self._update_sun()
        return self._elevation_deg

    def _update_sun(self) -> None:
        tr = sun_track(self.site, self.sun_time_s)
        self._track = tr
        self._elevation_deg = float(tr.elevation_deg[0])
        self._ground_k = float(self._surface.kelvin(self.site, tr)[0])
        beam, _ = beam_and_diffuse(self._atmosphere, tr.elevation_deg, tr.distance_au)
        self._beam_w_m2 = float(beam[0])
        self._sun_due_s = self._time_s + SUN_STEP_S
        self._panel_stale = True

    def _update_normal(self) -> None:
        """The panel's normal for the pose and heading now (ENU)."""
        pose = self.pose
        attitude = {RestPose.UPRIGHT: UPRIGHT, RestPose.ON_SIDE: ON_SIDE}.get(pose, ON_BACK)
        self._normal = panel_normal_enu(self.site, 90.0 - math.degrees(self.heading_rad), attitude)
        self._panel_pose = (pose, self.heading_rad)
        self._panel_stale = True

    def _update_light(self) -> None:
        """The panel's power under the last sun on the last normal."""
        assert self._track is not None
        lit = illumination(self.site, self._track, self._normal, self._solar, self._atmosphere)
        self._panel_w = float(lit.delivered_power_w[0])
        self._panel_stale = False

    def _pack_limits(self) -> tuple[float, float]:
        """The pack's charge and discharge limits (A) at the core's temperature; inside the
        full-rate window the discharge is not limited (see the module docstring)."""
        lim = lipo_limits(self.thermal.state.core_c, self.params.battery_capacity_ah)
        give = lim.discharge_a if lim.discharge_a < self._full_discharge_a else math.inf
        return lim.charge_a, give

    def _heat(self, dt_s: float, voltage_v: float, served: float, electronics_a: float) -> None:
        """Fold ``dt_s`` of the electronics' dissipation and the heater in (the ``served``
        share of them); step the thermal model when due."""
        self._heat_j += electronics_a * voltage_v * served * dt_s
        self._heat_s += dt_s
        heater_j = self._heater_w * served * dt_s
        self.heater_j += heater_j
        self._heater_step_j += heater_j
        if self._heat_s < THERMAL_STEP_S:
            return
        if self._time_s >= self._sun_due_s or self._track is None:
            self._update_sun()
        env = Environment(self._ground_k, self._beam_w_m2, self._elevation_deg, self._surface.sky_k)
        dt = self._heat_s
        self.thermal.step(dt, env, self._heat_j / dt, self._heater_step_j / dt)
        self._heat_j = self._heat_s = self._heater_step_j = 0.0
        if self._heater_drive is None:
            self._heater_w = self.heater.update(self.thermal.state.core_c)
        self._charge_limit_a, self._discharge_limit_a = self._pack_limits()

    @property
    def heater_on(self) -> bool:
        """The heater is switched on (DO_HEATER)."""
        return self._heater_w > 0.0

    def set_heater(self, on: bool | None) -> None:
        """A board switches the heater (its DO_HEATER), from now on; None: the world's own
        thermostat (the board's thresholds) switches it again."""
        self._heater_drive = on
        if on is None:
            self._heater_w = self.heater.update(self.thermal.state.core_c)
        else:
            self._heater_w = self.params.heater_power_w if on else 0.0

    def board(self, digital_outputs: int = 0) -> BoardReading:
        """The board's report now, quantised through its ADC channel table."""
        raw = quantise(self.sensor_values())
        adc = tuple(
            AdcSample(c.name, r, c.to_value(r), c.unit)
            for c, r in zip(ADC_CHANNELS, raw, strict=True)
        )
        return BoardReading(
            adc=adc,
            digital_inputs=self.digital_inputs(),
            digital_outputs=digital_outputs,
            uptime_ms=round(self._time_s * 1000.0),
            link_up=True,
            stamp=self._time_s,
        )

    @property
    def battery_voltage_v(self) -> float:
        p = self.params
        return self._ocv(self.soc) + self._battery_current * p.battery_resistance_ohm

    # ----- the step -------------------------------------------------------------------------
    def step(self, dt_s: float) -> JumpRecord | None:
        """Advance the world by ``dt_s``; returns the jump record when a release happened.

        With ``defer_jumps`` a release returns None and leaves :attr:`pending_jump` set; the
        next step raises :class:`JumpPendingError` until :meth:`resolve_jump` or
        :meth:`abandon_jump`.
        """
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s!r}")
        if self._pending is not None:
            raise JumpPendingError(
                f"a jump released at {self._pending.release_time_s:.3f} s waits for its takeoff"
            )
        bank = self.servo_bank
        p = self.params
        screw = self._screw
        # The spring's load on the screw while it charges (the motor slows under it).
        loaded = self.pawl_engaged and bank.velocity(screw) > 0.0
        bank.set_load(screw, -self._stall_slowdown * self.nut if loaded else 0.0)
        # One voltage per step: the pack at the start of the step feeds the servos and the
        # charger alike (soc and current change only in _power, at the end).
        voltage = self.battery_voltage_v
        bank.set_supply(voltage)
        bank.step(dt_s)
        self._time_s += dt_s
        jump = None
        screw_velocity = bank.velocity(screw)
        pawl = bank.position(self._pawl)
        trip = p.pawl_trip_rad
        if not self.airborne and self.upright:
            nut = self.nut + screw_velocity * dt_s / self.stroke_rad
            self.nut = nut = 1.0 if nut > 1.0 else 0.0 if nut < 0.0 else nut
            if nut <= END_STOP_TOLERANCE and not self.crouched:
                self.crouched = True
            if self.crouched and pawl < trip:
                self.pawl_engaged = True
        # Pawl trip: release the spring.
        if self.pawl_engaged and pawl >= trip:
            self.pawl_engaged = False
            self.crouched = False
            if self.upright:
                request = self._request(self.nut)
                if self._defer:
                    self._pending = request
                else:
                    jump = self._begin_jump(request, self.compute_jump(request))
        if self._jump_timeline is not None:
            self._advance_jump()
        # Self-righting and steering.
        self._righting_draw_a = None
        if not self.upright and not self.airborne and not self.tumbling:
            if self._down is None:  # no landing model's rest: the angle alone (the fast path)
                if bank.position(self._righting) >= p.righting_angle_rad:
                    self.upright = True
            else:
                self._self_right(bank.position(self._righting))
        steering = bank.position(self._steering)
        if steering != self._heading_servo_ref:
            if self.upright and not self.airborne:
                self.heading_rad = math.remainder(
                    self.heading_rad + self._steering_ratio * (steering - self._heading_servo_ref),
                    2 * math.pi,
                )
            self._heading_servo_ref = steering
        self._power(dt_s, voltage)
        return jump

    def _self_right(self, arm_rad: float) -> None:
        """The righting servo at ``arm_rad`` while the robot lies at rest (see the module
        docstring): with the landing model, its mechanics decide; without, the angle does."""
        down = self._down
        if down is None:
            if arm_rad >= self.params.righting_angle_rad:
                self.upright = True
            return
        plan = down.righting
        bank = self.servo_bank
        torque_on = bank.torque_enabled(self._righting)
        if self.righting_stall_rad is not None:
            # The arm against a robot it cannot roll (a stop in its way): the robot stays down;
            # the servo draws the current of its drive, full duty at its torque limit (less
            # once the overload alarm has cut its torque), as the servo power model's share.
            if torque_on:
                duty = max(
                    abs(bank.load(self._righting)),
                    abs(bank.velocity(self._righting)) / NO_LOAD_SPEED_RAD_S,
                )
                self._righting_draw_a = self.params.servo_current_a * min(1.0, 0.1 + duty)
            return
        if arm_rad < RIGHTING_START_RAD:
            self._righting_since = None  # the arm is back at rest: a new sweep starts over
            return
        if self._righting_since is None:
            self._righting_since = self._time_s
        can = plan is not None and plan.success and torque_on
        elapsed = self._time_s - self._righting_since
        if plan is not None and torque_on and elapsed < plan.duration_s:
            self._righting_draw_a = plan.mean_current_a
        if (
            can
            and plan is not None
            and arm_rad >= self.params.righting_angle_rad
            and elapsed >= plan.duration_s
        ):
            self.upright = True
            # The rolls move the COM along the heading.
            self.x_m += plan.com_shift_m * math.cos(self.heading_rad)
            self.y_m += plan.com_shift_m * math.sin(self.heading_rad)
            self._down = None
            self._righting_since = None

    def _place_righting_stop(self) -> None:
        """The robot at rest: in the righting arm's way where the mechanics say this table's
        servo stalls against it (see the module docstring), or out of it."""
        down = self._down
        plan = None if down is None else down.righting
        stall = math.nan
        if plan is not None and plan.peak_torque_nm > self._righting_limit_nm:
            stall = plan.stall_sweep_rad(self._righting_limit_nm)
            if math.isnan(stall):
                stall = 0.0  # a result without its per-roll figures: the first roll asks it
        bank = self.servo_bank
        if math.isfinite(stall):
            self.righting_stall_rad = self._righting_rest_rad + stall
            bank.set_stops(self._righting, (-math.inf, self.righting_stall_rad))
        elif self.righting_stall_rad is not None:
            self.righting_stall_rad = None
            bank.set_stops(self._righting, None)

    @property
    def screw_still(self) -> bool:
        """The power screw is not turning (the charge is not changing)."""
        return self.servo_bank.velocity(self._screw) == 0.0

    def armed_request(self) -> JumpRequest | None:
        """The request a release would make now (None unless the pawl holds the spring).

        The sim node computes it ahead while the robot is locked: a jump is a pure function of
        :attr:`JumpRequest.model_inputs`, so a result computed early is the one a release gets.
        """
        if not (self.pawl_engaged and self.upright):
            return None
        return self._request(self.nut)

    def compute_jump(self, request: JumpRequest) -> HopResult:
        """The takeoff model for ``request``; touches no world state (safe on a worker thread)."""
        return self._predict(
            self.hopper, request.charge, request.gravity_mps2, request.mu_s, request.mu_d
        )

    def resolve_jump(self, result: HopResult) -> JumpRecord:
        """Play the pending release with ``result``; the world may step again afterwards."""
        request = self._pending
        if request is None:
            raise JumpPendingError("no jump is pending")
        self._pending = None
        record = self._begin_jump(request, result)
        self._advance_jump()  # what the step at the release did after an inline jump
        return record

    def abandon_jump(self) -> None:
        """Drop the pending release (its takeoff failed): the spring is spent, nobody moves."""
        if self._pending is None:
            raise JumpPendingError("no jump is pending")
        self._pending = None

    # ----- internals ------------------------------------------------------------------------
    def _request(self, charge: float) -> JumpRequest:
        p = self.params
        return JumpRequest(
            release_time_s=self._time_s,
            charge=charge,
            gravity_mps2=p.gravity_mps2,
            mu_s=p.mu_s,
            mu_d=p.mu_d,
            start_xy_m=(self.x_m, self.y_m),
            heading_rad=self.heading_rad,
        )

    def _begin_jump(self, request: JumpRequest, result: HopResult) -> JumpRecord:
        t0 = request.release_time_s
        x0, y0 = request.start_xy_m
        rest = result.rest if self.params.tumble_to_rest else None
        if rest is not None and rest.at_rest:
            # The landing model: touchdown, tumble and rest times from the release, and the
            # rest point along the heading (the planar model keeps the yaw; yaw_rad is 0).
            self._jump_timeline = (
                t0,
                t0 + result.takeoff_duration_s,
                t0 + rest.touchdown_time_s,
                t0 + rest.rest_time_s,
            )
            heading = request.heading_rad + rest.yaw_rad
            landing = rest.rest_point(request.start_xy_m, request.heading_rad)
        else:
            rest = None
            vx = result.takeoff_speed_mps * math.cos(result.takeoff_angle_rad)
            vz = result.takeoff_speed_mps * math.sin(result.takeoff_angle_rad)
            flight_s = ballistic(vx, vz, request.gravity_mps2)[2]
            touchdown = t0 + result.takeoff_duration_s + flight_s
            self._jump_timeline = (t0, t0 + result.takeoff_duration_s, touchdown, touchdown)
            heading = request.heading_rad
            # One COM range ahead (the step the cycle's odometry takes; the foot's first
            # strike, landing_x_m, is a detail of the flight and may be unresolved).
            landing = (
                x0 + result.range_m * math.cos(request.heading_rad),
                y0 + result.range_m * math.sin(request.heading_rad),
            )
        self.jump_count += 1
        record = JumpRecord(
            number=self.jump_count,
            release_time_s=t0,
            charge=request.charge,
            result=result,
            start_xy_m=request.start_xy_m,
            landing_xy_m=landing,
            heading_rad=heading,
            rest=rest,
        )
        self.jumps.append(record)
        del self.jumps[:-JUMPS_KEPT]
        return record

    def _advance_jump(self) -> None:
        if self._jump_timeline is None:
            return
        _, liftoff, touchdown, at_rest = self._jump_timeline
        now = self.time_s
        if liftoff <= now < touchdown:
            self.airborne = True
        elif touchdown <= now < at_rest:
            # Tumbling: on the ground, neither upright nor still.
            self.airborne = False
            self.upright = False
            self.tumbling = True
        elif now >= at_rest:
            record = self.jumps[-1]
            self.airborne = False
            self.tumbling = False
            self.x_m, self.y_m = record.landing_xy_m
            self.heading_rad = math.remainder(record.heading_rad, 2 * math.pi)
            if record.rest is not None:
                self.upright = record.rest.upright
                self._down = None if record.rest.upright else record.rest
            else:
                self.upright = record.result.landed_upright
                self._down = None
            self._righting_since = None
            self._jump_timeline = None
            self._place_righting_stop()

    def _power(self, dt_s: float, voltage_v: float) -> None:
        """The pack over ``dt_s``: the panel's current in, the loads' out, within the LiPo's
        limits and between empty and full; the ledger's terms (J at the terminal voltage)."""
        p = self.params
        bank = self.servo_bank
        volts = voltage_v if voltage_v > 1.0 else 1.0
        if self.power_cut:  # the board alone: the companion computer and the servos are off
            electronics = p.sleep_power_w / volts
            load = electronics
        else:
            electronics = load = p.electronics_current_a
            # The servo the righting mechanics drive now (-1: none) and its current.
            draw = self._righting_draw_a
            driven, driven_a = (-1, 0.0) if draw is None else (self._righting, draw)
            for sid in self._servo_ids:
                if bank.torque_enabled(sid):
                    if sid == driven:
                        load += driven_a
                        continue
                    duty = abs(bank.velocity(sid)) / NO_LOAD_SPEED_RAD_S
                    if sid == self._screw and self.pawl_engaged and self.nut > duty:
                        duty = self.nut
                    share = 0.1 + duty
                    load += p.servo_current_a * (share if share < 1.0 else 1.0)
        heater_a = self._heater_w / volts
        demand = load + heater_a
        solar_current = self.solar_power_w / volts
        current = solar_current - demand
        spilled = 0.0  # A of the panel's current the pack cannot take
        if current > self._charge_limit_a:
            spilled = current - self._charge_limit_a
            current = self._charge_limit_a
        elif -current > self._discharge_limit_a:
            current = -self._discharge_limit_a
        soc = self.soc + current * dt_s / self._capacity_as
        if soc > 1.0:  # full: the charger spills the rest
            extra = (soc - 1.0) * self._capacity_as / dt_s
            spilled += extra
            current -= extra
            soc = 1.0
        elif soc < 0.0:  # empty: the loads get what the panel gives
            current += -soc * self._capacity_as / dt_s
            soc = 0.0
        self.soc = soc
        self._battery_current = current
        # The share of the loads served (below 1 when a cold or empty pack cannot give them).
        short = solar_current - spilled - current < demand - 1e-15
        served = (solar_current - spilled - current) / demand if short else 1.0
        self.harvest_j += solar_current * volts * dt_s
        self.spilled_j += spilled * volts * dt_s
        self.stored_j += current * volts * dt_s
        self.load_j += load * served * volts * dt_s
        self._heat(dt_s, voltage_v, served, electronics)

    # ----- the long-horizon mode ------------------------------------------------------------
    @property
    def at_rest(self) -> bool:
        """Still: on the ground, no jump pending or playing, no servo turning, and the
        righting arm not pushing against a robot it cannot roll (its drive and its overload
        alarm's time run on: a rest would hold them)."""
        if self.airborne or self.tumbling or self._pending is not None:
            return False
        if self._jump_timeline is not None:
            return False
        bank = self.servo_bank
        if self.righting_stall_rad is not None and bank.load(self._righting) != 0.0:
            return False
        return all(bank.velocity(sid) == 0.0 for sid in self._servo_ids)

    @property
    def ledger_error_j(self) -> float:
        """harvest - spilled - (stored + load + heater), J: zero up to rounding."""
        used = self.stored_j + self.load_j + self.heater_j
        return self.harvest_j - self.spilled_j - used

    def rest(self, dt_s: float, step_s: float = SUN_STEP_S) -> None:
        """Advance a still robot by ``dt_s`` in steps of at most ``step_s``: only the pack, the
        panel and the heat move (the servo bank is not stepped: nothing turns). The slow half of
        a long-horizon simulator (docs/lunar-day.md); StateMachineError unless :attr:`at_rest`.
        """
        if not (dt_s > 0.0 and math.isfinite(dt_s) and step_s > 0.0 and math.isfinite(step_s)):
            raise ValueError(f"dt_s and step_s must be positive and finite, got {dt_s}, {step_s}")
        if not self.at_rest:
            raise StateMachineError("the robot is not at rest: step it, do not rest it")
        n = max(1, math.ceil(dt_s / step_s - 1e-9))
        steps = np.full(n, step_s)
        steps[-1] = dt_s - step_s * (n - 1)
        starts = self._time_s + np.concatenate([[0.0], np.cumsum(steps)[:-1]])
        # The sun over the whole rest at once (vectorised), sampled at each step's start.
        self.solar_power_w  # noqa: B018 - the pose's normal, current before it is used
        tr = sun_track(self.site, self.epoch_s + starts)
        ground = self._surface.kelvin(self.site, tr)
        beam, _ = beam_and_diffuse(self._atmosphere, tr.elevation_deg, tr.distance_au)
        lit = illumination(self.site, tr, self._normal, self._solar, self._atmosphere)
        self._sun_due_s = math.inf  # the sun below is this rest's, not recomputed per step
        try:
            for k in range(n):
                self._ground_k, self._beam_w_m2 = float(ground[k]), float(beam[k])
                self._elevation_deg = float(tr.elevation_deg[k])
                self._panel_w = float(lit.delivered_power_w[k])
                self._panel_stale = False
                voltage = self.battery_voltage_v
                self._time_s += float(steps[k])
                self._power(float(steps[k]), voltage)
        finally:
            self._sun_due_s = -math.inf  # the next question asks the sun again


__all__ = [
    "END_STOP_TOLERANCE",
    "HopperWorld",
    "JumpPendingError",
    "JumpRecord",
    "JumpRequest",
    "WorldParams",
    "nut_stroke_m",
]
