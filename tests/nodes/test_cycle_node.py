"""The cycle node against the simulator, in-process: a whole hop through the action, refusals."""

from __future__ import annotations

import math
from typing import Any

from _auth import sign, signed
from _ros_helpers import fast_servo_table, spin_until
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_control.cycle import CycleNode
from hopper_core import names
from hopper_msgs.action import Hop
from hopper_msgs.msg import (
    BoardState,
    EnergyBudget,
    ErrorCode,
    HopperState,
    ServoState,
    ServoStates,
    TakeoffReport,
)
from hopper_msgs.srv import Charge, Release
from hopper_ros import qos
from hopper_sim.sim_node import SimNode

STROKE_S = 4.0  # s; with time_scale 5 the command latency is a realistic share of the stroke


def rig(
    ctx: Context,
    executor: SingleThreadedExecutor,
    cycle_params: tuple[Parameter, ...] = (),
    time_scale: float = 5.0,
) -> tuple[SimNode, CycleNode, Node]:
    # One servo table for both: the simulator and the cycle derive the same stroke from it.
    table = fast_servo_table(STROKE_S)
    sim = SimNode(
        context=ctx,
        parameter_overrides=[
            Parameter("time_scale", value=time_scale),
            Parameter("servo_table", value=table),
        ],
    )
    cycle = CycleNode(
        context=ctx,
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("servo_table", value=table),
            *cycle_params,
        ],
    )
    probe = Node("probe", context=ctx)
    for n in (sim, cycle, probe):
        executor.add_node(n)
    return sim, cycle, probe


def call(executor: SingleThreadedExecutor, client: Any, request: Any, timeout: float) -> Any:
    assert spin_until(executor, client.service_is_ready, 10.0)
    future = client.call_async(sign(request, client.srv_name))  # signed once it is there
    assert spin_until(executor, future.done, timeout)
    return future.result()


def test_hop_action_runs_the_whole_cycle(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    sim, _cycle, probe = rig(ros_context, executor)
    states: list[HopperState] = []
    reports: list[TakeoffReport] = []
    probe.create_subscription(HopperState, "hopper/state", states.append, 50)
    probe.create_subscription(TakeoffReport, "hopper/takeoff", reports.append, 10)
    client = ActionClient(probe, Hop, "hopper/hop")
    assert spin_until(executor, lambda: client.server_is_ready() and bool(states), 10.0)
    feedback: list[Any] = []
    goal = client.send_goal_async(
        sign(Hop.Goal(heading=0.3, charge_level=1.0), names.HOP_ACTION),
        feedback_callback=lambda f: feedback.append(f.feedback),
    )
    assert spin_until(executor, goal.done, 5.0)
    handle = goal.result()
    assert handle is not None and handle.accepted
    result = handle.get_result_async()
    assert spin_until(executor, result.done, 60.0)
    res = result.result().result
    assert res.error_code == ErrorCode.NONE, res.error_msg
    phases = [f.phase for f in feedback]
    for phase in (
        HopperState.PHASE_RETRACT,
        HopperState.PHASE_CHARGE,
        HopperState.PHASE_LOCKED,
        HopperState.PHASE_FLIGHT,
    ):
        assert phase in phases, phases
    sources = {r.source for r in reports}
    assert sources == {TakeoffReport.SOURCE_PREDICTED, TakeoffReport.SOURCE_SIMULATED}
    predicted = next(r for r in reports if r.source == TakeoffReport.SOURCE_PREDICTED)
    simulated = next(r for r in reports if r.source == TakeoffReport.SOURCE_SIMULATED)
    # The robot's prediction and the simulator's jump come from the same model and charge.
    assert math.isclose(predicted.range, simulated.range, rel_tol=0.02)
    assert len(predicted.t) == len(predicted.normal_force) > 10
    assert len(sim.world.jumps) == 1
    assert {s.topology_name for s in states} >= {"6R-1P-2G", "4R-1P-1G", "4R-1G", "6R-2G"}
    assert states[-1].phase == HopperState.PHASE_IDLE and states[-1].hop_count == 1
    # One prediction child per hop, let go once its result is in (not again for the landing).
    assert _cycle._predictor.started == 1
    assert not _cycle._predictor.alive


def test_release_when_not_armed_and_bad_charge_are_refused(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    _sim, cycle, probe = rig(ros_context, executor)
    states: list[HopperState] = []
    probe.create_subscription(HopperState, "hopper/state", states.append, 50)
    assert spin_until(
        executor, lambda: bool(states) and states[-1].phase == HopperState.PHASE_IDLE, 10.0
    )
    release = call(
        executor, probe.create_client(Release, "hopper/release"), Release.Request(), 10.0
    )
    assert (
        release.error_code == ErrorCode.WRONG_PHASE
        and "release refused in IDLE" in release.error_msg
    )
    charge = call(
        executor,
        probe.create_client(Charge, "hopper/charge"),
        Charge.Request(charge_level=math.nan),
        10.0,
    )
    assert charge.error_code == ErrorCode.INVALID_ARGUMENT and "charge_level" in charge.error_msg
    assert spin_until(executor, lambda: states[-1].phase == HopperState.PHASE_IDLE, 2.0)
    assert cycle.get_name() == "cycle"  # still alive and serving


def test_an_energy_override_charges_what_the_budget_refuses(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """The Charge request's override_energy reaches the cycle: refused ENERGY_LOW with the
    planner's words without it, charged with it."""
    _sim, _cycle, probe = rig(ros_context, executor)
    states: list[HopperState] = []
    probe.create_subscription(HopperState, names.HOPPER_STATE, states.append, 50)
    budget = signed(
        probe.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET)), names.BUDGET
    )
    said = "wait: the pack is below its night floor"
    assert spin_until(
        executor,
        lambda: (
            bool(states)
            and states[-1].phase == HopperState.PHASE_IDLE
            and budget.get_subscription_count() > 0
        ),
        10.0,
    )
    client = probe.create_client(Charge, names.CYCLE_SERVICES["charge"])
    for override, code in ((False, ErrorCode.ENERGY_LOW), (True, ErrorCode.NONE)):
        budget.publish(EnergyBudget(hop_allowed=False, reason=said, time_to_next_hop=600.0))
        assert spin_until(executor, lambda: False, 0.3) is False  # the cycle takes the budget
        request = Charge.Request(charge_level=0.3, override_energy=override)
        answer = call(executor, client, request, 60.0)
        assert answer.error_code == code, answer.error_msg
        if not override:
            assert said in answer.error_msg


def test_at_the_planners_hibernate_the_cycle_puts_the_robot_to_sleep_without_a_fault(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """A power/budget that says HIBERNATE: the cycle asks the simulator's board (board/hibernate,
    as the board link serves it), the board cuts the servos, and the silence that follows is
    no fault; a charge is refused while the robot sleeps."""
    sim, cycle, probe = rig(
        ros_context, executor, (Parameter("hibernate_after_s", value=1.0),), time_scale=20.0
    )
    states: list[HopperState] = []
    probe.create_subscription(HopperState, names.HOPPER_STATE, states.append, 50)
    budget = signed(
        probe.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET)), names.BUDGET
    )
    night = EnergyBudget(
        hop_allowed=False,
        decision=EnergyBudget.DECISION_HIBERNATE,
        reason="hibernate: the pack cannot carry the night awake",
        time_to_next_hop=math.inf,
    )

    def dusk() -> bool:
        budget.publish(night)
        return sim._sim.sleep.cut

    assert spin_until(executor, lambda: bool(states) and budget.get_subscription_count() > 0, 10.0)
    assert spin_until(executor, dusk, 60.0), sim._sim.sleep.state
    assert cycle.supervisor.hibernation.asleep
    # Asleep: the board and the servos are silent; the cycle stays IDLE, not FAULT.
    assert spin_until(executor, lambda: (budget.publish(night), False)[1], 3.0) is False
    assert states[-1].phase == HopperState.PHASE_IDLE, states[-1].fault_text
    charge = call(
        executor,
        probe.create_client(Charge, names.CYCLE_SERVICES["charge"]),
        Charge.Request(charge_level=0.3),
        10.0,
    )
    assert charge.error_code == ErrorCode.ENERGY_LOW and "hibernates" in charge.error_msg


def test_charge_service_returns_when_armed(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    # At the robot's own rate (1x): the stop lands within a tick or two of the level asked
    # for. (Faster than real time a late tick on a loaded machine lets the screw run on.)
    _sim, _cycle, probe = rig(ros_context, executor, time_scale=1.0)
    states: list[HopperState] = []
    probe.create_subscription(HopperState, "hopper/state", states.append, 50)
    assert spin_until(
        executor, lambda: bool(states) and states[-1].phase == HopperState.PHASE_IDLE, 10.0
    )
    response = call(
        executor,
        probe.create_client(Charge, "hopper/charge"),
        Charge.Request(charge_level=0.5),
        30.0,
    )
    assert response.error_code == ErrorCode.NONE, response.error_msg
    assert abs(response.charge_level - 0.5) < 0.02
    assert response.spring_energy > 0.0
    assert spin_until(executor, lambda: states[-1].phase == HopperState.PHASE_LOCKED, 2.0)
    assert states[-1].pawl_engaged and states[-1].topology_name == "4R-1G" and states[-1].dof == 0


def test_silent_drivers_fault_the_cycle(
    ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    """On the robot's clock, board/state and servo/states that stop arriving mean FAULT."""
    cycle = CycleNode(context=ros_context)
    probe = Node("probe", context=ros_context)
    states: list[HopperState] = []
    probe.create_subscription(HopperState, "hopper/state", states.append, 50)
    board_pub = probe.create_publisher(BoardState, "board/state", 10)
    servo_pub = probe.create_publisher(ServoStates, "servo/states", 10)
    alive = {"on": True}

    def publish() -> None:
        if not alive["on"]:
            return
        board = BoardState(
            link_up=True, digital_inputs=BoardState.DI_UPRIGHT | BoardState.DI_FOOT_CONTACT
        )
        board_pub.publish(sign(board, names.BOARD_STATE, key="node"))
        servos = ServoStates(
            servos=[ServoState(id=i, online=True, position=0.0, velocity=0.0) for i in (1, 2, 3, 4)]
        )
        servo_pub.publish(sign(servos, names.SERVO_STATES, key="node"))

    probe.create_timer(0.05, publish)
    for n in (cycle, probe):
        executor.add_node(n)
    assert spin_until(
        executor, lambda: bool(states) and states[-1].phase == HopperState.PHASE_IDLE, 10.0
    )
    alive["on"] = False
    assert spin_until(executor, lambda: states[-1].phase == HopperState.PHASE_FAULT, 3.0)
    assert states[-1].fault_code in (HopperState.FAULT_BOARD_LINK, HopperState.FAULT_SERVO_OFFLINE)
    assert states[-1].fault_text
