"""Simulation node: stands in for the servo driver and the board link over the same topics.

It publishes ``servo/states`` and ``board/state`` as the hardware drivers would, obeys
``servo/commands``, and publishes ``/clock`` so every other node can run on simulated time
(``use_sim_time``), faster than real time when ``time_scale`` > 1. Each jump it plays is
published on ``hopper/takeoff`` (source SIMULATED), the world's pose on ``sim/ground_truth``.

It stands in for the board link's ``board/hibernate`` too (hopper_msgs/Hibernate, the same
answers: the board's firmware is :class:`hopper_core.world.hibernation.BoardSleep` here): the
cut follows ``shutdown_s`` later (the world's ``power_cut``: the companion and the servos draw
nothing; ``board/state`` then says ``link_up`` false with DO_POWER_CUT, as the board link's
HIBERNATING does, and the servos answer nothing), the wake by light or time. DO_HEATER is the
world's thermostat (the board's thresholds).

The long-horizon mode (``leap_step_s`` > 0, the lunar profile): while the robot rests and
``power/budget`` says the next hop is a while away (or the board sleeps), sim time leaps in
steps of ``leap_step_s`` (:meth:`~hopper_core.world.pacing.Pacer.tick`), one ``/clock``,
``board/state`` and ``servo/states`` per step, until the budget's time, a servo command, or the
board's wake. With ``world_log`` set the world's ledger rows (state of charge, panel, heat, the
energy ledger) go to that JSON-lines file, and the summary carries the ledger.

The node is an adapter. The world and its time keeping (frames per /clock, catch-up, the
takeoff computed off the tick, the pace topic's lead and barriers, the heartbeat while sim time
stands still) are :class:`hopper_core.world.pacing.PacedSim`, documented and tested there; what
it says of the world and answers as the board (the budget's hold, hibernate, the day lines, the
diagnostics, the world log) is :mod:`hopper_core.world.reporting`. Each callback reads the steady
clock once, hands it to the core and publishes what comes back through
:class:`hopper_ros.sim_outputs.SimOutputs`: per frame the inputs first (``servo/states``,
``board/state`` when due), then ``/clock``, so a node whose clock reaches a frame has its inputs. A stamp on the pace topic that the clock stood
waiting for releases the held frame in its own callback, not at the next wall tick. With one
prediction child per hop that took the sim profile at 50x asked from 22.9x to 26-31x on a quiet
machine (``benchmarks/bench_sim_speed.py``).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from hopper_core import names
from hopper_core.errors import CommandError
from hopper_core.world import reporting
from hopper_core.world.hopper import HopperWorld, WorldParams
from hopper_core.world.pacing import Output, PacedSim, Predict, SimConfig
from hopper_core.world.reporting import DayProgress, Refusals, SimLogConfig, WorldLog
from hopper_msgs.msg import EnergyBudget, HopperState, ServoCommands
from hopper_msgs.srv import Hibernate
from hopper_ros import qos
from hopper_ros.auth import NODE, OPERATOR_OR_NODE, NodeAuth
from hopper_ros.convert import setpoint, stamp_s, wake_settings
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run
from hopper_ros.sim_outputs import SimOutputs, jump_line

#: The node's parameters are the core simulator's (one declaration, in hopper_core).
SimNodeConfig = SimConfig

__all__ = ["Predict", "SimLogConfig", "SimNode", "SimNodeConfig", "main"]


class SimNode(Node):
    """Owns a :class:`PacedSim`, ticks it on a wall timer, publishes what hardware would."""

    def __init__(self, *, predict: Predict | None = None, **kwargs: Any) -> None:
        """``predict`` replaces the takeoff model (tests); ``kwargs`` go to rclpy's Node."""
        super().__init__("sim_node", **kwargs)
        p = declare_config(self, SimNodeConfig)
        # The takeoff runs here, off the executor; one jump at a time.
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-takeoff")
        world = declare_config(self, WorldParams)
        log = declare_config(self, SimLogConfig)
        self._sim = PacedSim(p, world, time.monotonic(), executor=self._pool, predict=predict)
        self._log = WorldLog(log.world_log, world, self._sim)
        self._days = DayProgress()
        self._refusals = Refusals()
        # It stands in for the drivers: it signs their streams, checks what it obeys.
        self._auth = NodeAuth(self, signs=True)
        self._out = SimOutputs(self, self._auth)
        if p.pace_topic:
            topic = str(p.pace_topic)
            self.create_subscription(
                HopperState, topic, self._on_pace, qos.reader(topic, qos.DEPTH)
            )
        self.create_subscription(
            ServoCommands, names.SERVO_COMMANDS, self._on_commands, qos.of(names.SERVO_COMMANDS)
        )
        self.create_subscription(EnergyBudget, names.BUDGET, self._on_budget, qos.of(names.BUDGET))
        self.create_service(Hibernate, names.BOARD_HIBERNATE, self._on_hibernate)
        pacer = self._sim.pacer
        self.frame_timer = self.create_timer(pacer.frame_wall_s, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self._auth.gate_parameters()  # after the last declaration
        table = self._sim.table
        self.get_logger().info(
            f"ready: {len(table.servos)} servos from {table.source}, physics "
            f"{p.physics_rate_hz:.0f} Hz, time scale {p.time_scale:g}, /clock every "
            f"{pacer.frame_s * 1000:.0f} ms of sim time ({1.0 / pacer.frame_wall_s:.0f} Hz of "
            "wall time)"
        )

    @property
    def sim(self) -> PacedSim:
        return self._sim

    @property
    def world(self) -> HopperWorld:
        return self._sim.world

    @property
    def sim_time_s(self) -> float:
        return self._sim.world.time_s

    @property
    def finished(self) -> bool:
        """``duration_s`` of sim time is done (the runner stops the node)."""
        return self._sim.pacer.finished

    def summary(self) -> str:
        """Where the robot went, printed when the node stops; the ledger, the leaps."""
        return reporting.summary(self._sim, time.monotonic())

    def destroy_node(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._auth.close()
        self._log.close()
        super().destroy_node()

    def _on_commands(self, msg: ServoCommands) -> None:
        refused = self._auth.refuse_stream(names.SERVO_COMMANDS, msg, NODE)
        if refused is not None:  # dropped: the simulated servos obey the cycle only
            self._refusals.add(str(refused))
            return
        for command in msg.commands:
            try:
                self._sim.command(setpoint(command))
            except CommandError as e:
                self._refusals.add(str(e))
                self.get_logger().warning(f"refused servo command: {e}")

    def _on_budget(self, msg: EnergyBudget) -> None:
        """The power monitor's next hop: sim time may leap to it while the robot rests."""
        if self._auth.refuse_stream(names.BUDGET, msg, NODE) is not None:
            return  # a stranger's budget makes no leap
        wait = float(msg.time_to_next_hop)
        self._sim.hold(reporting.budget_hold(msg.hop_allowed, stamp_s(msg.header.stamp), wait))

    def _on_hibernate(self, req: Hibernate.Request, res: Hibernate.Response) -> Any:
        """The board link's service, answered as the board would (at once: no wire here)."""
        refused = self._auth.refuse_request(names.BOARD_HIBERNATE, req, OPERATOR_OR_NODE)
        if refused is not None:
            res.error_code, res.error_msg = int(refused.code), str(refused)
            return res
        answer = reporting.hibernate(self._sim, lambda: wake_settings(req))
        res.error_code, res.error_msg = answer.code, answer.message
        self.log_at(answer.level, answer.line)
        return res

    def _on_pace(self, msg: HopperState) -> None:
        self._publish(self._sim.on_stamp(stamp_s(msg.header.stamp), time.monotonic()))

    def _tick(self) -> None:
        self._publish(self._sim.tick(time.monotonic()))

    def _publish(self, out: Output) -> None:
        """What the core ran, in its order: takeoffs, frames, or the held frame again."""
        log = self.get_logger()
        for text in out.info:
            log.info(text)
        for text in out.warnings:
            log.warning(text)
        for text in out.errors:
            self._refusals.add(text)
            log.error(text)
        self._log.write(out.samples)
        day = self._days.line(self._sim) if out.samples else None
        if day is not None:
            log.info(day)
        for jump in out.landed:
            log.info(jump_line(jump))
            self._out.takeoff(jump)
            self._log.write([{"jump": jump.number, "t_s": jump.release_time_s}])
        for frame in out.frames:
            self._out.frame(frame)
        if out.heartbeat:
            self._out.heartbeat()

    def _publish_diagnostics(self) -> None:
        extra = self._auth.diagnostic_values()[1]
        status = reporting.world_status(self._sim, self._refusals, extra)
        self._out.diagnostics(status, self.sim_time_s)


def main(args: list[str] | None = None) -> None:
    run(SimNode, args, summary=True)
