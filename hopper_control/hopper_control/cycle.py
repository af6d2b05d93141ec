"""Cycle node: the charge / lock / release / jump cycle of the hopper as a ROS 2 node.

A thin adapter around :class:`hopper_core.cycle.supervisor.CycleSupervisor`, which decides
everything: each callback converts its message, reads the clocks once, calls the supervisor and
carries out the :class:`~hopper_core.cycle.supervisor.Effects` it returns. What stays here is
what only a node can do: timers, publishers, goal handles, the writer thread, and the child
process that runs the takeoff model (numba never loads here). Interfaces (hopper_core.names):
the ``hopper/hop`` action, the ``hopper/*`` services, ``hopper/state`` (20 Hz and on a change),
``hopper/takeoff``, ``odom``, ``hopper/path``, ``servo/commands``, ``diagnostics``; in:
``board/state``, ``servo/states``, ``teleop/command``, ``power/budget``. Services and the action
are coroutines (hopper_ros.coro, hopper_ros.steps): no callback blocks, no task polls.

Authorisation (docs/authorisation.md): every goal, service request and teleop command must be
signed by an operator key, every servo/states, board/state and power/budget message by a node key
(hopper_ros.auth.NodeAuth, the checks in hopper_core.auth); a refusal answers UNAUTHORIZED or
drops the message, so nothing an unsigned message asks is done. What the cycle sends the driver
(servo/commands) it signs with its own key. The hop action is hopper_ros.hop_action (a hop cannot
be cancelled with auth required: action_msgs/CancelGoal has no room for a signature;
``hopper/abort`` stops it).
"""

from __future__ import annotations

import os
from typing import Any

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType

import hopper_msgs.srv
from hopper_core import names
from hopper_core.auth import AuthError
from hopper_core.cycle import CycleConfig, Operation, Outcome
from hopper_core.cycle.persist import save as save_record
from hopper_core.cycle.supervisor import (
    Clocks,
    CycleSupervisor,
    Effects,
    SupervisorConfig,
    restored_record,
    supervisor_inputs,
)
from hopper_core.dynamics.worker import PredictionWorker
from hopper_core.power.spring import SpringEnergyCurve
from hopper_msgs.msg import (
    BoardState,
    EnergyBudget,
    ServoStates,
    TeleopCommand,
)
from hopper_msgs.srv import Abort, Charge, Discharge, Release, Reset, SelfRight, Steer
from hopper_ros import coro
from hopper_ros.auth import NODE, OPERATOR, NodeAuth
from hopper_ros.convert import (
    board_reading_or_why,
    budget_verdict,
    hibernate_request_msg,
    servo_reading,
)
from hopper_ros.convert_cycle import (
    prediction_report,
    teleop_input,
)
from hopper_ros.coro import Signal
from hopper_ros.cycle_outputs import CycleOutputs
from hopper_ros.durable import EventLogWriter
from hopper_ros.hop_action import HopAction
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run
from hopper_ros.steps import StepDriver


class CycleNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("cycle", **kwargs)
        p = declare_config(self, SupervisorConfig)
        hopper, table, from_table = supervisor_inputs(p)
        config = declare_config(self, CycleConfig, **from_table)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall = Clock(clock_type=ClockType.SYSTEM_TIME)
        self._state_file = os.path.expanduser(str(p.state_file))
        record = restored_record(self._state_file, self.get_logger().error)
        self._events = EventLogWriter("cycle-durable", str(p.event_log), self.get_logger().error)
        sim_time = bool(self.get_parameter("use_sim_time").value)
        self._predictor = PredictionWorker()  # a child process per hop: numba never loads here
        self.supervisor = CycleSupervisor(
            p,
            config,
            table,
            hopper,
            self._predictor,
            spring_energy=SpringEnergyCurve(hopper),
            record=record,
            sim_time=sim_time,
            durable=bool(self._state_file),
        )
        self._waiters: dict[int, Signal[Outcome]] = {}  # run id -> its Outcome, once in
        self._wake = coro.Broadcast()  # at a phase change, an outcome and at 2 Hz
        self._steps = StepDriver(self._begin, self._t, self._wake)
        if (reach := self.supervisor.reach_call()) is not None:
            # In a child, awaited on this node's executor as a plan is (never on a pool thread).
            coro.drive(
                self, self._steps.plan(reach), lambda r, e: self.supervisor.reach_known(e or r)
            )
        self._auth = NodeAuth(self, signs=True, on_refusal=self._auth_refused)

        self.subscribe(BoardState, names.BOARD_STATE, self._on_board)
        self.subscribe(ServoStates, names.SERVO_STATES, self._on_servos)
        self.subscribe(TeleopCommand, names.TELEOP, self._on_teleop)
        self.subscribe(EnergyBudget, names.BUDGET, self._on_budget)
        self._out = CycleOutputs(self, self.supervisor, self._auth, self._on_commands_matched)
        self._hibernate_client = self.create_client(
            hopper_msgs.srv.Hibernate, names.BOARD_HIBERNATE
        )
        # Services await the supervisor's outcome as coroutines, in a reentrant group of their
        # own: nothing they do holds the control timer or the sensors.
        services = ReentrantCallbackGroup()
        for srv_type, name, handler in (
            (Charge, "charge", self._srv_charge),
            (Release, "release", self._srv_release),
            (Abort, "abort", self._srv_abort),
            (Discharge, "discharge", self._srv_discharge),
            (SelfRight, "self_right", self._srv_self_right),
            (Steer, "steer", self._srv_steer),
            (Reset, "reset", self._srv_reset),
        ):
            self.create_service(
                srv_type, names.CYCLE_SERVICES[name], handler, callback_group=services
            )
        self._hop = HopAction(
            self, self.supervisor, self._steps, self._auth, t=self._t, apply=self._apply
        )
        self.create_timer(1.0, self._out.odometry)
        self._tick_timer = self.create_timer(self.supervisor.control_period_s, self._control)
        # The supervisor's watchdog: if the node clock (a simulator's /clock) stops, the control
        # tick stops with it; this steady timer then runs it, so stale inputs still fault.
        if sim_time:
            self.create_timer(self.supervisor.control_period_s, self._watchdog, clock=self._steady)
        # Until start-up is over, say what it waits for on the steady clock too.
        self._startup_timer = self.create_timer(0.5, self._start_up_status, clock=self._steady)
        self.create_timer(1.0, self._out.diagnostics)
        self.create_timer(0.5, self._wake.wake)  # Hop feedback at least at 2 Hz
        self._auth.gate_parameters()  # after the last declaration

    # ----- time and effects ---------------------------------------------------------------
    def _t(self) -> Clocks:
        return Clocks(
            self.get_clock().now().nanoseconds * 1e-9,
            self._steady.now().nanoseconds * 1e-9,
            self._wall.now().nanoseconds * 1e-9,
        )

    def _apply(self, t: Clocks | None = None) -> None:
        """Carry out what the supervisor asked for (see Effects)."""
        sup = self.supervisor
        fx: Effects = sup.take_effects()
        self._out.setpoints(fx.commands)
        for level, text in fx.logs:
            self.log_at(level, text)
        for line in fx.events:
            self._events.write(line.kind, line.steady_s, line.args, line.fields)
        for outcome in fx.outcomes:
            waiter = self._waiters.pop(outcome.run_id, None)
            if waiter is not None and not waiter.done():
                waiter.set_result(outcome)
        self._out.takeoffs(fx.takeoffs)
        if fx.record is not None:
            # On this thread, not the writer's: the record must be on disk before the next
            # command goes out (a kill -9 in RELEASE must not lose the hop; fault matrix).
            try:
                save_record(self._state_file, fx.record)
            except OSError as e:
                sup.record_not_written(f"durable state write failed: {e}")
        if fx.state:
            self._out.state(t or self._t())
        if fx.odometry:
            self._out.odometry()
        if fx.path:
            self._out.path()
        if fx.phase_changed:
            self._wake.wake()
        if fx.hibernate is not None:  # the night: its answer back to the supervisor
            request = self._auth.sign(names.BOARD_HIBERNATE, hibernate_request_msg(fx.hibernate))
            self.call_answered(self._hibernate_client, request, self._on_hibernated, "hibernate")
        sup.pace_ticks()
        self.retime(self._tick_timer, sup.tick_period_s)

    # ----- inputs -------------------------------------------------------------------------
    def _auth_refused(self, interface: str, e: AuthError) -> None:
        fields = {"interface": interface, "check": e.check.value}
        self._events.write("refusal", self._t().steady_s, (int(e.code), str(e)), fields)

    def _refused(self, interface: str, request: Any, response: Any) -> bool:
        """True (and ``response`` filled: UNAUTHORIZED, the phase) if ``request`` is not
        signed by an operator's key for ``interface``."""
        e = self._auth.refuse_request(interface, request, OPERATOR)
        if e is None:
            return False
        response.error_code, response.error_msg = int(e.code), str(e)
        if hasattr(response, "phase"):
            response.phase = int(self.supervisor.ctl.phase)
        return True

    def _on_board(self, msg: BoardState) -> None:
        if self._auth.refuse_stream(names.BOARD_STATE, msg, NODE) is not None:
            return  # a stranger's board/state latches nothing: the freshness runs on ours
        self.supervisor.on_board(board_reading_or_why(msg), self._t())
        self._apply()

    def _on_servos(self, msg: ServoStates) -> None:
        if self._auth.refuse_stream(names.SERVO_STATES, msg, NODE) is not None:
            return
        self.supervisor.on_servos([servo_reading(s) for s in msg.servos], self._t())
        self._apply()

    def _on_budget(self, m: EnergyBudget) -> None:
        if self._auth.refuse_stream(names.BUDGET, m, NODE) is not None:
            return
        self.supervisor.on_budget(t=self._t(), **budget_verdict(m))

    def _on_hibernated(self, code: int, words: str) -> None:
        self.supervisor.on_hibernate_answer(code, words, self._t())
        self._apply()

    def _on_teleop(self, msg: TeleopCommand) -> None:
        if self._auth.refuse_stream(names.TELEOP, msg, OPERATOR) is not None:
            return  # refreshes no deadman and no teleop timeout
        self.supervisor.on_teleop(teleop_input(msg), self._t())
        self._apply()

    # ----- the loop -----------------------------------------------------------------------
    def _control(self) -> None:
        t = self._t()
        self.supervisor.tick(t)
        self._apply(t)

    def _watchdog(self) -> None:
        self.supervisor.watchdog(self._t())
        self._apply()

    def _start_up_status(self) -> None:
        if self.supervisor.start_up_status(self._t()):
            self._startup_timer.cancel()
        self._apply()

    def _on_commands_matched(self, info: Any) -> None:
        """A new reader of servo/commands (a respawned servo driver, or this cycle's driver
        discovered late) gets the commands in force again: a command published before DDS
        matched the two is lost (volatile)."""
        if info.current_count_change > 0:
            self._out.setpoints(self.supervisor.commands_in_force())

    # ----- requests -----------------------------------------------------------------------
    def _begin(
        self, operation: Operation, **kwargs: float
    ) -> tuple[int, str, Signal[Outcome] | None]:
        begun = self.supervisor.begin(operation, self._t(), **kwargs)
        future: Signal[Outcome] | None = None
        if begun.ok:
            future = Signal()
            self._waiters[begun.run_id] = future
        self._apply()
        return begun.code, begun.message, future

    async def _srv_charge(
        self, request: Charge.Request, response: Charge.Response
    ) -> Charge.Response:
        if self._refused(names.CYCLE_SERVICES["charge"], request, response):
            response.charge_level = self.supervisor.ctl.charge_level
            response.spring_energy = self.supervisor.spring_energy_j()
            return response
        charge = self.supervisor.charge_run(
            request.charge_level, self._t(), request.override_energy
        )
        self._apply()
        result = await self._steps.run(charge)
        response.error_code, response.error_msg = result.error_code, result.error_msg
        response.charge_level = self.supervisor.ctl.charge_level
        response.spring_energy = self.supervisor.spring_energy_j()
        return response

    async def _srv_release(
        self, request: Release.Request, response: Release.Response
    ) -> Release.Response:
        if self._refused(names.CYCLE_SERVICES["release"], request, response):
            return response
        before = self.supervisor.last_prediction
        response.error_code, response.error_msg = await self._steps.operate(Operation.RELEASE)
        p = self.supervisor.last_prediction
        if p is not None and p is not before:  # this release's own prediction only
            response.prediction = prediction_report(p)
        return response

    def _srv_abort(self, request: Abort.Request, response: Abort.Response) -> Abort.Response:
        if self._refused(names.CYCLE_SERVICES["abort"], request, response):
            return response
        return self._answered(response, self.supervisor.abort(request.reason, self._t()))

    def _srv_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        if self._refused(names.CYCLE_SERVICES["reset"], request, response):
            return response
        return self._answered(response, self.supervisor.reset(self._t()))

    def _answered(self, response: Any, answer: Any) -> Any:
        """A request the supervisor answered at once: its code, words and the phase now."""
        self._apply()
        response.error_code, response.error_msg = answer.code, answer.message
        response.phase = int(self.supervisor.ctl.phase)
        return response

    async def _srv_discharge(
        self, request: Discharge.Request, response: Discharge.Response
    ) -> Discharge.Response:
        if self._refused(names.CYCLE_SERVICES["discharge"], request, response):
            response.spring_energy = self.supervisor.spring_energy_j()
            return response
        response.error_code, response.error_msg = await self._steps.operate(Operation.DISCHARGE)
        response.spring_energy = self.supervisor.spring_energy_j()
        return response

    async def _srv_self_right(
        self, request: SelfRight.Request, response: SelfRight.Response
    ) -> SelfRight.Response:
        if self._refused(names.CYCLE_SERVICES["self_right"], request, response):
            response.upright = self.supervisor.upright(self._t())
            return response
        response.error_code, response.error_msg = await self._steps.operate(Operation.SELF_RIGHT)
        response.upright = self.supervisor.upright(self._t())
        return response

    async def _srv_steer(self, request: Steer.Request, response: Steer.Response) -> Steer.Response:
        if self._refused(names.CYCLE_SERVICES["steer"], request, response):
            response.heading = self.supervisor.ctl.heading_rad
            return response
        heading = self.supervisor.check_steer(request.heading, self._t())
        self._apply()
        if not isinstance(heading, float):
            response.error_code, response.error_msg = heading.code, heading.message
        else:
            response.error_code, response.error_msg = await self._steps.operate(
                Operation.STEER, heading_rad=heading
            )
        response.heading = self.supervisor.ctl.heading_rad
        return response

    def destroy_node(self) -> None:
        self._predictor.stop()
        self._auth.close()
        self._events.close()  # the last event lines are on disk first
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run(CycleNode, args)
