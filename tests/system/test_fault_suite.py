"""The supervisor against a hostile world, over DDS between processes: a cycle killed with the
spring held, floods of malformed messages on every input. No release, no crash, records intact."""

from __future__ import annotations

import math
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import pytest
from _auth import sign, signed
from _procs import child
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hopper_bringup.launcher import executable_path, ros_args
from hopper_bringup.profile import load_profile
from hopper_core import names
from hopper_core.eventlog import read_events
from hopper_msgs.action import Hop
from hopper_msgs.msg import (
    BoardState,
    HopperState,
    ServoState,
    ServoStates,
    TakeoffReport,
    TeleopCommand,
)
from hopper_msgs.srv import Charge
from hopper_ros import qos

WAIT_S = 90.0  # bound for conditions on a loaded machine (never a timing assertion)
#: Where the cycle's services live (the operator issue moves them under one prefix).
SERVICES = "hopper/"


def node_cmd(name: str, overrides: dict[str, str]) -> list[str]:
    profile = load_profile("sim")
    spec = next(n for n in profile.nodes if n.name == name)
    return [str(executable_path(spec)), *ros_args(profile, spec, "", overrides)]


class World:
    """The sim stack as separate processes, and a probe node in the test."""

    def __init__(self, ctx: Context, executor: SingleThreadedExecutor, tmp: Path) -> None:
        self.tmp = tmp
        self.state_file = tmp / "cycle_state.json"
        self.events = tmp / "events.jsonl"
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: list[IO[bytes]] = []
        self.node = Node("fault_probe", context=ctx)
        self.executor = executor
        self.states: list[HopperState] = []
        self.boards: list[BoardState] = []
        self.takeoffs: list[TakeoffReport] = []
        self.odoms: list[Odometry] = []
        self.node.create_subscription(HopperState, names.HOPPER_STATE, self.states.append, 100)
        self.node.create_subscription(BoardState, names.BOARD_STATE, self.boards.append, 100)
        self.node.create_subscription(
            TakeoffReport, names.TAKEOFF, self.takeoffs.append, qos.of(names.TAKEOFF)
        )
        self.node.create_subscription(Odometry, names.ODOM, self.odoms.append, qos.of(names.ODOM))
        executor.add_node(self.node)

    def start(self, name: str) -> None:
        log = (self.tmp / f"{name}-{len(self.logs)}.log").open("wb")
        self.logs.append(log)
        overrides = {
            "sim_node.time_scale": "2.0",
            "cycle.state_file": str(self.state_file),
            "cycle.event_log": str(self.events),
        }
        self.procs[name] = child(node_cmd(name, overrides), stdout=log, stderr=subprocess.STDOUT)

    def until(self, cond: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            if cond():
                return True
        return False

    def phase(self) -> int:
        return self.states[-1].phase if self.states else -1

    def charge_to_locked(self, level: float) -> None:
        client = self.node.create_client(Charge, f"{SERVICES}charge")
        assert self.until(client.service_is_ready)
        future = client.call_async(sign(Charge.Request(charge_level=level), client.srv_name))
        assert self.until(future.done), "charge never answered"
        assert future.result().error_code == 0, future.result().error_msg
        assert self.phase() == HopperState.PHASE_LOCKED

    def hop(self, level: float) -> Hop.Result:
        client = ActionClient(self.node, Hop, names.HOP_ACTION)
        assert self.until(client.server_is_ready)
        sent = client.send_goal_async(
            sign(Hop.Goal(heading=0.0, charge_level=level), names.HOP_ACTION)
        )
        assert self.until(sent.done) and sent.result().accepted
        result = sent.result().get_result_async()
        assert self.until(result.done), "no hop result"
        res: Hop.Result = result.result().result
        assert res.error_code == 0, res.error_msg
        return res

    def stop(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for log in self.logs:
            log.close()


@pytest.fixture
def world(
    ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> Iterator[World]:
    w = World(ros_context, executor, tmp_path)
    try:
        for name in ("sim_node", "power_monitor", "cycle"):
            w.start(name)
        assert w.until(lambda: w.phase() == HopperState.PHASE_IDLE), "the stack never got ready"
        yield w
    finally:
        w.stop()


def pawl_held(w: World) -> bool:
    return bool(w.boards) and bool(w.boards[-1].digital_inputs & BoardState.DI_PAWL_ENGAGED)


@pytest.mark.timeout(600)
def test_cycle_killed_while_locked_comes_back_locked_and_never_releases(world: World) -> None:
    w = world
    hop = w.hop(0.5)  # somewhere to come back to: the dead-reckoned position is durable too
    assert hop.x > 0.1 and math.isfinite(hop.y)
    w.charge_to_locked(0.6)
    held = w.states[-1]
    assert held.charge_level == pytest.approx(0.6, abs=0.03) and math.isfinite(held.spring_energy)
    jumped = len(w.takeoffs)
    w.procs["cycle"].send_signal(signal.SIGKILL)  # a power cut of the companion computer's cycle
    w.procs["cycle"].wait()
    n = len(w.boards)
    assert w.until(lambda: len(w.boards) > n + 20)  # a second of the world without its cycle
    assert pawl_held(w), "the spring was released while the cycle was dead"
    # Every complete line of the event log survived the kill.
    events = read_events(w.events)
    assert any(e["kind"] == "phase" and e["new"] == "LOCKED" for e in events)
    w.start("cycle")
    k = len(w.states)
    assert w.until(lambda: len(w.states) > k and w.states[-1].phase == HopperState.PHASE_LOCKED), [
        s.fault_text for s in w.states[-3:]
    ]
    back = w.states[-1]
    # The durable state came back, checked against the pawl switch: the charge is known.
    assert back.charge_level == pytest.approx(held.charge_level, abs=0.02)
    assert math.isfinite(back.spring_energy)
    assert back.spring_energy == pytest.approx(held.spring_energy, rel=0.05)
    assert back.hop_count == held.hop_count == 1
    # ... and where it is: the new cycle's odometry resumes at the hop's landing.
    m = len(w.odoms)
    assert w.until(lambda: len(w.odoms) > m)
    pose = w.odoms[-1].pose.pose.position
    assert (pose.x, pose.y) == pytest.approx((hop.x, hop.y), abs=1e-3)
    assert w.odoms[-1].pose.covariance[0] > 0.0  # the uncertainty of the distance travelled
    n = len(w.boards)
    assert w.until(lambda: len(w.boards) > n + 20)
    assert pawl_held(w) and not any(
        t.source == TakeoffReport.SOURCE_SIMULATED for t in w.takeoffs[jumped:]
    ), "released on its own after the restart"


def garbage_servos() -> list[ServoStates]:
    out = []
    for value in (1e308, -1e308):
        msg = ServoStates()
        msg.servos = [
            ServoState(id=i, name="x", online=True, position=value, velocity=value, load=value)
            for i in (1, 2, 3, 4)
        ]
        out.append(msg)
    out.append(ServoStates())  # empty
    unknown = ServoStates()
    unknown.servos = [ServoState(id=77, name="ghost", online=True)]
    out.append(unknown)
    twice = ServoStates()
    twice.servos = [ServoState(id=1, name="a", online=True), ServoState(id=1, name="b")]
    out.append(twice)
    return out


def garbage_boards() -> list[BoardState]:
    lengths = BoardState()
    lengths.adc_names = ["battery_current", "battery_voltage"]
    lengths.adc_values = [1e9]
    huge = BoardState(link_up=True)
    huge.adc_names = ["battery_current"]
    huge.adc_raw = [0]
    huge.adc_values = [1e9]
    huge.adc_units = ["A"]
    return [lengths, huge, BoardState(link_up=False)]


def garbage_teleop(node: Node) -> list[TeleopCommand]:
    far = TeleopCommand(sequence=2**32 - 1, action=TeleopCommand.ACTION_CHARGE, deadman=True)
    far.header.stamp.sec = 2_130_000_000  # 2037
    far.charge_level = 1.0
    old = TeleopCommand(sequence=5, action=TeleopCommand.ACTION_RELEASE, deadman=True)
    old.header.stamp.sec = max(0, node.get_clock().now().seconds_nanoseconds()[0] - 3600)
    nan = TeleopCommand(sequence=6, action=TeleopCommand.ACTION_STEER, deadman=True)
    nan.heading = math.nan
    nan.header.stamp = node.get_clock().now().to_msg()
    return [far, old, nan]


@pytest.mark.timeout(600)
def test_floods_of_malformed_messages_neither_crash_nor_release(world: World) -> None:
    w = world
    w.charge_to_locked(0.6)
    held = w.states[-1]
    # Signed (a key the robot accepts): the plausibility checks behind the authorisation are
    # what this floods; unsigned garbage is dropped before them (test_hostile_participant.py).
    pubs: dict[str, Any] = {
        "servo": signed(
            w.node.create_publisher(ServoStates, names.SERVO_STATES, qos.of(names.SERVO_STATES)),
            names.SERVO_STATES,
        ),
        "board": signed(
            w.node.create_publisher(BoardState, names.BOARD_STATE, qos.of(names.BOARD_STATE)),
            names.BOARD_STATE,
        ),
        "teleop": signed(
            w.node.create_publisher(TeleopCommand, names.TELEOP, qos.of(names.TELEOP)),
            names.TELEOP,
            key="operator",
        ),
    }
    servos, boards, teleops = garbage_servos(), garbage_boards(), garbage_teleop(w.node)
    for i in range(600):  # a flood: every input, every kind of garbage, interleaved
        pubs["servo"].publish(servos[i % len(servos)])
        pubs["board"].publish(boards[i % len(boards)])
        if i % 10 == 0:
            pubs["teleop"].publish(teleops[(i // 10) % len(teleops)])
        w.executor.spin_once(timeout_sec=0.0)
    n = len(w.states)
    assert w.until(lambda: len(w.states) > n + 20)
    assert w.procs["cycle"].poll() is None, "the cycle died"
    assert pawl_held(w) and not any(
        t.source == TakeoffReport.SOURCE_SIMULATED for t in w.takeoffs
    ), "garbage released the spring"
    last = w.states[-1]
    # Either the garbage was dropped and the robot is still LOCKED at its charge, or a
    # persistent burst latched a fault with a reason: never a charge estimate it made up.
    if last.phase == HopperState.PHASE_LOCKED:
        assert last.charge_level == pytest.approx(held.charge_level, abs=0.03)
    else:
        assert last.phase == HopperState.PHASE_FAULT and last.fault_text
