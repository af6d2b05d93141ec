"""Servo calibration and bus settings, loaded from YAML (``hopper_bringup/config/servos.yaml``).

Angles are in the calibrated joint frame: ``raw = offset + direction * joint`` where ``raw`` is
the servo's angle about its centre tick (rad, counter-clockwise positive).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from hopper_core.errors import ConfigError
from hopper_core.protocol import control_table as ct

MODE_JOINT = 0
MODE_WHEEL = 1
_MODES = {"joint": MODE_JOINT, "wheel": MODE_WHEEL}
#: The raw range a joint can be commanded over: 0..1023 ticks = +-150 deg about the centre.
RAW_LIMIT = math.radians(150.0)


@dataclass(frozen=True, slots=True)
class ServoCalibration:
    """One servo's identity, calibration and the settings the driver keeps applied."""

    id: int
    name: str
    mode: int = MODE_JOINT
    offset: float = 0.0  # rad, raw angle at the calibrated zero
    direction: int = 1  # +1 or -1
    min_angle: float = -RAW_LIMIT  # rad, calibrated frame
    max_angle: float = RAW_LIMIT  # rad, calibrated frame
    max_speed: float = 5.8  # rad/s, wheel-mode clip and joint speed ceiling
    max_torque: float = 1.0  # fraction of stall torque (EEPROM 14)
    compliance_margin: int = 2  # ticks (RAM 26/27)
    compliance_slope: int = 32  # (RAM 28/29)
    acceleration: int = 32  # (RAM 34)
    deceleration: int = 32  # (RAM 35)
    punch: int = 32  # (RAM 48)
    temperature_limit: int = 70  # degC (EEPROM 11)
    min_voltage: float = 6.0  # V (EEPROM 12)
    max_voltage: float = 8.6  # V (EEPROM 13)
    return_delay_us: int = 20  # us (EEPROM 5, 2 us units)
    alarm_shutdown: int = 0x24  # error bits (EEPROM 18)

    def __post_init__(self) -> None:
        if not 0 <= self.id <= 253:
            raise ConfigError(f"servo id {self.id} outside 0..253")
        if self.direction not in (1, -1):
            raise ConfigError(f"servo {self.name}: direction must be 1 or -1, got {self.direction}")
        if self.mode not in (MODE_JOINT, MODE_WHEEL):
            raise ConfigError(f"servo {self.name}: unknown mode {self.mode}")
        for name in ("offset", "min_angle", "max_angle", "max_speed", "max_torque"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"servo {self.name}: {name} must be finite")
        if not self.min_angle < self.max_angle:
            raise ConfigError(f"servo {self.name}: min_angle must be below max_angle")
        for a in (self.min_angle, self.max_angle):
            if abs(self.offset + self.direction * a) > RAW_LIMIT + 1e-9:
                raise ConfigError(
                    f"servo {self.name}: limit {a:.3f} rad maps outside the servo's 300 deg range"
                )
        if not 0.0 <= self.max_torque <= 1.0:
            raise ConfigError(f"servo {self.name}: max_torque is a fraction 0..1")
        if not 0 <= self.return_delay_us <= 508:
            raise ConfigError(f"servo {self.name}: return_delay_us 0..508")
        if not 5.0 <= self.min_voltage < self.max_voltage <= 25.0:
            raise ConfigError(
                f"servo {self.name}: voltage window must satisfy 5 <= min < max <= 25"
            )

    # ----- frame conversions ----------------------------------------------------------------
    def joint_to_ticks(self, angle: float) -> int:
        return min(1023, max(0, ct.rad_to_ticks(self.offset + self.direction * angle)))

    def ticks_to_joint(self, ticks: float) -> float:
        return (ct.ticks_to_rad(ticks) - self.offset) * self.direction

    def angle_limit_ticks(self) -> tuple[int, int]:
        """EEPROM (CW, CCW) limits: (0, 0) in wheel mode."""
        if self.mode == MODE_WHEEL:
            return 0, 0
        a, b = self.joint_to_ticks(self.min_angle), self.joint_to_ticks(self.max_angle)
        return min(a, b), max(a, b)

    def eeprom_image(self) -> dict[int, int]:
        """Address -> byte for the EEPROM settings the driver keeps (5..18)."""
        cw, ccw = self.angle_limit_ticks()
        values = {
            5: self.return_delay_us // 2,
            6: cw & 0xFF,
            7: cw >> 8,
            8: ccw & 0xFF,
            9: ccw >> 8,
            11: self.temperature_limit,
            12: round(self.min_voltage * 10),
            13: round(self.max_voltage * 10),
            14: round(self.max_torque * 1023) & 0xFF,
            15: round(self.max_torque * 1023) >> 8,
            16: 2,
            17: 0x24,
            18: self.alarm_shutdown,
        }
        return values

    def ram_image(self) -> dict[int, int]:
        """Address -> byte of the RAM settings lost on a brownout (torque and goal apart)."""
        return {
            26: self.compliance_margin,
            27: self.compliance_margin,
            28: self.compliance_slope,
            29: self.compliance_slope,
            34: self.acceleration,
            35: self.deceleration,
            48: self.punch & 0xFF,
            49: self.punch >> 8,
        }


@dataclass(frozen=True, slots=True)
class BusSettings:
    """How the driver runs the bus (set by the node's parameters)."""

    port: str = "/dev/ttyUSB0"
    baud: int = 1_000_000
    echo: bool = False
    rts_direction: bool = False
    retries: int = 2  # extra attempts per transaction
    latency_margin_s: float = 0.005  # adapter/OS latency added to each wire-time deadline
    slow_period_s: float = 1.0  # voltage/temperature/RAM check of every servo
    offline_probe_s: float = 0.5  # PING period of a servo that stopped answering
    reconnect_min_s: float = 0.1
    reconnect_max_s: float = 0.5
    eeprom_write_s: float = 0.03  # the servo is deaf this long after an EEPROM write

    def __post_init__(self) -> None:
        ct.baud_register_for(self.baud)
        if not 0 <= self.retries <= 10:
            raise ConfigError("retries must be 0..10")
        for f in ("latency_margin_s", "slow_period_s", "offline_probe_s", "reconnect_min_s"):
            if not getattr(self, f) > 0.0:
                raise ConfigError(f"{f} must be positive")
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ConfigError("reconnect_max_s must be >= reconnect_min_s")


_FIELDS = {f.name for f in fields(ServoCalibration)}


def calibration_from_mapping(entry: Mapping[str, Any]) -> ServoCalibration:
    unknown = set(entry) - _FIELDS
    if unknown:
        raise ConfigError(f"unknown servo calibration keys: {sorted(unknown)}")
    data = dict(entry)
    if "id" not in data or "name" not in data:
        raise ConfigError(f"servo entry needs 'id' and 'name': {dict(entry)}")
    mode = data.get("mode", "joint")
    if isinstance(mode, str):
        if mode not in _MODES:
            raise ConfigError(f"servo {data['name']}: mode must be 'joint' or 'wheel'")
        data["mode"] = _MODES[mode]
    try:
        return ServoCalibration(**data)
    except TypeError as e:
        raise ConfigError(f"bad servo calibration {dict(entry)}: {e}") from e


def load_calibration(source: str | Path | Mapping[str, Any]) -> list[ServoCalibration]:
    """Calibrations from a YAML file (or its parsed mapping): ``servos: [ {id, name, ...} ]``."""
    if isinstance(source, Mapping):
        doc: Any = source
    else:
        try:
            doc = yaml.safe_load(Path(source).read_text())
        except (OSError, yaml.YAMLError) as e:
            raise ConfigError(f"cannot read servo calibration {source}: {e}") from e
    if not isinstance(doc, Mapping) or not isinstance(doc.get("servos"), list):
        raise ConfigError("servo calibration needs a top-level 'servos' list")
    cals = [calibration_from_mapping(e) for e in doc["servos"]]
    ids = [c.id for c in cals]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"duplicate servo ids in calibration: {ids}")
    names = [c.name for c in cals]
    if len(set(names)) != len(names):
        raise ConfigError(f"duplicate servo names in calibration: {names}")
    return sorted(cals, key=lambda c: c.id)
