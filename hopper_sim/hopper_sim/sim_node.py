"""Simulation node: stands in for the servo driver and the board link over the same topics.

It publishes ``servo/states`` and ``board/state`` as the hardware drivers would, obeys
``servo/commands``, and publishes ``/clock`` so every other node can run on simulated time
(``use_sim_time``), faster than real time when ``time_scale`` > 1. Each jump it plays is
published on ``hopper/takeoff`` (source SIMULATED). The world itself is
:class:`hopper_core.world.hopper.HopperWorld`; this node only converts messages and keeps time.
"""

from __future__ import annotations

import math
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from hopper_control.convert import takeoff_report
from hopper_control.parameters import ParamSpec, T, declare_table
from hopper_control.runner import run
from hopper_core.errors import CommandError, ConfigError, HopperError
from hopper_core.params import load_params
from hopper_core.world import BoardReading, ServoReading, ServoSetpoint, ServoSpec
from hopper_core.world.hopper import HopperWorld, WorldParams
from hopper_msgs.msg import BoardState, ServoCommands, ServoState, ServoStates, TakeoffReport


def sim_time_msg(t_s: float) -> Time:
    """builtin_interfaces/Time for ``t_s`` seconds of simulated time."""
    sec = math.floor(t_s)
    return Time(sec=int(sec), nanosec=min(999_999_999, round((t_s - sec) * 1e9)))


def servo_state_msg(reading: ServoReading, stamp: Time) -> ServoState:
    """hopper_msgs/ServoState from a core reading."""
    return ServoState(
        id=reading.id,
        name=reading.name,
        mode=reading.mode,
        online=reading.online,
        torque_enabled=reading.torque_enabled,
        moving=reading.moving,
        position=reading.position,
        velocity=reading.velocity,
        load=reading.load,
        voltage=reading.voltage,
        temperature=reading.temperature,
        raw_position=reading.raw_position,
        error=reading.error,
        stamp=stamp,
        slow_stamp=stamp,
    )


def board_state_msg(reading: BoardReading, stamp: Time) -> BoardState:
    """hopper_msgs/BoardState from a core reading; link statistics of a perfect link."""
    msg = BoardState()
    msg.header.stamp = stamp
    msg.header.frame_id = "board"
    msg.adc_names = [s.name for s in reading.adc]
    msg.adc_raw = [s.raw for s in reading.adc]
    msg.adc_values = [s.value for s in reading.adc]
    msg.adc_units = [s.unit for s in reading.adc]
    msg.digital_inputs = reading.digital_inputs
    msg.digital_outputs = reading.digital_outputs
    msg.board_uptime_ms = reading.uptime_ms
    msg.link_up = True
    msg.protocol_version = 1
    msg.firmware_version = "sim"
    msg.round_trip_time = 0.0
    return msg


_D = T.PARAMETER_DOUBLE
_W = WorldParams()
PARAMETERS: dict[str, ParamSpec] = {
    "servo_ids": ([1, 2, 3, 4], T.PARAMETER_INTEGER_ARRAY, "bus IDs of the simulated servos", None),
    "servo_names": (
        ["screw", "pawl", "righting", "steering"],
        T.PARAMETER_STRING_ARRAY,
        "joint names, one per servo_ids entry",
        None,
    ),
    "servo_modes": (
        [1, 0, 0, 0],
        T.PARAMETER_INTEGER_ARRAY,
        "start-up mode per servo: 0 joint, 1 wheel",
        None,
    ),
    "physics_rate_hz": (1000.0, _D, "world step rate, Hz", (1.0, 1e5)),
    "servo_rate_hz": (50.0, _D, "servo/states rate, Hz (sim time)", (0.1, 1000.0)),
    "board_rate_hz": (20.0, _D, "board/state rate, Hz (sim time)", (0.1, 1000.0)),
    "time_scale": (1.0, _D, "simulated seconds per wall second", (0.01, 100.0)),
    "duration_s": (
        0.0,
        _D,
        "stop after this much simulated time, s; 0 = run until stopped",
        (0.0, 1e7),
    ),
    "stroke_time_s": (
        _W.stroke_time_s,
        _D,
        "nut end stop to end stop at no-load screw speed, s",
        (0.1, 3600.0),
    ),
    "pawl_trip_rad": (
        _W.pawl_trip_rad,
        _D,
        "pawl servo angle that trips the pawl, rad",
        (-2.6, 2.6),
    ),
    "righting_angle_rad": (
        _W.righting_angle_rad,
        _D,
        "righting servo angle that rights the robot, rad",
        (-2.6, 2.6),
    ),
    "gravity_mps2": (_W.gravity_mps2, _D, "gravity, m/s^2 (Moon 1.62, Mars 3.71)", (0.01, 100.0)),
    "mu_s": (_W.mu_s, _D, "static friction of foot on ground", (0.0, 10.0)),
    "mu_d": (_W.mu_d, _D, "dynamic friction of foot on ground", (0.0, 10.0)),
    "initial_soc": (_W.initial_soc, _D, "battery state of charge at start, 0..1", (0.01, 1.0)),
    "solar_power_w": (_W.solar_power_w, _D, "power the panel delivers, W", (0.0, 1000.0)),
    "params_file": ("", T.PARAMETER_STRING, "mechanism parameter YAML; empty = packaged", None),
}
_WORLD_KEYS = (
    "stroke_time_s",
    "pawl_trip_rad",
    "righting_angle_rad",
    "gravity_mps2",
    "mu_s",
    "mu_d",
    "initial_soc",
    "solar_power_w",
)


class SimNode(Node):
    """Owns a :class:`HopperWorld`, steps it on a wall timer, publishes what hardware would."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sim_node", **kwargs)

        p = declare_table(self, PARAMETERS)
        ids, names, modes = list(p["servo_ids"]), list(p["servo_names"]), list(p["servo_modes"])
        self._physics_rate_hz = float(p["physics_rate_hz"])
        self._servo_rate_hz = float(p["servo_rate_hz"])
        self._board_rate_hz = float(p["board_rate_hz"])
        self._time_scale = float(p["time_scale"])
        self._duration_s = float(p["duration_s"])
        world_params = WorldParams(**{k: float(p[k]) for k in _WORLD_KEYS})
        params_file = str(p["params_file"])
        if not (len(ids) == len(names) == len(modes)):
            raise ConfigError(
                f"servo_ids, servo_names and servo_modes must have equal length, got "
                f"{len(ids)}, {len(names)}, {len(modes)}"
            )
        substeps = self._physics_rate_hz / self._servo_rate_hz
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ConfigError(
                f"physics_rate_hz ({self._physics_rate_hz}) must be a whole multiple of "
                f"servo_rate_hz ({self._servo_rate_hz})"
            )
        if not self._time_scale > 0.0:
            raise ConfigError(f"time_scale must be > 0, got {self._time_scale}")
        self._substeps = round(substeps)
        self._world = HopperWorld(
            [
                ServoSpec(id=int(i), name=str(n), mode=int(m))
                for i, n, m in zip(ids, names, modes, strict=True)
            ],
            params=world_params,
            hopper=load_params(params_file or None),
        )
        self._next_board_s = 0.0
        self._refused = 0
        self._last_refusal = ""
        self.finished = False

        # Reliable: matches both rclpy's best-effort time source and reliable tools.
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._servo_pub = self.create_publisher(ServoStates, "servo/states", 10)
        self._board_pub = self.create_publisher(BoardState, "board/state", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self._takeoff_pub = self.create_publisher(TakeoffReport, "hopper/takeoff", 10)
        self.create_subscription(ServoCommands, "servo/commands", self._on_commands, 10)
        self.create_timer(1.0 / self._servo_rate_hz / self._time_scale, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"ready: {len(ids)} servos, physics {self._physics_rate_hz:.0f} Hz, "
            f"time scale {self._time_scale:g}"
        )

    @property
    def sim_time_s(self) -> float:
        return self._world.time_s

    @property
    def world(self) -> HopperWorld:
        return self._world

    def summary(self) -> str:
        """Where the robot went, printed when the node stops."""
        w = self._world
        return (
            f"{w.time_s:.1f} s simulated, {len(w.jumps)} jump(s), at ({w.x_m:.2f}, {w.y_m:.2f}) m, "
            f"{'upright' if w.upright else 'not upright'}, battery {w.soc * 100:.1f} %"
        )

    def _on_commands(self, msg: ServoCommands) -> None:
        for command in msg.commands:
            setpoint = ServoSetpoint(
                id=command.id,
                mode=command.mode,
                goal=command.goal,
                speed=command.speed,
                torque_limit=command.torque_limit,
                torque_enable=command.torque_enable,
            )
            try:
                self._world.command(setpoint)
            except CommandError as e:
                self._refused += 1
                self._last_refusal = str(e)
                self.get_logger().warning(f"refused servo command: {e}")

    def _tick(self) -> None:
        if self.finished:
            return
        dt = 1.0 / self._physics_rate_hz
        for _ in range(self._substeps):
            try:
                jump = self._world.step(dt)
            except HopperError as e:
                # The takeoff model failed on this release: say so and keep simulating (the
                # spring is spent, the robot stays where it is) rather than kill the stand-in.
                self._refused += 1
                self._last_refusal = f"jump not simulated: {e}"
                self.get_logger().error(self._last_refusal)
                continue
            if jump is not None:
                r = jump.result
                self.get_logger().info(
                    f"jump {jump.number}: charge {jump.charge:.2f}, {r.takeoff_speed_mps:.2f} m/s at "
                    f"{math.degrees(r.takeoff_angle_rad):.1f} deg, lands {r.landing_x_m:.2f} m ahead "
                    f"{'upright' if r.landed_upright else 'on its side'}"
                )
                self._takeoff_pub.publish(
                    takeoff_report(
                        r,
                        TakeoffReport.SOURCE_SIMULATED,
                        jump.number,
                        sim_time_msg(self._world.time_s),
                    )
                )
        now = self._world.time_s
        stamp = sim_time_msg(now)
        self._clock_pub.publish(Clock(clock=stamp))
        states = ServoStates()
        states.header.stamp = stamp
        states.header.frame_id = "servo_bus"
        states.servos = [servo_state_msg(r, stamp) for r in self._world.servos()]
        self._servo_pub.publish(states)
        if now + 1e-9 >= self._next_board_s:
            self._board_pub.publish(board_state_msg(self._world.board(), stamp))
            self._next_board_s += 1.0 / self._board_rate_hz
        if self._duration_s > 0.0 and now + 1e-9 >= self._duration_s:
            self.get_logger().info(f"simulated {now:.2f} s, stopping")
            self.finished = True

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if self._refused else DiagnosticStatus.OK,
            name=f"{self.get_name()}: world",
            hardware_id="sim",
            message=self._last_refusal or "running",
            values=[
                KeyValue(key="sim_time_s", value=f"{self._world.time_s:.3f}"),
                KeyValue(key="refused_commands", value=str(self._refused)),
                KeyValue(key="jumps", value=str(len(self._world.jumps))),
                KeyValue(key="position_m", value=f"{self._world.x_m:.3f},{self._world.y_m:.3f}"),
                KeyValue(key="battery_soc", value=f"{self._world.soc:.4f}"),
                KeyValue(key="time_scale", value=str(self._time_scale)),
            ],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = sim_time_msg(self._world.time_s)
        self._diag_pub.publish(array)


def main(args: list[str] | None = None) -> None:
    run(SimNode, args, summary=True)
