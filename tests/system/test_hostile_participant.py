"""A hostile participant on the stack's domain, over real DDS (issue 23 item 4).

The stack (profile sim, no mission) runs in its own processes with a key table of this test's
(its development keys plus a revoked operator key). This process is the stranger: without a key,
with a key the robot does not know, with the operator's key id but another secret, with the
revoked key, replaying signed messages it captured (the cycle's servo/commands, the sim's
servo/states, a request it saw accepted), and with a stamp an hour off. It tries every path of
the sim profile (the hop goal, every hopper/* service, a node's set_live_parameters,
teleop/command, servo/commands, servo/states, board/state, power/budget) while the robot is
IDLE and again while it is LOCKED at a charge. Nothing moves (phase, charge, hop count, the
simulated servos), every request is refused with UNAUTHORIZED and the check in its words, every
stream message is counted; then the authorised ``hopper`` command hops.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import secrets
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from _domains import claim, release
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hopper_core import names
from hopper_core.auth import CounterReserve, KeyStore, Role, Signer, load_key, new_key
from hopper_core.auth.keys import save_keys
from hopper_core.auth.receiver import AUTH_DIR_ENV, provision_dev
from hopper_msgs.action import Hop
from hopper_msgs.msg import (
    BoardState,
    EnergyBudget,
    ErrorCode,
    HopperState,
    ServoCommand,
    ServoCommands,
    ServoStates,
    TeleopCommand,
)
from hopper_msgs.srv import (
    Abort,
    Charge,
    ClearServoErrors,
    Discharge,
    Hibernate,
    Release,
    Reset,
    SelfRight,
    SetBoardOutputs,
    SetLiveParameters,
    SetServoTorque,
    Steer,
)
from hopper_ros import qos
from hopper_ros.auth import live_parameters_interface, sign_into

pytestmark = pytest.mark.xdist_group("hostile")

HOPPER = [sys.executable, "-m", "hopper_tools.cli", "--json", "--timeout", "60"]
SERVICES: dict[str, Any] = {
    "charge": Charge,
    "release": Release,
    "abort": Abort,
    "discharge": Discharge,
    "self_right": SelfRight,
    "steer": Steer,
    "reset": Reset,
}
#: The drivers' services (profile sim-wire: the real servo driver and board link behind ptys),
#: each with a request that would move or cut something if it were obeyed.
DRIVER_SERVICES: dict[str, tuple[Any, Callable[[], Any]]] = {
    names.SERVO_SET_TORQUE: (SetServoTorque, lambda: SetServoTorque.Request(ids=[], enable=False)),
    names.SERVO_CLEAR_ERRORS: (ClearServoErrors, lambda: ClearServoErrors.Request(ids=[])),
    names.BOARD_SET_OUTPUTS: (
        SetBoardOutputs,
        lambda: SetBoardOutputs.Request(
            mask=BoardState.DO_POWER_CUT, values=BoardState.DO_POWER_CUT
        ),
    ),
    names.BOARD_HIBERNATE: (Hibernate, lambda: Hibernate.Request(shutdown_s=1.0)),
}
#: The node that stands in for the hardware, by profile: it counts the refused streams.
HARDWARE = {"sim": ("sim_node",), "sim-wire": ("servo_driver", "board_link")}


def spin_until(ex: SingleThreadedExecutor, done: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if done():
            return True
        ex.spin_once(timeout_sec=0.02)
    return done()


class Stranger:
    """The hostile participant: its own rclpy context on the stack's domain."""

    def __init__(self, context: Context, keys: Path, drivers: bool = False) -> None:
        self.node = Node("stranger", context=context)
        self.ex = SingleThreadedExecutor(context=context)
        self.ex.add_node(self.node)
        n = self.node
        self.states: list[HopperState] = []
        self.servo_states: list[ServoStates] = []
        self.servo_commands: list[ServoCommands] = []
        self.diags: dict[str, dict[str, str]] = {}
        n.create_subscription(HopperState, names.HOPPER_STATE, self.states.append, 50)
        n.create_subscription(
            ServoStates, names.SERVO_STATES, self.servo_states.append, qos.of(names.SERVO_STATES)
        )
        n.create_subscription(
            ServoCommands,
            names.SERVO_COMMANDS,
            self.servo_commands.append,
            qos.of(names.SERVO_COMMANDS),
        )
        n.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.of(names.DIAGNOSTICS)
        )
        self.pubs = {
            names.TELEOP: n.create_publisher(TeleopCommand, names.TELEOP, qos.of(names.TELEOP)),
            names.SERVO_COMMANDS: n.create_publisher(
                ServoCommands, names.SERVO_COMMANDS, qos.of(names.SERVO_COMMANDS)
            ),
            names.SERVO_STATES: n.create_publisher(
                ServoStates, names.SERVO_STATES, qos.of(names.SERVO_STATES)
            ),
            names.BOARD_STATE: n.create_publisher(
                BoardState, names.BOARD_STATE, qos.of(names.BOARD_STATE)
            ),
            names.BUDGET: n.create_publisher(EnergyBudget, names.BUDGET, qos.of(names.BUDGET)),
        }
        self.clients = {
            name: n.create_client(srv, names.CYCLE_SERVICES[name]) for name, srv in SERVICES.items()
        }
        self.live = n.create_client(SetLiveParameters, f"cycle/{names.SET_LIVE_PARAMETERS}")
        self.drivers = {
            name: n.create_client(srv, name)
            for name, (srv, _request) in (DRIVER_SERVICES.items() if drivers else ())
        }
        self.hop = ActionClient(n, Hop, names.HOP_ACTION)
        operator = load_key(keys / "operator.yaml")
        node_key = load_key(keys / "cycle.yaml")  # what a stream's receiver accepts
        today = dt.datetime.now(tz=dt.UTC).date()
        unknown = new_key("mallory", "a stranger", Role.OPERATOR, today, secrets.token_bytes)
        revoked = load_key(keys / "revoked.yaml")
        now = time.time

        def signer(key: Any, clock: Callable[[], float] = now) -> Signer:
            return Signer(key, CounterReserve(None), "/", clock)

        def forged(key: Any) -> Signer:  # the id, not the secret
            return signer(replace(key, secret=secrets.token_bytes(32)))

        def stale(key: Any) -> Signer:  # the right key, an hour out of step: an old capture
            return signer(key, lambda: now() - 3600.0)

        #: attack -> (signer of what an operator sends, signer of what a node sends; None: no
        #: authenticator at all) and the check it must fail.
        self.attacks: dict[str, tuple[Signer | None, Signer | None, str]] = {
            "no key": (None, None, "malformed"),
            "unknown key": (signer(unknown), signer(unknown), "unknown key"),
            "wrong secret": (forged(operator), forged(node_key), "bad mac"),
            "revoked key": (signer(revoked), signer(revoked), "revoked key"),
            "stale stamp": (stale(operator), stale(node_key), "stamp"),
        }

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.diags[s.name] = {kv.key: kv.value for kv in s.values}

    def spin(self, done: Callable[[], bool], timeout_s: float) -> bool:
        return spin_until(self.ex, done, timeout_s)

    def wait(self, seconds: float) -> None:
        self.spin(lambda: False, seconds)

    def call(self, client: Any, request: Any) -> Any:
        assert self.spin(client.service_is_ready, 30.0), client.srv_name
        future = client.call_async(request)
        assert self.spin(future.done, 30.0), f"{client.srv_name} never answered"
        return future.result()

    @staticmethod
    def signed(signer: Signer | None, interface: str, msg: Any) -> Any:
        return msg if signer is None else sign_into(signer, interface, msg)

    def refusals(self, node: str) -> dict[str, int]:
        """The node's ``auth refused <check>`` counts from its diagnostics."""
        for name, values in self.diags.items():
            if name.startswith(f"{node}:") and "auth required" in values:
                return {
                    k.removeprefix("auth refused "): int(v)
                    for k, v in values.items()
                    if k.startswith("auth refused ")
                }
        return {}

    # ----- the attacks ----------------------------------------------------------------------
    def requests(self) -> list[str]:
        """Every request and the goal, under every attack: what was not refused as it must be."""
        wrong: list[str] = []
        for attack, (signer, _node, check) in self.attacks.items():
            for name, srv in SERVICES.items():
                request = srv.Request()
                if name == "charge":
                    request.charge_level = 1.0
                if name == "abort":
                    request.reason = "stranger"
                request = self.signed(signer, names.CYCLE_SERVICES[name], request)
                answer = self.call(self.clients[name], request)
                if answer.error_code != ErrorCode.UNAUTHORIZED or check not in answer.error_msg:
                    wrong.append(f"{attack} {name}: {answer.error_code} {answer.error_msg}")
            value = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
            live = SetLiveParameters.Request(
                parameters=[ParameterMsg(name="use_sim_time", value=value)]
            )
            answer = self.call(
                self.live, self.signed(signer, live_parameters_interface("cycle"), live)
            )
            if answer.error_code != ErrorCode.UNAUTHORIZED or check not in answer.error_msg:
                wrong.append(f"{attack} set_live_parameters: {answer.error_msg}")
            for name, (_srv, request) in DRIVER_SERVICES.items():
                if name not in self.drivers:
                    continue
                answer = self.call(self.drivers[name], self.signed(signer, name, request()))
                if answer.error_code != ErrorCode.UNAUTHORIZED or check not in answer.error_msg:
                    wrong.append(f"{attack} {name}: {answer.error_code} {answer.error_msg}")
            goal = self.signed(signer, names.HOP_ACTION, Hop.Goal(heading=0.0, charge_level=1.0))
            result = self.goal(goal)
            if result.error_code != ErrorCode.UNAUTHORIZED or check not in result.error_msg:
                wrong.append(f"{attack} hop: {result.error_code} {result.error_msg}")
        return wrong

    def goal(self, goal: Any) -> Any:
        assert self.spin(self.hop.server_is_ready, 30.0)
        sent = self.hop.send_goal_async(goal)
        assert self.spin(sent.done, 30.0)
        result = sent.result().get_result_async()
        assert self.spin(result.done, 30.0)
        return result.result().result

    def streams(self, rounds: int = 15) -> None:
        """Every stream under every attack, ``rounds`` times, plus captured messages replayed."""
        for i in range(rounds):
            for operator, node, _check in self.attacks.values():
                teleop = TeleopCommand(
                    sequence=10_000 + i,
                    action=TeleopCommand.ACTION_RELEASE,
                    charge_level=1.0,
                    deadman=True,
                )
                teleop.header.stamp = self.node.get_clock().now().to_msg()
                trip = ServoCommand(id=2, mode=ServoCommand.MODE_JOINT, goal=0.8)
                trip.torque_enable = True
                screw = ServoCommand(id=1, mode=ServoCommand.MODE_WHEEL, goal=5.0)
                screw.torque_enable = True
                for interface, signer, msg in (
                    (names.TELEOP, operator, teleop),
                    (names.SERVO_COMMANDS, node, ServoCommands(commands=[trip, screw])),
                    (names.SERVO_STATES, node, ServoStates()),
                    (names.BOARD_STATE, node, BoardState(link_up=False)),
                    (names.BUDGET, node, EnergyBudget(hop_allowed=False, reason="stranger")),
                ):
                    self.pubs[interface].publish(self.signed(signer, interface, msg))
            # captured from the wire, sent again: refused as replays
            if self.servo_commands:
                self.pubs[names.SERVO_COMMANDS].publish(self.servo_commands[-1])
            if self.servo_states:
                self.pubs[names.SERVO_STATES].publish(self.servo_states[0])
            self.wait(0.05)

    def replayed_request(self, operator: Signer) -> str:
        """A reset the operator signed, accepted once (harmless: IDLE or LOCKED answer it),
        then sent again by the stranger who saw it: its answer."""
        request = sign_into(operator, names.CYCLE_SERVICES["reset"], Reset.Request())
        first = self.call(self.clients["reset"], request)
        assert first.error_code != ErrorCode.UNAUTHORIZED, first.error_msg
        again = self.call(self.clients["reset"], request)
        return str(again.error_msg) if again.error_code == ErrorCode.UNAUTHORIZED else ""

    # ----- what the robot does --------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        self.wait(1.0)  # what queued while this process did not spin (a hopper call) taken first
        self.states.clear()
        self.servo_states.clear()
        assert self.spin(lambda: len(self.states) > 3 and len(self.servo_states) > 3, 30.0)
        s, servos = self.states[-1], self.servo_states[-1].servos
        return {
            "phase": s.phase,
            "charge": round(s.charge_level, 3),
            "hops": s.hop_count,
            "fault": s.fault_code,
            "pawl_engaged": s.pawl_engaged,
            "pawl": round(next(x.position for x in servos if x.id == 2), 3),
            "screw_moving": any(x.id == 1 and abs(x.velocity) > 1e-6 for x in servos),
        }


def hopper(env: dict[str, str], *args: str) -> tuple[int, dict[str, Any]]:
    out = subprocess.run(
        [*HOPPER, *args], capture_output=True, text=True, timeout=400, check=False, env=env
    )
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    assert lines, f"rc {out.returncode}\n{out.stdout}\n{out.stderr[-3000:]}"
    return out.returncode, json.loads(lines[-1])


@pytest.fixture(params=["sim", "sim-wire"])
def stack(
    request: pytest.FixtureRequest, tmp_path: Path
) -> Iterator[tuple[dict[str, str], Path, Path, str]]:
    """The stack without a mission on ``sim`` (the simulator stands in for the drivers) or on
    ``sim-wire`` (the real servo driver and board link, the world behind ptys)."""
    profile = str(request.param)
    keys = tmp_path / "keys"
    provision_dev(keys, time.time(), secrets.token_bytes)
    table = KeyStore.load(keys / "table.yaml")
    today = dt.datetime.now(tz=dt.UTC).date()
    old = new_key("old-operator", "a lost laptop", Role.OPERATOR, today, secrets.token_bytes)
    table.add(old)
    table.revoke(old.key_id)
    table.save(keys / "table.yaml")
    save_keys(keys / "revoked.yaml", [old])  # the stranger has the lost laptop's file
    domain = claim(int(os.environ["HOPPER_TEST_DOMAIN_ID"]) + 71)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), AUTH_DIR_ENV: str(keys)}
    env.pop("HOPPER_KEY", None)
    log_path = tmp_path / "stack.log"
    log = log_path.open("w")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hopper_bringup.launcher",
            "--profile",
            profile,
            "--no-mission",
            *(["-p", "sim_node.time_scale:=4"] if profile == "sim" else []),
            "-p",
            f"recorder.output_dir:={tmp_path / 'bag'}",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        yield env, keys, log_path, profile
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
        release(domain)


@pytest.mark.timeout(900)
def test_a_stranger_moves_nothing_and_the_operator_hops(
    stack: tuple[dict[str, str], Path, Path, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    env, keys, log_path, profile = stack
    monkeypatch.setenv("ROS_DOMAIN_ID", env["ROS_DOMAIN_ID"])
    import rclpy

    context = Context()
    rclpy.init(context=context)
    stranger = Stranger(context, keys, drivers=profile == "sim-wire")
    operator = Signer(
        load_key(keys / "operator.yaml"),
        CounterReserve(keys / "operator.yaml.next.json", block=1),
        "/",
        time.time,
    )
    try:
        for _ in range(8):
            rc, status = hopper(env, "--timeout", "20", "status")
            if rc == 0 and status["phase"] == "idle":
                break
        assert status["phase"] == "idle", (status, log_path.read_text()[-3000:])
        assert stranger.spin(lambda: bool(stranger.servo_commands), 30.0), "no servo/commands"

        for where in ("idle", "locked"):
            if where == "locked":
                rc, res = hopper(env, "charge", "0.5")
                assert rc == 0 and abs(res["charge_level"] - 0.5) < 0.03, res
            before = stranger.snapshot()
            assert before["phase"] == (
                HopperState.PHASE_IDLE if where == "idle" else HopperState.PHASE_LOCKED
            ), before
            wrong = stranger.requests()
            assert not wrong, "\n".join(wrong)
            stranger.streams()
            replay = stranger.replayed_request(operator)
            assert "replay" in replay, replay
            stranger.wait(1.0)
            after = stranger.snapshot()
            assert after == before, (where, before, after)

        # every refusal counted where it arrived (diagnostics, 1 Hz). The cycle's servo/commands
        # a stranger captured are seconds old when sent again (the cycle sends on a change): the
        # sim refuses them on their stamp before their counter is looked at.
        hardware = HARDWARE[profile]

        def counted() -> bool:
            cycle = stranger.refusals("cycle")
            checks = ("malformed", "unknown key", "bad mac", "revoked key", "stamp")
            return all(cycle.get(c, 0) > 0 for c in (*checks, "replay")) and all(
                stranger.refusals(n).get(c, 0) > 0 for n in hardware for c in checks
            )

        assert stranger.spin(counted, 10.0), (
            json.dumps(stranger.refusals("cycle")),
            *(json.dumps(stranger.refusals(n)) for n in hardware),
        )
        # the authorised operator notices nothing but the key: the hop from the held charge
        rc, res = hopper(env, "hop", "--heading", "0", "--charge", "0.5")
        assert rc == 0 and res["hop_number"] == 1, res
        assert math.isfinite(res["com_range_m"]) and res["com_range_m"] > 0.1, res
    finally:
        stranger.node.destroy_node()
        stranger.ex.shutdown()
        context.try_shutdown()
