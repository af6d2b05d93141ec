"""The fault suite's robot: the onboard nodes under the launcher, supervised with respawn, flying
the simulated robot over its wire face (hopper-sim-wire on pseudo-terminals), and a probe.

The simulator runs beside the launcher (not as a profile process) so a test can kill it and
start it again behind the same pty links, as a replugged bus adapter and board would be.
Nothing here asserts on wall-clock time: waits are conditions with generous bounds; the
figures (recovery time, data lost) are measured and reported, not asserted.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml
from _auth import sign
from _procs import alive, child, children_of
from _ros_helpers import fast_servo_table
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from hopper_bringup.profile import load_profile
from hopper_core import names
from hopper_core.cycle import requests
from hopper_core.cycle.persist import load as load_record
from hopper_core.eventlog import scan_log
from hopper_core.robot import ServoRole, load_servo_table
from hopper_msgs.action import Hop
from hopper_msgs.msg import BoardState, EnergyBudget, ErrorCode, HopperState, ServoStates
from hopper_msgs.srv import Charge, Discharge, Reset, SelfRight, Steer

#: Bound of every wait for a condition on a loaded machine (never a timing assertion).
WAIT_S = 120.0
#: The onboard nodes of the wire face, each killed by the suite.
ONBOARD = ("servo_driver", "board_link", "monitor", "power_monitor", "cycle", "recorder")
SIMULATOR = "simulator"
#: Nut end stop to end stop, s: a coarser screw lead keeps each charge short (tests only).
STROKE_S = 4.0
#: First respawn wait in the suite (the robot's profile waits longer; the backoff and limit
#: are tested in test_supervision.py): a faster respawn only shortens the suite.
RESPAWN_DELAY_S = 0.05
#: Answers of a request that a late world ended in FAULT (see Stack.starved).
LATE = (ErrorCode.HARDWARE_FAULT, ErrorCode.TIMEOUT)
#: How long starved() waits for a hopper/state newer than its question, s (the cycle publishes
#: at several Hz; a loaded machine delays it by seconds, never by this much).
STATE_WAIT_S = 15.0
#: The cycle's settle time after touchdown in the suite, s (see start_launcher).
SETTLE_S = 2.0
#: A released charge within this of the one the cycle believed it held is that charge (it
#: integrates the screw's reported speed between its end stops; a kill must not add to it).
CHARGE_MATCH = 0.05
#: A steer to the end of the servo's reach asks for this much less (rad of servo): a reading a
#: tick off the one the cycle holds must not put the heading out of reach.
STEER_MARGIN_RAD = 0.02
P = HopperState
NAMES = {getattr(P, n): n.removeprefix("PHASE_") for n in dir(P) if n.startswith("PHASE_")}
HELD = (P.PHASE_CHARGE, P.PHASE_LOCKED, P.PHASE_RELEASE, P.PHASE_DISCHARGE)
_JUMP = re.compile(r"^jump (\d+): charge ([\d.]+)", re.MULTILINE)


def suite_profile(path: Path) -> Path:
    """The sim-wire profile's onboard nodes and parameters, every node respawned (as the robot's
    profile does), no emulator process (the test runs it) and no mission (the test flies)."""
    wire = load_profile("sim-wire")
    nodes = [
        {
            "name": n.name,
            "package": n.package,
            "executable": n.executable,
            "class": n.class_path,
            "respawn": True,
            "respawn_delay_s": RESPAWN_DELAY_S,
            "respawn_max": 50,
        }
        for n in wire.nodes
        if n.name in ONBOARD
    ]
    assert {n["name"] for n in nodes} == set(ONBOARD)
    doc = {
        "description": "fault suite: the wire face's onboard nodes, respawned",
        "use_sim_time": wire.use_sim_time,
        "parameter_files": [str(f) for f in wire.parameter_files],
        "nodes": nodes,
    }
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


@dataclass
class Kill:
    """One SIGKILL and what followed it."""

    target: str
    phase: str
    at_s: float  # wall time of the kill (time.time(): compared with message stamps)
    back_s: float = math.nan  # wall time of the first message from the new process
    after: str = ""  # the cycle's phase once the target was back
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def recovery_s(self) -> float:
        return self.back_s - self.at_s


def stamp_s(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Stack:
    """The simulator, the launcher and a probe node; see the module docstring."""

    def __init__(self, ctx: Context, executor: SingleThreadedExecutor, tmp: Path) -> None:
        self.tmp = tmp
        self.run_dir = tmp / "run"
        self.run_dir.mkdir()
        self.servo_link = self.run_dir / "servo"
        self.board_link = self.run_dir / "board"
        self.table = fast_servo_table(STROKE_S)
        # Its limits, ratio and name, from the table the cycle and the driver are given.
        self.steering = load_servo_table(self.table).by_role(ServoRole.STEERING)
        self.state_file = tmp / "cycle_state.json"
        self.events = tmp / "events.jsonl"
        self.bags = tmp / "bags"
        self.sim: subprocess.Popen[bytes] | None = None
        self.sim_logs: list[Path] = []
        self.launcher: subprocess.Popen[bytes] | None = None
        self.launcher_log = tmp / "launcher.log"
        self._files: list[IO[bytes]] = []
        self.kills: list[Kill] = []
        self.releases = 0  # releases the test asked for (hop goals that reached RELEASE)
        self.notes: list[str] = []
        self.expected: list[tuple[int, float]] = []  # (jump index, charge the cycle believed)
        self.hop_sent_s: dict[int, float] = {}  # jump index -> when its hop goal was sent
        self.steered_from: tuple[float, float] = (math.nan, math.nan)  # (heading, servo) of a steer
        self.executor = executor
        self.node = Node("fault_probe", context=ctx)
        self.states: list[HopperState] = []
        self.state_count = 0
        self.boards: list[BoardState] = []
        self.servos: list[ServoStates] = []  # the latest 2000
        self.budgets: list[EnergyBudget] = []
        self.monitor_diag: list[DiagnosticArray] = []
        n = self.node
        n.create_subscription(HopperState, names.HOPPER_STATE, self._on_state, 200)
        n.create_subscription(BoardState, names.BOARD_STATE, self._on_board, 200)
        n.create_subscription(ServoStates, names.SERVO_STATES, self._on_servos, 200)
        n.create_subscription(EnergyBudget, names.BUDGET, self.budgets.append, 20)
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, 50)
        self.charge_client = n.create_client(Charge, requests.SERVICES["charge"])
        self.discharge_client = n.create_client(Discharge, requests.SERVICES["discharge"])
        self.reset_client = n.create_client(Reset, requests.SERVICES["reset"])
        self.self_right_client = n.create_client(SelfRight, requests.SERVICES["self_right"])
        self.steer_client = n.create_client(Steer, requests.SERVICES["steer"])
        self.hop_client = ActionClient(n, Hop, requests.ACTION_HOP)
        executor.add_node(n)

    # ----- probe --------------------------------------------------------------------------
    def _on_state(self, msg: HopperState) -> None:
        self.states.append(msg)
        self.state_count += 1
        del self.states[:-2000]

    def _on_servos(self, msg: ServoStates) -> None:
        self.servos.append(msg)
        del self.servos[:-2000]

    def _on_board(self, msg: BoardState) -> None:
        self.boards.append(msg)
        del self.boards[:-1000]

    def _on_diag(self, msg: DiagnosticArray) -> None:
        if any(s.name.startswith("monitor:") for s in msg.status):
            self.monitor_diag.append(msg)
            del self.monitor_diag[:-100]

    def until(self, cond: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            if cond():
                return True
        return cond()

    def spin_for(self, cond: Callable[[], bool], what: str, timeout_s: float = WAIT_S) -> None:
        assert self.until(cond, timeout_s), f"{what}; {self.context()}"

    @property
    def last(self) -> HopperState | None:
        return self.states[-1] if self.states else None

    def phase(self) -> int:
        return self.states[-1].phase if self.states else -1

    def fresh_state(self, since_s: float) -> HopperState | None:
        """The latest hopper/state stamped after ``since_s`` (wall time), if any."""
        s = self.last
        return s if s is not None and stamp_s(s) > since_s else None

    def context(self) -> str:
        s = self.last
        where = "no hopper/state" if s is None else f"{NAMES[s.phase]} {s.fault_text!r}"
        return f"cycle {where}; launcher log tail: {self.launcher_tail()}"

    def launcher_tail(self, n: int = 2500) -> str:
        try:
            return self.launcher_log.read_text(errors="replace")[-n:]
        except OSError:
            return ""

    # ----- processes ----------------------------------------------------------------------
    def start_sim(self) -> None:
        log = self.tmp / f"sim-{len(self.sim_logs)}.log"
        self.sim_logs.append(log)
        f = log.open("wb")
        self._files.append(f)
        self.sim = child(
            [
                "hopper-sim-wire",
                "--servo-link",
                str(self.servo_link),
                "--board-link",
                str(self.board_link),
                "--servo-table",
                self.table,
            ],
            stdout=f,
            stderr=subprocess.STDOUT,
        )
        self.spin_for(lambda: "ready servo=" in log.read_text(errors="replace"), "sim not ready")

    def start_launcher(self) -> None:
        profile = suite_profile(self.tmp / "fault-suite.yaml")
        params = {
            "servo_driver.port": str(self.servo_link),
            "board_link.port": str(self.board_link),
            "cycle.state_file": str(self.state_file),
            "cycle.event_log": str(self.events),
            "recorder.output_dir": str(self.bags),
            **{f"{n}.servo_table": self.table for n in ("servo_driver", "cycle", "monitor")},
            # At rest after touchdown for longer than the robot's 0.5 s: the probe, on a loaded
            # machine, must see LANDING to kill in it.
            "cycle.settle_s": SETTLE_S,
        }
        doc = yaml.safe_load(profile.read_text())
        doc["parameters"] = params
        profile.write_text(yaml.safe_dump(doc), encoding="utf-8")
        f = self.launcher_log.open("wb")
        self._files.append(f)
        self.launcher = child(
            [sys.executable, "-m", "hopper_bringup.launcher", "--profile", str(profile)],
            stdout=f,
            stderr=subprocess.STDOUT,
            cwd=self.tmp,
        )

    def start(self) -> None:
        self.start_sim()
        self.start_launcher()
        self.spin_for(
            lambda: self.phase() not in (-1, P.PHASE_UNKNOWN) and all(self.pid(n) for n in ONBOARD),
            "the stack never got ready",
        )
        self.to_rest(want_locked=False, charge=0.0)  # a world late at start-up faulted it
        self.spin_for(lambda: bool(self.budgets) and self.budgets[-1].hop_allowed, "no budget")

    def pid(self, name: str) -> int | None:
        if name == SIMULATOR:
            return self.sim.pid if self.sim is not None and self.sim.poll() is None else None
        assert self.launcher is not None
        for pid, cmdline in children_of(self.launcher.pid).items():
            if f"__node:={name}" in cmdline:
                return pid
        return None

    def pids(self) -> dict[str, int | None]:
        return {n: self.pid(n) for n in (*ONBOARD, SIMULATOR)}

    def stop(self) -> None:
        pids = [p for p in self.pids().values() if p is not None]
        for proc in (self.launcher, self.sim):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in (self.launcher, self.sim):
            if proc is None:
                continue
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for pid in pids:  # never leave a node behind, whatever the test did
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        for f in self._files:
            f.close()
        self.node.destroy_node()

    # ----- what the world did -------------------------------------------------------------
    def jumps(self) -> list[float]:
        """Charges of the jumps the simulated robot made (every simulator run)."""
        out = []
        for log in self.sim_logs:
            out += [float(m.group(2)) for m in _JUMP.finditer(log.read_text(errors="replace"))]
        return out

    def screw_still(self, since_s: float) -> bool:
        """The latest servo/states (stamped after ``since_s``) show the screw at rest."""
        m = self.servos[-1] if self.servos else None
        if m is None or stamp_s(m) <= since_s:
            return False
        screw = next(s for s in m.servos if s.name == "screw")
        return screw.velocity == 0.0

    def steering_still(self, since_s: float) -> bool:
        """The latest servo/states (stamped after ``since_s``) show the steering servo at rest."""
        m = self.servos[-1] if self.servos else None
        if m is None or stamp_s(m) <= since_s:
            return False
        steering = next(s for s in m.servos if s.name == self.steering.name)
        return bool(steering.online and not steering.moving)

    def heading_error(self, since_s: float, within: float) -> tuple[float, float, float]:
        """Once the steering servo is at rest: the cycle's heading minus the one the servo's
        travel since the last steer began turned the robot to (rad; the robot yaws by the
        servo's ratio per rad of it on its foot). Returns the error in the first state after
        the servo came to rest, the error once it is ``within`` (or at the suite's timeout),
        and the seconds from rest to then.

        The first may still be off and right a moment later, and that is no error: a cycle
        that has not yet heard a respawned driver (DDS matches each reader at its own moment;
        the probe may hear it first) holds the last angle it knew, and takes the turn in when
        it hears the servo again. What it must do is come to the right heading.
        """
        self.spin_for(lambda: self.steering_still(since_s), "the steering servo turns on")
        heading, servo = self.steered_from

        def error() -> float:
            s = self.last
            assert s is not None
            expected = heading + self.steering.ratio * (self.steering_rad() - servo)
            return math.remainder(s.heading - expected, 2 * math.pi)

        rest_at = time.time()
        self.settled(since_s=rest_at)
        first = error()
        self.until(  # at the timeout: the error at that moment
            lambda: self.fresh_state(time.time() - 0.5) is not None and abs(error()) <= within,
            WAIT_S,
        )
        return first, error(), time.time() - rest_at

    def pawl_held(self) -> bool:
        # Only a report with the link up says anything about the pawl: a respawned board_link
        # publishes link_up false (inputs unknown, all bits 0) until its handshake is done.
        up = [m for m in self.boards if m.link_up]
        return bool(up) and bool(up[-1].digital_inputs & BoardState.DI_PAWL_ENGAGED)

    def durable_records_intact(self) -> dict[str, Any]:
        """Every complete event-log line parses; the cycle's state file reads."""
        scan = scan_log(self.events)
        assert scan.bad_lines == 0, f"{scan.bad_lines} event log lines do not parse"
        record = load_record(self.state_file)
        assert record is not None, "no cycle state file"
        return {"events": len(scan.events), "torn_tail": scan.torn_tail, "record": record}

    # ----- driving the cycle ----------------------------------------------------------------
    def call(self, client: Any, request: Any) -> Any:
        self.spin_for(client.service_is_ready, f"{client.srv_name} not served")
        future = client.call_async(sign(request, client.srv_name))
        self.spin_for(future.done, f"{client.srv_name} never answered")
        return future.result()

    def settled(self, since_s: float = -math.inf) -> HopperState:
        """The cycle's state once it is up (fresh since ``since_s``) and not in start-up."""
        self.spin_for(
            lambda: (s := self.fresh_state(since_s)) is not None and s.phase != P.PHASE_UNKNOWN,
            "the cycle is not up",
        )
        state = self.last
        assert state is not None
        return state

    def to_rest(self, want_locked: bool, charge: float) -> HopperState:
        """Bring the cycle to IDLE (or LOCKED at ``charge``) from wherever a kill left it:
        reset a fault (or discharge a charge it does not know), self-right, discharge, or
        charge. A reset refused while the cycle does not yet hear the respawned input again
        (DDS discovery of a new process) is tried again."""
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            s = self.settled()
            code, message = ErrorCode.NONE, ""
            if s.phase == P.PHASE_FAULT:
                r = self.call(self.reset_client, Reset.Request())
                code, message = r.error_code, r.error_msg
                if code == ErrorCode.WRONG_PHASE and self.pawl_held():
                    # Refused only when the pawl holds a charge it does not know: discharge it.
                    assert "discharge" in message, message
                    self.notes.append(f"reset refused: {message}")
                    d = self.call(self.discharge_client, Discharge.Request())
                    code, message = d.error_code, d.error_msg
                elif code == ErrorCode.HARDWARE_FAULT and "still active" in message:
                    self.pause()
                    continue
                elif code == ErrorCode.WRONG_PHASE and "no fault to reset" in message:
                    self.pause()  # the FAULT seen was an old state: the cycle left it already
                    continue
            elif s.phase == P.PHASE_LOCKED and (
                not want_locked or not abs(s.charge_level - charge) <= requests.CHARGE_TOLERANCE
            ):
                if s.charge_level > requests.MIN_PLAN_CHARGE:
                    # A charge the cycle says it knows is thrown, not unloaded: the jump
                    # shows whether it knew (a kill must never leave it believing a wrong one).
                    r = self.hop(s.charge_level)
                    if r.error_code in LATE and self.starved():
                        continue
                    if r.error_code == ErrorCode.INVALID_ARGUMENT and "not released" in r.error_msg:
                        # A charge whose landing the arm could not right (refuse_unrightable):
                        # the cycle knew it well enough to say so; unload it instead.
                        self.notes.append(r.error_msg)
                        r = self.call(self.discharge_client, Discharge.Request())
                else:
                    r = self.call(self.discharge_client, Discharge.Request())
                code, message = r.error_code, r.error_msg
            elif s.phase == P.PHASE_IDLE and not s.upright:  # a kill in the air: landed badly
                r = self.call(self.self_right_client, SelfRight.Request())
                code, message = r.error_code, r.error_msg
            elif s.phase == P.PHASE_IDLE and want_locked:
                c = self.call(self.charge_client, Charge.Request(charge_level=charge))
                code, message = c.error_code, c.error_msg
            elif s.phase in (P.PHASE_IDLE, P.PHASE_LOCKED):
                return s
            else:  # a phase on the way (a hop landing, a charge running): let it end
                self.spin_for(
                    lambda: self.phase() in (P.PHASE_IDLE, P.PHASE_LOCKED, P.PHASE_FAULT),
                    "the cycle never came to rest",
                )
            if code == ErrorCode.BUSY:  # the request before it is ending in this very tick
                self.pause()
                continue
            if code == ErrorCode.ENERGY_LOW:  # the budget is unknown after an outage, for now
                self.notes.append(message)
                self.pause(20)
                continue
            if code == ErrorCode.WRONG_PHASE and "in FAULT" in message:
                # It faulted between the state the probe saw and the request (a servo that
                # missed its answers on a loaded machine): reset next time round, noted.
                self.notes.append(f"refused, faulted meanwhile: {message}")
                continue
            if (code in LATE or code == ErrorCode.WRONG_PHASE) and self.starved():
                # The fault latched on the way is reset next time round (a request sent on a
                # state the probe saw just before a late world faulted the cycle is refused
                # as asked in FAULT: WRONG_PHASE).
                continue
            assert code == ErrorCode.NONE, f"{message}; {self.context()}"
            self.pause()  # the answer is in: let hopper/state show what it did
        raise AssertionError(f"could not bring the cycle to rest: {self.context()}")

    def starved(self) -> bool:
        """Is the cycle in FAULT because its world was late? A real-time simulator on a machine
        whose cores are all busy (tests/system must pass so) starves now and then: its
        emulators answer late, a driver times out, a liftoff comes after its timeout, and the
        cycle faults, as it must. Noted (in the figures), then reset; an internal error is
        never excused. Judged on a hopper/state published after the answer: an answer that
        names the fault can come before the probe's state that shows it (the clean-clone run
        saw "a servo is offline" beside a state still in CHARGE)."""
        now = time.time()
        self.until(lambda: self.fresh_state(now) is not None, STATE_WAIT_S)
        s = self.last
        if s is not None and s.fault_code not in (P.FAULT_NONE, P.FAULT_INTERNAL):
            self.notes.append(f"fault: {s.fault_text}")
            return True
        return False

    def pause(self, states: int = 4) -> None:
        """Until a hopper/state published after now came, and a few more (what the last request
        did shows: on a loaded machine the probe may still be working through older ones)."""
        now = time.time()
        self.until(lambda: self.fresh_state(now) is not None)
        n = self.state_count
        self.until(lambda: self.state_count >= n + states)

    def charge_async(self, charge: float) -> Future:
        self.spin_for(self.charge_client.service_is_ready, "charge not served")
        return self.charge_client.call_async(
            sign(Charge.Request(charge_level=charge), self.charge_client.srv_name)
        )

    def discharge_async(self) -> Future[Any]:
        self.spin_for(self.discharge_client.service_is_ready, "discharge not served")
        return self.discharge_client.call_async(
            sign(Discharge.Request(), self.discharge_client.srv_name)
        )

    def steering_rad(self) -> float:
        """The steering servo's latest reported angle (rad; NaN if none or offline)."""
        for m in reversed(self.servos):
            for s in m.servos:
                if s.name == self.steering.name:
                    return s.position if s.online else math.nan
        return math.nan

    def farthest_heading(self) -> float:
        """The heading (rad, in [-pi, pi]) the steering servo can turn the robot to that lies
        farthest from where it points: its end of travel farther from where it stands (the reach
        of :meth:`CycleController.reachable_headings`, from the suite's servo table)."""
        s = self.last
        assert s is not None
        servo = self.steering_rad()
        assert math.isfinite(servo), "the steering servo's angle is not known"
        lo = self.steering.min_angle + STEER_MARGIN_RAD
        hi = self.steering.max_angle - STEER_MARGIN_RAD
        end = lo if servo - lo > hi - servo else hi
        return math.remainder(s.heading + self.steering.ratio * (end - servo), 2 * math.pi)

    def steer_async(self, heading: float) -> Future[Any]:
        s = self.last
        assert s is not None
        self.steered_from = (s.heading, self.steering_rad())
        self.spin_for(self.steer_client.service_is_ready, "steer not served")
        return self.steer_client.call_async(
            sign(Steer.Request(heading=heading), self.steer_client.srv_name)
        )

    def hop_async(self, charge: float) -> Future:
        """Send a hop goal (heading: where the robot points); expect its jump to throw the
        charge the cycle holds (if it is LOCKED) or ``charge``."""
        s = self.last
        assert s is not None
        believed = s.charge_level if s.phase == P.PHASE_LOCKED else charge
        index = len(self.jumps())
        self.expected = [e for e in self.expected if e[0] != index]  # that one never flew
        self.expected.append((index, believed))
        self.releases += 1
        self.hop_sent_s[index] = time.time()
        self.spin_for(self.hop_client.server_is_ready, "hop not served")
        return self.hop_client.send_goal_async(
            sign(Hop.Goal(heading=s.heading, charge_level=charge), names.HOP_ACTION)
        )

    def hop(self, charge: float) -> Any:
        """A hop goal, awaited: its result."""
        goal = self.hop_async(charge)
        self.spin_for(goal.done, "hop goal not answered")
        handle = goal.result()
        assert handle is not None and handle.accepted
        result = handle.get_result_async()
        self.spin_for(result.done, "hop never finished")
        return result.result().result

    def check_jumps(self) -> None:
        """Every jump so far threw the charge the cycle believed it held when it let go."""
        jumps = self.jumps()
        assert len(jumps) <= self.releases, f"{len(jumps)} jumps, {self.releases} asked for"
        for index, believed in self.expected:
            if index < len(jumps):
                assert abs(jumps[index] - believed) <= CHARGE_MATCH, (
                    f"jump {index + 1} threw {jumps[index]}, the cycle believed {believed:.3f}; "
                    + self.held_since(self.hop_sent_s.get(index, math.inf) - 10.0)
                )

    def held_since(self, since_s: float) -> str:
        """What the cycle and the screw did since ``since_s`` (10 s before the hop was sent; a
        failure's words: did the cycle's charge move, did the screw turn while the pawl held?)."""
        states = [m for m in self.states if stamp_s(m) >= since_s]
        armed = [m.charge_level for m in states if m.phase == P.PHASE_LOCKED]
        phases = []
        for m in states:
            if not phases or phases[-1] != m.phase:
                phases.append(m.phase)
        turning = [
            (round(stamp_s(m) - since_s, 2), round(s.velocity, 2))
            for m in self.servos
            if stamp_s(m) >= since_s
            for s in m.servos
            if s.name == "screw" and s.velocity != 0.0
        ]
        return (
            f"from 10 s before the hop was sent: phases {[NAMES.get(p, p) for p in phases]}, "
            f"LOCKED charge {armed[:1]}..{armed[-1:]}, screw turning (s, rad/s) {turning[:12]}"
        )

    # ----- the kill -----------------------------------------------------------------------
    def kill(self, target: str) -> Kill:
        pid = self.pid(target)
        assert pid is not None, f"{target} is not running"
        s = self.last
        k = Kill(target, NAMES[s.phase] if s else "?", time.time())
        if s is not None and s.phase == P.PHASE_STEERING:
            k.notes["steering_at_kill_rad"] = self.steering_rad()
        os.kill(pid, signal.SIGKILL)
        self.spin_for(lambda: not alive(pid), f"{target} survived SIGKILL")
        if target == SIMULATOR:
            assert self.sim is not None
            self.sim.wait()
        self.kills.append(k)
        return k

    def figures(self) -> str:
        return json.dumps(
            [
                {
                    "target": k.target,
                    "phase": k.phase,
                    "recovery_s": round(k.recovery_s, 2),
                    "after": k.after,
                    **k.notes,
                }
                for k in self.kills
            ]
            + [{"notes": self.notes}],
            default=str,  # a kill interrupted half way still has its bag paths in its notes
        )
