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
  point and whether the robot lands upright. The world replays that timeline.
* **Self-righting** turns a fallen robot upright when the righting servo sweeps past its angle;
  **steering** turns the robot on its foot with the steering servo.
* **Power**: the servos draw current from a LiPo pack that the solar panel charges.

Time advances only through :meth:`HopperWorld.step`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from hopper_core.dynamics import HopResult, ballistic, simulate_hop
from hopper_core.errors import CommandError, ConfigError
from hopper_core.params import HopperParams, load_params
from hopper_core.power.battery import open_circuit_voltage
from hopper_core.power.spring import SpringEnergyCurve
from hopper_core.world.standin import (
    DI_FOOT_CONTACT,
    DI_PAWL_ENGAGED,
    DI_UPRIGHT,
    MODE_JOINT,
    MODE_WHEEL,
    NO_LOAD_SPEED_RAD_S,
    BoardReading,
    ServoReading,
    ServoSetpoint,
    ServoSpec,
    StandInWorld,
)

DI_NUT_RETRACTED = 2
DI_NUT_EXTENDED = 4
END_STOP_TOLERANCE = 1e-3  # of the stroke


@dataclass(frozen=True)
class WorldParams:
    """The simulated robot's electromechanics (SI units)."""

    screw_id: int = 1
    pawl_id: int = 2
    righting_id: int = 3
    steering_id: int = 4
    stroke_time_s: float = 20.0  # nut end stop to end stop at the screw's no-load speed
    load_slowdown: float = 0.5  # fraction of screw speed lost at full spring load
    pawl_trip_rad: float = 0.6  # pawl servo angle that trips the pawl
    righting_angle_rad: float = 2.0  # righting servo angle that tips the robot onto its foot
    steering_ratio: float = 1.0  # robot yaw per rad of steering servo
    gravity_mps2: float = 9.81
    mu_s: float = 1.1
    mu_d: float = 0.7
    battery_cells: int = 2
    battery_capacity_ah: float = 1.0
    battery_resistance_ohm: float = 0.06
    initial_soc: float = 0.8
    solar_power_w: float = 1.0  # delivered by the panel's charger
    solar_voltage_v: float = 8.4
    electronics_current_a: float = 0.10  # board + companion computer share on the pack
    servo_current_a: float = 0.9  # one servo at full duty

    def __post_init__(self) -> None:
        if not self.stroke_time_s > 0.0:
            raise ConfigError(f"stroke_time_s must be > 0 s, got {self.stroke_time_s}")
        if not 0.0 <= self.load_slowdown < 1.0:
            raise ConfigError(f"load_slowdown must be in [0, 1), got {self.load_slowdown}")
        if not 0.0 < self.initial_soc <= 1.0:
            raise ConfigError(f"initial_soc must be in (0, 1], got {self.initial_soc}")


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


class HopperWorld:
    """The whole simulated robot; see the module docstring."""

    def __init__(
        self,
        servos: Sequence[ServoSpec],
        *,
        params: WorldParams | None = None,
        hopper: HopperParams | None = None,
        predict: Callable[[HopperParams, float, float, float, float], HopResult] | None = None,
    ) -> None:
        self.params = params or WorldParams()
        self.hopper = hopper or load_params()
        ids = {s.id for s in servos}
        p = self.params
        missing = {p.screw_id, p.pawl_id, p.righting_id, p.steering_id} - ids
        if missing:
            raise ConfigError(f"the world needs servos {sorted(missing)} (have {sorted(ids)})")
        self._servos = StandInWorld(servos, solar_voltage_v=p.solar_voltage_v)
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
        self._heading_servo_ref = 0.0
        self.soc = p.initial_soc
        self.jumps: list[JumpRecord] = []
        self._jump_timeline: tuple[float, float, float] | None = None  # release, liftoff, touchdown
        self._screw_velocity = 0.0
        self._battery_current = 0.0

    # ----- what the hardware would report ---------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._servos.time_s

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
        bits = 0
        if self.pawl_engaged:
            bits |= DI_PAWL_ENGAGED
        if self.nut <= END_STOP_TOLERANCE:
            bits |= DI_NUT_RETRACTED
        if self.nut >= 1.0 - END_STOP_TOLERANCE:
            bits |= DI_NUT_EXTENDED
        if self.upright and not self.airborne:
            bits |= DI_FOOT_CONTACT
        if self.upright:
            bits |= DI_UPRIGHT
        return bits

    def servos(self) -> list[ServoReading]:
        readings = self._servos.servos()
        out = []
        for r in readings:
            reading = r
            if r.id == self.params.screw_id:
                reading = replace(r, velocity=self._screw_velocity, load=self._screw_load())
            out.append(replace(reading, voltage=self.battery_voltage_v))
        return out

    def board(self) -> BoardReading:
        self._servos.battery_voltage_v = self.battery_voltage_v
        self._servos.solar_current_a = self.params.solar_power_w / self.params.solar_voltage_v
        self._servos.battery_current_a = self._battery_current
        return replace(self._servos.board(), digital_inputs=self.digital_inputs())

    @property
    def battery_voltage_v(self) -> float:
        p = self.params
        return (
            open_circuit_voltage(self.soc, p.battery_cells)
            + self._battery_current * p.battery_resistance_ohm
        )

    # ----- inputs ---------------------------------------------------------------------------
    def command(self, setpoint: ServoSetpoint) -> None:
        """A servo setpoint, checked as the servo driver would (raises CommandError)."""
        if (
            setpoint.id == self.params.screw_id
            and setpoint.mode != MODE_WHEEL
            and setpoint.torque_enable
        ):
            raise CommandError(f"servo {setpoint.id} drives the power screw: wheel mode only")
        self._servos.command(setpoint)

    def step(self, dt_s: float) -> JumpRecord | None:
        """Advance the world by ``dt_s``; returns the jump record when a release happened."""
        self._servos.step(dt_s)
        p = self.params
        readings = {r.id: r for r in self._servos.servos()}
        jump = None
        # Screw and nut: the spring's load slows the screw while it charges.
        screw = readings[p.screw_id]
        loaded = screw.velocity > 0.0 and self.pawl_engaged
        slowdown = 1.0 - p.load_slowdown * (self.nut if loaded else 0.0)
        self._screw_velocity = screw.velocity * slowdown
        if not self.airborne and self.upright:
            rate = self._screw_velocity / (NO_LOAD_SPEED_RAD_S * p.stroke_time_s)
            self.nut = min(1.0, max(0.0, self.nut + rate * dt_s))
            if self.nut <= END_STOP_TOLERANCE and not self.crouched:
                self.crouched = True
            if self.crouched and readings[p.pawl_id].position < p.pawl_trip_rad:
                self.pawl_engaged = True
        # Pawl trip: release the spring.
        if self.pawl_engaged and readings[p.pawl_id].position >= p.pawl_trip_rad:
            self.pawl_engaged = False
            self.crouched = False
            if self.upright:
                jump = self._release(self.nut)
        self._advance_jump()
        # Self-righting and steering.
        if (
            not self.upright
            and not self.airborne
            and readings[p.righting_id].position >= p.righting_angle_rad
        ):
            self.upright = True
        steering = readings[p.steering_id].position
        if self.upright and not self.airborne:
            self.heading_rad = math.remainder(
                self.heading_rad + p.steering_ratio * (steering - self._heading_servo_ref),
                2 * math.pi,
            )
        self._heading_servo_ref = steering
        self._power(readings, dt_s)
        return jump

    # ----- internals ------------------------------------------------------------------------
    def _screw_load(self) -> float:
        return self.nut if self.pawl_engaged else 0.0

    def _release(self, charge: float) -> JumpRecord:
        p = self.params
        result = self._predict(self.hopper, charge, p.gravity_mps2, p.mu_s, p.mu_d)
        t0 = self.time_s
        vx = result.takeoff_speed_mps * math.cos(result.takeoff_angle_rad)
        vz = result.takeoff_speed_mps * math.sin(result.takeoff_angle_rad)
        flight_s = ballistic(vx, vz, p.gravity_mps2)[2]
        self._jump_timeline = (
            t0,
            t0 + result.takeoff_duration_s,
            t0 + result.takeoff_duration_s + flight_s,
        )
        start = (self.x_m, self.y_m)
        landing = (
            self.x_m + result.landing_x_m * math.cos(self.heading_rad),
            self.y_m + result.landing_x_m * math.sin(self.heading_rad),
        )
        record = JumpRecord(
            number=len(self.jumps) + 1,
            release_time_s=t0,
            charge=charge,
            result=result,
            start_xy_m=start,
            landing_xy_m=landing,
            heading_rad=self.heading_rad,
        )
        self.jumps.append(record)
        return record

    def _advance_jump(self) -> None:
        if self._jump_timeline is None:
            return
        _, liftoff, touchdown = self._jump_timeline
        now = self.time_s
        if liftoff <= now < touchdown:
            self.airborne = True
        elif now >= touchdown:
            record = self.jumps[-1]
            self.airborne = False
            self.x_m, self.y_m = record.landing_xy_m
            self.upright = record.result.landed_upright
            self._jump_timeline = None

    def _power(self, readings: dict[int, ServoReading], dt_s: float) -> None:
        p = self.params
        load = p.electronics_current_a
        for r in readings.values():
            if r.torque_enabled:
                duty = abs(r.velocity) / NO_LOAD_SPEED_RAD_S
                if r.id == p.screw_id:
                    duty = max(duty, self._screw_load())
                load += p.servo_current_a * min(1.0, 0.1 + duty)
        solar_current = p.solar_power_w / max(self.battery_voltage_v, 1.0)
        self._battery_current = solar_current - load
        self.soc = min(
            1.0,
            max(0.0, self.soc + self._battery_current * dt_s / (p.battery_capacity_ah * 3600.0)),
        )


__all__ = [
    "DI_NUT_EXTENDED",
    "DI_NUT_RETRACTED",
    "MODE_JOINT",
    "HopperWorld",
    "JumpRecord",
    "WorldParams",
]
