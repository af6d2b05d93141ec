"""The servos the simulated robot moves with: one interface, two implementations.

:class:`ServoBank` is what :class:`~hopper_core.world.hopper.HopperWorld` needs from its
servos: where each output is (calibrated joint frame), how fast it turns, whether it holds
torque, how hard it drives, and ways to put the mechanism's load and stops on it.

* :class:`StandInServos` (the topic face, ``sim``): setpoints arrive as core types from the sim
  node; outputs move as a DC servo does (speed limit, speed falling with the load torque).
* :class:`EmulatedServos` (the wire face, ``sim-wire``): the servos are the wire-level
  :class:`~hopper_core.devices.servo_bus.ServoBusEmulator`'s, commanded by the real driver over
  a pseudo-terminal; this adapter only converts frames (raw <-> calibrated) and time.
"""

from __future__ import annotations

import math
from typing import Protocol

from hopper_core.devices.servo_bus import (
    OVERLOAD_AFTER_S,
    OVERLOAD_TORQUE_FACTOR,
    ServoBusEmulator,
)
from hopper_core.errors import CommandError
from hopper_core.protocol import control_table as ct
from hopper_core.protocol.cds5500 import StatusError
from hopper_core.robot import (
    MODE_JOINT,
    MODE_WHEEL,
    NO_LOAD_SPEED_RAD_S,
    STALL_TORQUE_NM,
    ServoReading,
    ServoSetpoint,
    ServoTable,
)


class ServoBank(Protocol):
    """The servos as the world's physics sees them (joint frame of the servo table)."""

    def step(self, dt_s: float) -> None: ...

    def position(self, servo_id: int) -> float:
        """Output angle, rad (wheel mode too: the accumulated turn)."""
        ...

    def velocity(self, servo_id: int) -> float:
        """Output speed, rad/s."""
        ...

    def torque_enabled(self, servo_id: int) -> bool: ...

    def load(self, servo_id: int) -> float:
        """The drive, a signed fraction of the stall torque (positive along the joint's
        positive sense): what the servo reports as its present load."""
        ...

    def set_load(self, servo_id: int, torque_nm: float) -> None:
        """External torque on the output (N m, positive along the joint's positive sense)."""
        ...

    def set_stops(self, servo_id: int, stops: tuple[float, float] | None) -> None:
        """Hard stops in the output's way (the mechanism's: the arm against the body or the
        ground), joint frame rad (lo, hi, infinite for none on that side); None: none."""
        ...

    def set_supply(self, voltage_v: float) -> None: ...


class _Servo:
    """One stand-in servo's state; mutated in place by the step (no allocation per substep)."""

    __slots__ = (
        "drive",
        "free",
        "goal",
        "hi",
        "lo",
        "load_nm",
        "max_speed",
        "mode",
        "overload",
        "position",
        "speed_limit",
        "stalled_s",
        "torque_enabled",
        "torque_limit",
        "velocity",
    )

    def __init__(self, mode: int, max_speed: float, max_torque: float) -> None:
        self.mode = mode
        self.max_speed = max_speed  # the table's ceiling, copied once (no lookup per substep)
        self.position = 0.0
        self.velocity = 0.0
        self.goal = 0.0
        self.speed_limit = NO_LOAD_SPEED_RAD_S
        self.torque_enabled = False
        self.torque_limit = max_torque  # the table's (the EEPROM's), until a command sets one
        self.load_nm = 0.0
        self.drive = 0.0  # the motor's drive (joint mode), signed fraction of stall torque
        self.lo = -math.inf  # hard stops in the output's way (set_stops), rad
        self.hi = math.inf
        self.overload = False  # the OVERLOAD alarm, latched until torque is enabled again
        self.stalled_s = 0.0  # time driven into a stop at the torque limit, s
        self.free = True  # no load and no stops (the joint step's fast path)


class StandInServos:
    """Servos as rate-limited DC actuators in the table's joint frame (the topic face).

    Wheel mode: the output turns at the commanded speed, less what the load takes (the motor
    law ``v = v_nl (u + tau_ext / tau_stall)`` with the drive ``u`` clipped to the torque
    limit, as :class:`~hopper_core.devices.servo_bus.EmulatedServo` computes it). Joint mode:
    the output moves to its goal at its speed limit, by the same law under a load (slower, or
    back-driven by one beyond its torque); against a stop (:meth:`set_stops`) it holds there
    and drives into it at its torque limit, as the wire emulator's servo does: held so for
    :data:`~hopper_core.devices.servo_bus.OVERLOAD_AFTER_S` it raises the OVERLOAD alarm and
    keeps :data:`~hopper_core.devices.servo_bus.OVERLOAD_TORQUE_FACTOR` of its torque (the
    CDS5500 reduces its torque on overload rather than switching it off) until its torque is
    enabled again. The present load it reports is its drive (as the emulator's duty).
    """

    def __init__(self, table: ServoTable) -> None:
        self.table = table
        self._servos = {c.id: _Servo(c.mode, c.max_speed, c.max_torque) for c in table.servos}
        self._order = tuple(self._servos.values())  # the step's loop, in table order
        self.supply_v = 7.4
        self.temperature_c = 25.0

    def command(self, sp: ServoSetpoint) -> None:
        """Apply a setpoint; CommandError (nothing changes) if the table refuses it."""
        self.table.check(sp)
        s = self._servos[sp.id]
        cal = self.table.by_id(sp.id)
        s.mode = sp.mode
        s.goal = sp.goal
        s.speed_limit = cal.max_speed if sp.speed == 0.0 else min(sp.speed, cal.max_speed)
        if sp.torque_enable and not s.torque_enabled:
            # Torque enabled again clears the overload (the driver writes the register when it
            # changes, or to clear errors).
            s.overload = False
            s.stalled_s = 0.0
        s.torque_enabled = sp.torque_enable
        if not math.isnan(sp.torque_limit):
            # A share of the table's max torque, as the driver writes it (EEPROM 14).
            s.torque_limit = sp.torque_limit * cal.max_torque

    def power_off(self) -> None:
        """The supply cut (or back): every servo limp, its torque off (the RAM's default)."""
        for s in self._order:
            s.torque_enabled = False
            s.velocity = 0.0
            s.drive = 0.0
            s.overload = False  # RAM at its power-up state: no alarm latched
            s.stalled_s = 0.0

    def step(self, dt_s: float) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s!r}")
        for s in self._order:
            if not s.torque_enabled:
                s.velocity = 0.0
                s.drive = 0.0
                s.stalled_s = 0.0
            elif s.mode == MODE_WHEEL:
                cap = s.max_speed
                goal = s.goal
                want = -cap if goal < -cap else cap if goal > cap else goal
                lim = s.torque_limit
                u = want / NO_LOAD_SPEED_RAD_S
                u = -lim if u < -lim else lim if u > lim else u
                # The load can slow the output, never reverse a driven one.
                v = NO_LOAD_SPEED_RAD_S * (u + s.load_nm / STALL_TORQUE_NM)
                if want > 0.0:
                    s.velocity = v if v > 0.0 else 0.0
                elif want < 0.0:
                    s.velocity = v if v < 0.0 else 0.0
                else:
                    s.velocity = 0.0
                s.position += s.velocity * dt_s
            else:
                error = s.goal - s.position
                max_step = s.speed_limit * dt_s
                move = -max_step if error < -max_step else max_step if error > max_step else error
                u = move / dt_s / NO_LOAD_SPEED_RAD_S
                lim = s.torque_limit
                if s.free and not s.overload and -lim <= u <= lim:  # nothing in its way
                    s.position += move
                    s.velocity = move / dt_s
                    s.drive = u
                    s.stalled_s = 0.0
                else:
                    self._joint_step(s, dt_s, move)

    @staticmethod
    def _joint_step(s: _Servo, dt_s: float, move: float) -> None:
        """Joint mode under a load, against a stop or the torque limit: the motor law."""
        lim = s.torque_limit * (OVERLOAD_TORQUE_FACTOR if s.overload else 1.0)
        ext = s.load_nm / STALL_TORQUE_NM
        u = move / dt_s / NO_LOAD_SPEED_RAD_S - ext
        if u > lim or u < -lim:  # the load takes more than the drive gives: slower, or back
            u = lim if u > lim else -lim
            move = NO_LOAD_SPEED_RAD_S * (u + ext) * dt_s
            if abs(ext) > lim:  # back-driven: its torque cannot hold the load
                s.overload = True
        position = s.position + move
        if move > 0.0 and position > s.hi:
            position = s.hi if s.hi > s.position else s.position
        elif move < 0.0 and position < s.lo:
            position = s.lo if s.lo < s.position else s.position
        stopped = position != s.position + move
        if stopped and move * u > 0.0:
            # Driving into a stop: the position loop never gets there, the drive saturates.
            u = lim if u > 0.0 else -lim
            s.stalled_s += dt_s
            if s.stalled_s >= OVERLOAD_AFTER_S - 1e-12:
                s.overload = True
        else:
            s.stalled_s = 0.0
        if stopped:
            move = position - s.position
        s.position = position
        s.velocity = move / dt_s
        s.drive = u

    def position(self, servo_id: int) -> float:
        return self._servos[servo_id].position

    def velocity(self, servo_id: int) -> float:
        return self._servos[servo_id].velocity

    def torque_enabled(self, servo_id: int) -> bool:
        return self._servos[servo_id].torque_enabled

    def load(self, servo_id: int) -> float:
        s = self._servos[servo_id]
        if not s.torque_enabled:
            return 0.0
        if s.mode == MODE_WHEEL:
            u = s.velocity / NO_LOAD_SPEED_RAD_S - s.load_nm / STALL_TORQUE_NM
            return max(-1.0, min(1.0, u))
        return s.drive

    def error(self, servo_id: int) -> int:
        """The status error bits the servo reports (OVERLOAD: the stand-in's one alarm)."""
        return int(StatusError.OVERLOAD) if self._servos[servo_id].overload else 0

    def set_load(self, servo_id: int, torque_nm: float) -> None:
        s = self._servos[servo_id]
        s.load_nm = torque_nm
        s.free = s.load_nm == 0.0 and s.lo == -math.inf and s.hi == math.inf

    def set_stops(self, servo_id: int, stops: tuple[float, float] | None) -> None:
        s = self._servos[servo_id]
        s.lo, s.hi = (-math.inf, math.inf) if stops is None else stops
        s.free = s.load_nm == 0.0 and s.lo == -math.inf and s.hi == math.inf

    def set_supply(self, voltage_v: float) -> None:
        self.supply_v = voltage_v

    def readings(self, stamp: float) -> list[ServoReading]:
        """A poll of every servo as the driver would publish it, sorted by id."""
        out = []
        for c in self.table.servos:
            s = self._servos[c.id]
            wheel = s.mode == MODE_WHEEL
            raw = c.joint_to_raw(math.remainder(s.position, 2 * math.pi) if wheel else s.position)
            out.append(
                ServoReading(
                    id=c.id,
                    name=c.name,
                    mode=s.mode,
                    online=True,
                    torque_enabled=s.torque_enabled,
                    moving=abs(s.velocity) > 1e-6,
                    position=math.nan if wheel else s.position,
                    velocity=s.velocity,
                    load=self.load(c.id),
                    voltage=self.supply_v,
                    temperature=self.temperature_c,
                    raw_position=max(0, min(1023, ct.rad_to_ticks(raw))),
                    error=self.error(c.id),
                    stamp=stamp,
                    slow_stamp=stamp,
                )
            )
        return out


class EmulatedServos:
    """The wire-level emulator's servos seen in the table's joint frame (the wire face).

    ``origin`` is the emulator's time at world time 0: the world steps the emulator's physics
    to ``origin + world time``, the same clock its pty server answers the driver on.
    """

    def __init__(self, bus: ServoBusEmulator, table: ServoTable, origin: float = 0.0) -> None:
        missing = [c.id for c in table.servos if c.id not in bus.servos]
        if missing:
            raise CommandError(f"the emulated bus has no servo(s) {missing}")
        self.bus = bus
        self.table = table
        self.origin = origin
        self._t = 0.0
        self._turns = {c.id: 0.0 for c in table.servos}

    def step(self, dt_s: float) -> None:
        self._t += dt_s
        self.bus.advance_to(self.origin + self._t)

    def position(self, servo_id: int) -> float:
        return self.table.by_id(servo_id).raw_to_joint(self.bus.servos[servo_id].angle)

    def velocity(self, servo_id: int) -> float:
        return self.bus.servos[servo_id].velocity * self.table.by_id(servo_id).direction

    def torque_enabled(self, servo_id: int) -> bool:
        return self.bus.servos[servo_id].get("torque_enable") == 1

    def load(self, servo_id: int) -> float:
        return self.bus.servos[servo_id].duty * self.table.by_id(servo_id).direction

    def set_load(self, servo_id: int, torque_nm: float) -> None:
        self.bus.servos[servo_id].external_torque = torque_nm * self.table.by_id(servo_id).direction

    def set_stops(self, servo_id: int, stops: tuple[float, float] | None) -> None:
        """The emulated servo's :attr:`~hopper_core.devices.servo_bus.EmulatedServo.stops`
        (raw frame), replacing any it had."""
        servo = self.bus.servos[servo_id]
        if stops is None:
            servo.stops = None
            return
        cal = self.table.by_id(servo_id)
        a, b = cal.joint_to_raw(stops[0]), cal.joint_to_raw(stops[1])
        servo.stops = (min(a, b), max(a, b))

    def set_supply(self, voltage_v: float) -> None:
        for s in self.bus.servos.values():
            s.supply_voltage = voltage_v


__all__ = ["MODE_JOINT", "EmulatedServos", "ServoBank", "StandInServos"]
