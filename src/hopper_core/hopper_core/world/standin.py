"""A minimal world that answers like the robot's hardware over the same interface.

Servos move to their goals at their speed limit (joint mode) or turn at the commanded velocity
(wheel mode); the board reports a steady battery and solar panel through a 10-bit ADC. Time
advances only through :meth:`StandInWorld.step`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from hopper_core.errors import CommandError, ConfigError

MODE_JOINT = 0
MODE_WHEEL = 1

#: CDS5500 no-load speed, rad/s (0.18 s per 60 degrees).
NO_LOAD_SPEED_RAD_S = math.radians(60.0) / 0.18
#: Joint-mode position range of a CDS5500, rad (0..300 degrees, centre at 150 degrees).
POSITION_HALF_RANGE_RAD = math.radians(150.0)
TICKS_PER_RAD = 1023.0 / math.radians(300.0)

# Board ADC: 10-bit, 5 V reference; (name, unit, SI value per count).
ADC_FULL_SCALE = 1023
ADC_CHANNELS: tuple[tuple[str, str, float], ...] = (
    ("solar_voltage", "V", 5.0 / 1023 * 4.0),  # 1:4 divider, 0..20 V
    ("solar_current", "A", 2.0 / 1023),  # shunt amplifier, 0..2 A
    ("battery_voltage", "V", 5.0 / 1023 * 2.0),  # 1:2 divider, 0..10 V (2S LiPo)
    ("battery_current", "A", 4.0 / 1023),  # offset-binary around mid-scale, +-2 A
    ("battery_temperature", "degC", 500.0 / 1023),  # LM35: 10 mV/degC
    ("board_temperature", "degC", 500.0 / 1023),
)

DI_PAWL_ENGAGED = 1
DI_FOOT_CONTACT = 8
DI_UPRIGHT = 16


@dataclass(frozen=True)
class ServoSpec:
    """One servo of the bus: id, joint name, mode at start-up."""

    id: int
    name: str
    mode: int = MODE_JOINT

    def __post_init__(self) -> None:
        if not 0 <= self.id <= 253:
            raise ConfigError(f"servo id must be 0..253, got {self.id}")
        if self.mode not in (MODE_JOINT, MODE_WHEEL):
            raise ConfigError(
                f"servo {self.id}: mode must be 0 (joint) or 1 (wheel), got {self.mode}"
            )


@dataclass(frozen=True)
class ServoSetpoint:
    """A command for one servo (units as hopper_msgs/ServoCommand)."""

    id: int
    mode: int
    goal: float  # rad (joint) or rad/s (wheel)
    speed: float = 0.0  # rad/s, joint mode; 0 = full speed
    torque_limit: float = math.nan  # fraction 0..1; NaN = unchanged
    torque_enable: bool = True


@dataclass(frozen=True)
class ServoReading:
    """What a poll of one servo returns (units as hopper_msgs/ServoState)."""

    id: int
    name: str
    mode: int
    online: bool
    torque_enabled: bool
    moving: bool
    position: float  # rad; NaN in wheel mode
    velocity: float  # rad/s
    load: float  # fraction -1..1
    voltage: float  # V
    temperature: float  # degC
    raw_position: int  # ticks 0..1023
    error: int


@dataclass(frozen=True)
class AdcSample:
    name: str
    raw: int  # counts 0..1023
    value: float  # SI, in unit
    unit: str


@dataclass(frozen=True)
class BoardReading:
    adc: tuple[AdcSample, ...]
    digital_inputs: int
    digital_outputs: int
    uptime_ms: int


@dataclass
class _Servo:
    spec: ServoSpec
    mode: int
    position: float = 0.0
    velocity: float = 0.0
    goal: float = 0.0
    speed_limit: float = NO_LOAD_SPEED_RAD_S
    torque_enabled: bool = False
    torque_limit: float = 1.0


class StandInWorld:
    """Servos and a board, stepped by the caller; see the module docstring."""

    def __init__(
        self,
        servos: Sequence[ServoSpec],
        *,
        battery_voltage_v: float = 7.6,
        solar_voltage_v: float = 8.4,
        solar_current_a: float = 0.12,
        temperature_c: float = 25.0,
        battery_current_a: float | None = None,
    ) -> None:
        ids = [s.id for s in servos]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"servo ids must be unique, got {ids}")
        self._servos = {s.id: _Servo(spec=s, mode=s.mode) for s in servos}
        self.battery_voltage_v = battery_voltage_v
        self.solar_voltage_v = solar_voltage_v
        self.solar_current_a = solar_current_a
        self.temperature_c = temperature_c
        # Positive = charging; None = the solar current charges a pack with no other load.
        self.battery_current_a = battery_current_a
        self.digital_outputs = 0
        self._time_s = 0.0

    @property
    def time_s(self) -> float:
        """Simulated time since construction, s."""
        return self._time_s

    def command(self, setpoint: ServoSetpoint) -> None:
        """Apply one servo command; raises :class:`CommandError` (nothing changes) if invalid."""
        servo = self._servos.get(setpoint.id)
        if servo is None:
            raise CommandError(
                f"unknown servo id {setpoint.id} (configured: {sorted(self._servos)})"
            )
        if setpoint.mode not in (MODE_JOINT, MODE_WHEEL):
            raise CommandError(f"servo {setpoint.id}: unknown mode {setpoint.mode}")
        for label, value in (("goal", setpoint.goal), ("speed", setpoint.speed)):
            if not math.isfinite(value):
                raise CommandError(f"servo {setpoint.id}: {label} is {value}, must be finite")
        if setpoint.mode == MODE_JOINT and abs(setpoint.goal) > POSITION_HALF_RANGE_RAD:
            raise CommandError(
                f"servo {setpoint.id}: goal {setpoint.goal:.3f} rad outside "
                f"+-{POSITION_HALF_RANGE_RAD:.3f} rad"
            )
        if setpoint.speed < 0.0:
            raise CommandError(f"servo {setpoint.id}: speed must be >= 0, got {setpoint.speed}")
        limit = setpoint.torque_limit
        if not math.isnan(limit) and not 0.0 <= limit <= 1.0:
            raise CommandError(
                f"servo {setpoint.id}: torque_limit must be 0..1 or NaN, got {limit}"
            )
        servo.mode = setpoint.mode
        servo.goal = setpoint.goal
        servo.speed_limit = (
            NO_LOAD_SPEED_RAD_S
            if setpoint.speed == 0.0
            else min(setpoint.speed, NO_LOAD_SPEED_RAD_S)
        )
        servo.torque_enabled = setpoint.torque_enable
        if not math.isnan(limit):
            servo.torque_limit = limit

    def step(self, dt_s: float) -> None:
        """Advance the world by ``dt_s`` seconds."""
        if not dt_s > 0.0 or not math.isfinite(dt_s):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s!r}")
        for servo in self._servos.values():
            if not servo.torque_enabled:
                servo.velocity = 0.0
            elif servo.mode == MODE_WHEEL:
                servo.velocity = max(-NO_LOAD_SPEED_RAD_S, min(NO_LOAD_SPEED_RAD_S, servo.goal))
                servo.position = math.remainder(servo.position + servo.velocity * dt_s, 2 * math.pi)
            else:
                error = servo.goal - servo.position
                max_step = servo.speed_limit * dt_s
                move = max(-max_step, min(max_step, error))
                servo.position += move
                servo.velocity = move / dt_s
        self._time_s += dt_s

    def servos(self) -> list[ServoReading]:
        """A poll of every servo, sorted by id."""
        readings = []
        for sid in sorted(self._servos):
            s = self._servos[sid]
            ticks = round(512 + s.position * TICKS_PER_RAD)
            readings.append(
                ServoReading(
                    id=sid,
                    name=s.spec.name,
                    mode=s.mode,
                    online=True,
                    torque_enabled=s.torque_enabled,
                    moving=abs(s.velocity) > 1e-6,
                    position=math.nan if s.mode == MODE_WHEEL else s.position,
                    velocity=s.velocity,
                    load=0.0,
                    voltage=self.battery_voltage_v,
                    temperature=self.temperature_c,
                    raw_position=max(0, min(1023, ticks)),
                    error=0,
                )
            )
        return readings

    def board(self) -> BoardReading:
        """The board's sensor report now."""
        values = {
            "solar_voltage": self.solar_voltage_v,
            "solar_current": self.solar_current_a,
            "battery_voltage": self.battery_voltage_v,
            "battery_current": (
                self.solar_current_a if self.battery_current_a is None else self.battery_current_a
            ),
            "battery_temperature": self.temperature_c,
            "board_temperature": self.temperature_c,
        }
        samples = []
        for name, unit, per_count in ADC_CHANNELS:
            value = values[name]
            counts = value / per_count
            if name == "battery_current":
                counts += ADC_FULL_SCALE / 2.0
            raw = max(0, min(ADC_FULL_SCALE, round(counts)))
            quantised = (
                raw - (ADC_FULL_SCALE / 2.0 if name == "battery_current" else 0.0)
            ) * per_count
            samples.append(AdcSample(name=name, raw=raw, value=quantised, unit=unit))
        return BoardReading(
            adc=tuple(samples),
            digital_inputs=DI_FOOT_CONTACT | DI_UPRIGHT,
            digital_outputs=self.digital_outputs,
            uptime_ms=round(self._time_s * 1000.0),
        )


__all__ = [
    "ADC_CHANNELS",
    "MODE_JOINT",
    "MODE_WHEEL",
    "AdcSample",
    "BoardReading",
    "ServoReading",
    "ServoSetpoint",
    "ServoSpec",
    "StandInWorld",
]
