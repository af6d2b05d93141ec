"""``hopper``: the operator's command (ros2cli is not on PyPI).

    hopper status [--watch]                 phase, charge, battery, solar, position, heading, fault
    hopper hop [--heading DEG] [--charge X | --range M]
    hopper goto X Y                         hops to a point of the odom frame (m)
    hopper charge X | release | abort | discharge | self-right | steer DEG | reset
    hopper param list NODE | get NODE NAME | set NODE NAME VALUE
    hopper topic list | echo T | hz T | pub T TYPE '{yaml}'      (hopper_tools.topic)
    hopper bag info FILE | plot FILE [--out DIR] | recover IN OUT (hopper_tools.bag)
    hopper energy [--at ISO] [--soc X] [--plot PNG]                (hopper_tools.energy)
    hopper keys new | list | revoke | rotate                       (hopper_tools.keys)
    hopper commission scan | set-id | set-baud | reset | configure | calibrate | board | preflight
                                                                  (hopper_tools.commission)

``--json``, ``--timeout S``, ``--op-timeout S`` and ``--key FILE`` stand before or after the verb
(and its action), with the same meaning for every verb. Every command that moves the robot or
changes a parameter is signed (docs/authorisation.md) with the operator's key: ``--key FILE``,
else ``$HOPPER_KEY``, else the development key of ``$HOPPER_AUTH_DIR`` (``make run`` makes one;
env.sh names it); without one such a command is a usage error (64) before anything is sent. ``--json`` prints one JSON object per answer (for
scripts). The exit status is the answer's ErrorCode (0 = done; 1 invalid argument, 2 wrong phase,
3 busy, ... see hopper_msgs/ErrorCode), 64 for a usage error and 69 when the robot does not
answer in time (:mod:`hopper_tools.common`). Trailing ``--ros-args`` reach rclpy (e.g.
``-r __ns:=/hopper1`` for a robot's namespace).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
import yaml
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
from rclpy.action import ActionClient
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import BatteryState

from hopper_core import names
from hopper_core.auth import KeyFileError, Signer, load_key
from hopper_core.auth.receiver import AUTH_DIR_ENV, KEY_ENV, signer_for
from hopper_core.cycle import requests
from hopper_core.cycle.machine import ErrorCode, Phase
from hopper_core.cycle.odometry import Pose2D, plan_hops
from hopper_msgs.action import Hop
from hopper_msgs.msg import EnergyBudget, HopperState, SolarState, TakeoffReport
from hopper_msgs.srv import (
    Abort,
    Charge,
    Discharge,
    Release,
    Reset,
    SelfRight,
    SetLiveParameters,
    Steer,
)
from hopper_ros import qos
from hopper_ros.auth import live_parameters_interface, sign_into, wall_now
from hopper_ros.convert_nav import quaternion_yaw
from hopper_ros.msgconv import to_data
from hopper_ros.node import Node
from hopper_tools import bag, commission, energy, keys, topic
from hopper_tools.common import (
    EXIT_UNAVAILABLE,
    EXIT_USAGE,
    Out,
    Parser,
    UnavailableError,
    UsageError,
)

PHASE_NAMES = {
    value: name.removeprefix("PHASE_").lower()
    for name, value in vars(HopperState).items()
    if name.startswith("PHASE_") and isinstance(value, int)
}


def where_text() -> str:
    """Where this command looked, and what usually puts a robot there (for a "no answer")."""
    domain = os.environ.get("ROS_DOMAIN_ID", "0 (unset)")
    reach = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET (unset)")
    return (
        f"ROS_DOMAIN_ID={domain}, discovery {reach}; is the stack up? "
        "`make run HOPS=0` starts one and prints the line for a second shell"
    )


REST_NAMES = {
    value: name.removeprefix("REST_").lower()
    for name, value in vars(TakeoffReport).items()
    if name.startswith("REST_") and isinstance(value, int)
}
LANDED_NAMES = {
    value: name.removeprefix("LANDED_").lower()
    for name, value in vars(Hop.Result).items()
    if name.startswith("LANDED_") and isinstance(value, int)
}


class OperatorClient(Node):
    """One short-lived node per command; every wait is bounded (steady clock)."""

    def __init__(self, timeout_s: float, **kwargs: Any) -> None:
        super().__init__(f"hopper_cli_{os.getpid()}", **kwargs)
        self.timeout_s = timeout_s
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self.latest: dict[str, Any] = {}
        self._topics: dict[str, str] = {}
        self.signer: Signer | None = None

    def use_key(self, key_file: str) -> None:
        """Sign with ``key_file`` for this node's namespace (the robot's it talks to); its
        counters next to it (``FILE.next.json``, reserved 16 at a time)."""
        self.signer = signer_for(key_file, None, self.get_namespace(), wall_now(), block=16)

    def signed(self, interface: str, request: Any) -> Any:
        """``request`` signed for ``interface`` (every other field already set)."""
        if self.signer is None:
            raise UsageError(no_key_text())
        return sign_into(self.signer, interface, request)

    def spin_until(self, done: Callable[[], bool], timeout_s: float | None = None) -> bool:
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while not done():
            if time.monotonic() > deadline or not self.context.ok():
                return False
            self._executor.spin_once(timeout_sec=0.05)
        return True

    def call(
        self,
        srv_type: Any,
        name: str,
        request: Any,
        timeout_s: float | None = None,
        sign_as: str | None = None,
    ) -> Any:
        """Call service ``name``; ``sign_as`` the interface to sign the request for (signed
        once the service is there, so the stamp is fresh)."""
        client = self.create_client(srv_type, name)
        if not self.spin_until(client.service_is_ready):
            raise UnavailableError(f"no service {self.resolve_service_name(name)} ({where_text()})")
        if sign_as is not None:
            self.signed(sign_as, request)
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout_s):
            raise UnavailableError(f"{self.resolve_service_name(name)} did not answer in time")
        return future.result()

    def watch(self, key: str, msg_type: Any, topic: str) -> None:
        """Keep the latest message of ``topic`` (a name of hopper_core.names) as ``latest[key]``."""
        self._topics[key] = topic
        self.create_subscription(
            msg_type, topic, lambda m: self.latest.__setitem__(key, m), qos.of(topic)
        )

    def wait_for(self, key: str, timeout_s: float | None = None) -> Any:
        wait = self.timeout_s if timeout_s is None else timeout_s
        if not self.spin_until(lambda: key in self.latest, timeout_s):
            topic = self.resolve_topic_name(self._topics.get(key, key))
            raise UnavailableError(f"nothing heard on {topic} within {wait:.0f} s ({where_text()})")
        return self.latest[key]

    # ----- the hop action -----------------------------------------------------------------
    def hop(
        self,
        heading_rad: float,
        charge: float | None,
        range_m: float | None,
        on_feedback: Callable[[Any], None],
        timeout_s: float,
        *,
        override_energy: bool = False,
    ) -> Any:
        client = ActionClient(self, Hop, names.HOP_ACTION)
        if not self.spin_until(client.server_is_ready):
            raise UnavailableError(
                f"no action server {self.resolve_topic_name(names.HOP_ACTION)} ({where_text()})"
            )
        goal = Hop.Goal(heading=heading_rad, override_energy=override_energy)
        if range_m is not None:
            goal.target, goal.range = Hop.Goal.TARGET_RANGE, range_m
        else:
            goal.target, goal.charge_level = Hop.Goal.TARGET_CHARGE, charge
        self.signed(names.HOP_ACTION, goal)
        sent = client.send_goal_async(goal, feedback_callback=lambda m: on_feedback(m.feedback))
        if not self.spin_until(sent.done):
            raise UnavailableError("the hop goal was not answered")
        handle = sent.result()
        if handle is None or not handle.accepted:
            raise UnavailableError("the hop goal was rejected without a result")
        result = handle.get_result_async()
        try:
            if not self.spin_until(result.done, timeout_s):
                raise UnavailableError(f"no hop result within {timeout_s:.0f} s")
        except KeyboardInterrupt:
            # Ctrl-C aborts the hop through the signed hopper/abort (a goal's cancel carries no
            # signature; a jump under way cannot be stopped); the goal then ends ABORTED.
            self.call(
                Abort,
                names.CYCLE_SERVICES["abort"],
                Abort.Request(reason="hopper hop interrupted (Ctrl-C)"),
                sign_as=names.CYCLE_SERVICES["abort"],
            )
            self.spin_until(result.done, self.timeout_s)
            if not result.done():
                raise
        return result.result().result

    # ----- parameters (rcl_interfaces services of the node) -------------------------------------
    def param_names(self, node: str) -> list[str]:
        response = self.call(ListParameters, f"{node}/list_parameters", ListParameters.Request())
        return sorted(response.result.names)

    def param_get(self, node: str, wanted: list[str]) -> dict[str, Any]:
        response = self.call(
            GetParameters, f"{node}/get_parameters", GetParameters.Request(names=wanted)
        )
        return {n: parameter_value(v) for n, v in zip(wanted, response.values, strict=True)}

    def param_set(self, node: str, name: str, text: str) -> tuple[bool, str, Any]:
        described = self.call(
            DescribeParameters,
            f"{node}/describe_parameters",
            DescribeParameters.Request(names=[name]),
        )
        declared = described.descriptors[0].type if described.descriptors else 0
        value = to_parameter_value(yaml.safe_load(text), declared)
        # rclpy's set_parameters carries no signature: the node's signed service instead.
        node_name = node.rstrip("/").rsplit("/", 1)[-1]
        response = self.call(
            SetLiveParameters,
            f"{node}/{names.SET_LIVE_PARAMETERS}",
            SetLiveParameters.Request(parameters=[ParameterMsg(name=name, value=value)]),
            sign_as=live_parameters_interface(node_name),
        )
        r = response.result
        reason = str(response.error_msg or r.reason)
        return bool(r.successful), reason, parameter_value(value)


def parameter_value(v: ParameterValue) -> Any:
    t = v.type
    return {
        ParameterType.PARAMETER_NOT_SET: None,
        ParameterType.PARAMETER_BOOL: v.bool_value,
        ParameterType.PARAMETER_INTEGER: v.integer_value,
        ParameterType.PARAMETER_DOUBLE: v.double_value,
        ParameterType.PARAMETER_STRING: v.string_value,
        ParameterType.PARAMETER_BYTE_ARRAY: list(v.byte_array_value),
        ParameterType.PARAMETER_BOOL_ARRAY: list(v.bool_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: list(v.integer_array_value),
        ParameterType.PARAMETER_DOUBLE_ARRAY: list(v.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: list(v.string_array_value),
    }.get(t)


def to_parameter_value(value: Any, declared: int) -> ParameterValue:
    """A ParameterValue of the declared type where the value fits it (an integer for a double
    is sent as a double, as ``ros2 param`` users expect); otherwise of the value's own type,
    so the node refuses it with its reason."""
    T = ParameterType
    doubles = declared in (T.PARAMETER_DOUBLE, T.PARAMETER_DOUBLE_ARRAY)
    if isinstance(value, bool):
        return ParameterValue(type=T.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int) and not doubles:
        return ParameterValue(type=T.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, (int, float)):
        return ParameterValue(type=T.PARAMETER_DOUBLE, double_value=float(value))
    if isinstance(value, str):
        return ParameterValue(type=T.PARAMETER_STRING, string_value=value)
    if isinstance(value, list) and value:
        if all(isinstance(x, bool) for x in value):
            return ParameterValue(type=T.PARAMETER_BOOL_ARRAY, bool_array_value=value)
        if all(isinstance(x, int) and not isinstance(x, bool) for x in value) and not doubles:
            return ParameterValue(type=T.PARAMETER_INTEGER_ARRAY, integer_array_value=value)
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            return ParameterValue(
                type=T.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(x) for x in value]
            )
        if all(isinstance(x, str) for x in value):
            return ParameterValue(type=T.PARAMETER_STRING_ARRAY, string_array_value=value)
    raise ValueError(f"cannot make a ROS parameter of {value!r} (empty or mixed list?)")


# ----- output -------------------------------------------------------------------------------


def _num(value: float, fmt: str, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "unknown"
    return f"{value:{fmt}}{unit}"


def status_data(c: OperatorClient) -> dict[str, Any]:
    state: HopperState = c.latest["state"]
    battery: BatteryState | None = c.latest.get("battery")
    solar: SolarState | None = c.latest.get("solar")
    odom: Odometry | None = c.latest.get("pose")
    budget: EnergyBudget | None = c.latest.get("budget")
    return {
        "phase": PHASE_NAMES.get(state.phase, str(state.phase)),
        "charge_level": state.charge_level,
        "spring_energy_j": state.spring_energy,
        "heading_rad": state.heading,
        "heading_reach_rad": [state.heading_reach_min, state.heading_reach_max],
        # What a range hop (and goto) can ask for: where the robot stands again, m.
        "range_reach_m": [state.range_reach_min, state.range_reach_max],
        "hop_count": state.hop_count,
        "upright": state.upright,
        "fault_code": state.fault_code,
        "fault_text": state.fault_text,
        "battery_percentage": battery.percentage if battery else math.nan,
        "battery_voltage_v": battery.voltage if battery else math.nan,
        "solar_power_w": solar.power if solar else math.nan,
        "x_m": odom.pose.pose.position.x if odom else math.nan,
        "y_m": odom.pose.pose.position.y if odom else math.nan,
        "allowed": requests.allowed_requests(Phase(state.phase)),
        # The power monitor's energy verdict (the planner's decision and its words).
        "hop_allowed": bool(budget.hop_allowed) if budget else None,
        "energy_reason": budget.reason if budget else "",
        "next_hop_in_s": budget.time_to_next_hop if budget else math.nan,
    }


def energy_text(d: dict[str, Any]) -> str:
    """The energy line of ``hopper status``: the verdict, why not, and when."""
    if d["hop_allowed"] is None:
        return "energy: unknown (no power/budget heard)"
    if d["hop_allowed"]:
        return "energy: a hop is affordable now"
    wait = d["next_hop_in_s"]
    when = (
        "no hop foreseen"
        if math.isinf(wait)
        else f"next hop in {_num(wait / 60.0, '.0f', ' min')}"
        if math.isfinite(wait)
        else "next hop: not said"
    )
    return f"energy: no hop now: {d['energy_reason'] or 'no reason given'}; {when}"


def status_text(d: dict[str, Any]) -> str:
    pct = d["battery_percentage"]
    return (
        f"{d['phase']}  charge {_num(d['charge_level'] * 100, '.0f', ' %')}"
        f"  battery {_num(pct * 100 if math.isfinite(pct) else pct, '.0f', ' %')}"
        f"  solar {_num(d['solar_power_w'], '.2f', ' W')}"
        f"  at ({_num(d['x_m'], '.2f')}, {_num(d['y_m'], '.2f')}) m"
        f"  heading {_num(math.degrees(d['heading_rad']), '.0f', ' deg')}"
        f"  hops {d['hop_count']}"
        f"  hop range {_num(d['range_reach_m'][0], '.2f')}-{_num(d['range_reach_m'][1], '.2f')} m"
        + (f"  FAULT {d['fault_code']}: {d['fault_text']}" if d["fault_code"] else "")
        + f"\n  {requests.allowed_text(Phase(_phase_value(d['phase'])))}"
        + f"\n  {energy_text(d)}"
    )


def _phase_value(name: str) -> int:
    return next((v for v, n in PHASE_NAMES.items() if n == name), 0)


class Progress:
    """A progress bar on stderr: redrawn on a terminal, one line per phase otherwise."""

    def __init__(self) -> None:
        self._tty = sys.stderr.isatty()
        self._last = ""

    def __call__(self, fb: Any) -> None:
        width = 20
        filled = round(max(0.0, min(1.0, fb.progress)) * width)
        line = f"[{'#' * filled}{' ' * (width - filled)}] {fb.progress * 100:3.0f} % {fb.status}"
        if self._tty:
            sys.stderr.write("\r" + line.ljust(79)[:79])
            sys.stderr.flush()
        elif fb.status.split(",")[0] != self._last:
            self._last = fb.status.split(",")[0]
            print(line, file=sys.stderr, flush=True)

    def end(self) -> None:
        if self._tty:
            sys.stderr.write("\n")


def hop_data(result: Any) -> dict[str, Any]:
    return {
        "error_code": result.error_code,
        "error_msg": result.error_msg,
        "hop_number": result.hop_number,
        "charge_level": result.charge_level,
        "com_range_m": result.com_range,
        "landing_distance_m": result.landing_distance,
        "flight_time_s": result.flight_time,
        "flight_time_resolution_s": result.flight_time_resolution,
        "observed_note": result.observed_note,
        "heading_rad": result.heading_reached,
        "x_m": result.x,
        "y_m": result.y,
        "predicted_rest_pose": REST_NAMES.get(
            result.prediction.rest_pose, str(result.prediction.rest_pose)
        ),
        "predicted_rest_x_m": result.prediction.rest_x,
        "predicted_righting_possible": result.prediction.righting_possible,
        "landed_pose": LANDED_NAMES.get(result.landed_pose, str(result.landed_pose)),
        "landed_upright": result.landed_upright,
        "righted": result.righted,
        "spring_held": result.spring_held,
        "held_charge_level": result.held_charge_level,
    }


def _flight_text(d: dict[str, Any]) -> str:
    """The observed flight time with its resolution, or that it was not observed."""
    t, res = d["flight_time_s"], d["flight_time_resolution_s"]
    if not math.isfinite(t):
        return "flight time not observed"
    return f"flight {t:.2f} s (observed, to {res:.2f} s)"


def _rest_text(d: dict[str, Any]) -> str:
    """The landing model's rest: pose and distance along the heading."""
    pose = d["predicted_rest_pose"].replace("_", " ")
    return f"{pose} {_num(d['predicted_rest_x_m'], '.2f', ' m')}"


def hop_text(d: dict[str, Any]) -> str:
    if d["error_code"] != ErrorCode.NONE:
        text = f"hop: code {d['error_code']}: {d['error_msg']}"
    else:
        text = (
            f"hop {d['hop_number']}: charge {_num(d['charge_level'], '.2f')}, "
            f"COM range {_num(d['com_range_m'], '.2f', ' m')}, foot landing "
            f"{_num(d['landing_distance_m'], '.2f', ' m')} (predicted), {_flight_text(d)}, "
            f"came to rest {d['landed_pose']} (predicted {_rest_text(d)})"
            + (", righted" if d["righted"] else "")
            + f", now at ({d['x_m']:.2f}, {d['y_m']:.2f}) m"
        )
        if d["observed_note"]:
            text += f"\n  {d['observed_note']}"
    if d["spring_held"]:
        text += f"\n  the spring is held at charge {_num(d['held_charge_level'], '.2f')}"
    return text


# ----- commands -------------------------------------------------------------------------------

SERVICE_COMMANDS: dict[str, tuple[Any, str]] = {
    "release": (Release, "release"),
    "abort": (Abort, "abort"),
    "discharge": (Discharge, "discharge"),
    "self-right": (SelfRight, "self_right"),
    "reset": (Reset, "reset"),
    "steer": (Steer, "steer"),
    "charge": (Charge, "charge"),
}


def cmd_service(c: OperatorClient, out: Out, args: argparse.Namespace) -> int:
    srv_type, key = SERVICE_COMMANDS[args.command]
    request = srv_type.Request()
    if args.command == "steer":
        request.heading = math.radians(args.degrees)
    elif args.command == "charge":
        request.charge_level = args.level
        request.override_energy = args.override_energy
    elif args.command == "abort":
        request.reason = "hopper abort (operator)"
    name = names.CYCLE_SERVICES[key]
    response = c.call(srv_type, name, request, args.op_timeout, sign_as=name)
    data = to_data(response)
    data.pop("prediction", None)
    if getattr(response, "prediction", None) is not None and response.prediction.hop_number:
        data["predicted_range_m"] = response.prediction.range
    code = int(response.error_code)
    text = f"{args.command}: " + (response.error_msg if code else "done")
    extras = [f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in data.items()]
    extras = [e for e in extras if not e.startswith(("error_code", "error_msg"))]
    out.answer(data, text + (f" ({', '.join(extras)})" if extras and not code else ""))
    return code


def cmd_status(c: OperatorClient, out: Out, args: argparse.Namespace) -> int:
    c.watch("state", HopperState, names.HOPPER_STATE)
    c.watch("battery", BatteryState, names.BATTERY)
    c.watch("solar", SolarState, names.SOLAR)
    c.watch("pose", Odometry, names.ODOM)
    c.watch("budget", EnergyBudget, names.BUDGET)
    c.wait_for("state")
    # The monitors publish at 1 Hz: give them one period, then say unknown rather than wait.
    c.spin_until(lambda: {"battery", "solar", "pose", "budget"} <= set(c.latest), 1.5)
    if not args.watch:
        out.answer(status_data(c), status_text(status_data(c)))
        return int(ErrorCode.NONE)
    try:
        while True:
            out.answer(status_data(c), status_text(status_data(c)).split("\n")[0])
            c.spin_until(lambda: False, 1.0)
    except KeyboardInterrupt:
        return int(ErrorCode.NONE)


def _fly(
    c: OperatorClient,
    heading: float,
    charge: float | None,
    range_m: float | None,
    timeout_s: float,
    *,
    override_energy: bool = False,
) -> Any:
    progress = Progress()
    try:
        return c.hop(heading, charge, range_m, progress, timeout_s, override_energy=override_energy)
    finally:
        progress.end()


#: The help of ``--override-energy`` (hop, charge).
OVERRIDE_HELP = (
    "charge even when the energy planner says no (wait, hibernate, the pack's limits); "
    "the cycle's event log records the override with the planner's words"
)


def cmd_hop(c: OperatorClient, out: Out, args: argparse.Namespace) -> int:
    charge = args.charge if args.range is None and args.charge is not None else None
    if args.range is None and charge is None:
        charge = 1.0
    if args.heading is None:
        c.watch("state", HopperState, names.HOPPER_STATE)
        heading = float(c.wait_for("state").heading)  # straight on: no steering
    else:
        heading = math.radians(args.heading)
    result = _fly(
        c, heading, charge, args.range, args.op_timeout, override_energy=args.override_energy
    )
    data = hop_data(result)
    out.answer(data, hop_text(data))
    return int(result.error_code)


def _hop_reach(c: OperatorClient, args: argparse.Namespace) -> tuple[float, float]:
    """The (shortest, longest) hop to plan: ``--shortest``/``--longest``, else what the robot
    says a range hop reaches (hopper/state's range_reach_*; at its first start on a machine
    the cycle learns it in 5-10 s, waited for up to ``--op-timeout``)."""

    def known() -> tuple[float, float] | None:
        s = c.latest.get("state")
        if s is None or not (math.isfinite(s.range_reach_min) and math.isfinite(s.range_reach_max)):
            return None
        return float(s.range_reach_min), float(s.range_reach_max)

    asked = args.shortest is not None and args.longest is not None
    if not asked and not c.spin_until(lambda: known() is not None, args.op_timeout):
        raise UnavailableError(
            f"the robot did not say how far a hop reaches within {args.op_timeout:.0f} s "
            "(hopper/state range_reach_*): give --shortest and --longest"
        )
    reach = known() or (math.nan, math.nan)
    shortest = reach[0] if args.shortest is None else args.shortest
    longest = reach[1] if args.longest is None else args.longest
    return shortest, longest


def cmd_goto(c: OperatorClient, out: Out, args: argparse.Namespace) -> int:
    """Plan hops along the bearing (core: plan_hops), fly one, re-plan from the odometry."""
    c.watch("state", HopperState, names.HOPPER_STATE)
    c.watch("pose", Odometry, names.ODOM)
    try:
        shortest, longest = _hop_reach(c, args)
    except UnavailableError as e:
        code = ErrorCode.TIMEOUT
        out.answer({"error_code": code, "error_msg": str(e), "hops": []}, f"goto: {e}")
        return int(code)
    flown: list[dict[str, Any]] = []
    for _ in range(args.max_hops + 1):
        c.latest.pop("state", None)
        state: HopperState = c.wait_for("state")
        odom: Odometry | None = c.latest.get("pose") or c.wait_for("pose", 3.0)
        p = odom.pose.pose
        pose = Pose2D(p.position.x, p.position.y, quaternion_yaw(p.orientation))
        try:
            plan = plan_hops(
                pose,
                (args.x, args.y),
                (state.heading_reach_min, state.heading_reach_max),
                (shortest, longest),
                args.within,
            )
        except ValueError as e:
            code = ErrorCode.INVALID_ARGUMENT
            out.answer({"error_code": code, "error_msg": str(e), "hops": flown}, f"goto: {e}")
            return int(code)
        if not plan:
            data = {
                "error_code": ErrorCode.NONE,
                "error_msg": "",
                "x_m": pose.x_m,
                "y_m": pose.y_m,
                "hops": flown,
            }
            out.answer(
                data,
                f"goto: arrived at ({pose.x_m:.2f}, {pose.y_m:.2f}) m after {len(flown)} hop(s)",
            )
            return int(ErrorCode.NONE)
        step = plan[0]
        out.note(
            f"goto: {len(plan)} hop(s) to go; next {step.distance_m:.2f} m at "
            f"{math.degrees(step.heading_rad):.0f} deg"
        )
        # Each planned step is asked for as the range the odometry steps by (Hop.action).
        result = _fly(c, step.heading_rad, None, step.distance_m, args.op_timeout)
        data = hop_data(result)
        flown.append(data)
        if not args.json:
            print(hop_text(data), flush=True)
        if result.error_code != ErrorCode.NONE:
            out.answer({**data, "hops": flown}, f"goto: stopped: {result.error_msg}")
            return int(result.error_code)
        c.latest.pop("pose", None)
        c.wait_for("pose")
    code = ErrorCode.TIMEOUT
    out.answer(
        {"error_code": code, "error_msg": "too many hops", "hops": flown}, "goto: too many hops"
    )
    return int(code)


def cmd_param(c: OperatorClient, out: Out, args: argparse.Namespace) -> int:
    if args.action == "list":
        found = c.param_names(args.node)
        out.answer({"node": args.node, "names": found}, "\n".join(found))
        return int(ErrorCode.NONE)
    if args.action == "get":
        wanted = [args.name] if args.name else c.param_names(args.node)
        values = c.param_get(args.node, wanted)
        missing = [n for n, v in values.items() if v is None]
        if missing and args.name:
            msg = f"{args.node} has no parameter {args.name}"
            code = ErrorCode.INVALID_ARGUMENT
            out.answer({"error_code": code, "error_msg": msg}, f"param: {msg}")
            return int(code)
        out.answer(values, "\n".join(f"{n}: {v!r}" for n, v in values.items()))
        return int(ErrorCode.NONE)
    if args.name is None or args.value is None:
        raise UsageError("param set needs NODE NAME VALUE")
    ok, reason, value = c.param_set(args.node, args.name, args.value)
    code = ErrorCode.NONE if ok else ErrorCode.INVALID_ARGUMENT
    data = {"error_code": code, "error_msg": reason, "name": args.name, "value": value}
    text = f"{args.node}.{args.name} = {value!r}" if ok else f"param set refused: {reason}"
    out.answer(data, text)
    return int(code)


#: Options of every command, accepted before or after the subcommand with the same meaning
#: (``hopper --json status`` = ``hopper status --json``): (flags, argparse keywords).
GLOBAL_OPTIONS: tuple[tuple[tuple[str, ...], dict[str, Any]], ...] = (
    (("--json",), {"action": "store_true", "help": "one JSON object per answer"}),
    (("--timeout",), {"type": float, "default": 15.0, "help": "wait for the robot, s"}),
    (
        ("--op-timeout",),
        {
            "type": float,
            "default": 600.0,
            "help": "longest wait for a long operation's answer (a hop, goto), s",
        },
    ),
    (
        ("--key",),
        {
            "default": None,
            "metavar": "FILE",
            "help": f"the operator's key file to sign with (default: ${KEY_ENV}, else the "
            f"development key of ${AUTH_DIR_ENV})",
        },
    ),
)

#: The commands that are signed (they move the robot or change a parameter).
SIGNED_COMMANDS = frozenset({"hop", "goto", "param", *SERVICE_COMMANDS})


def key_file(args: argparse.Namespace) -> str:
    """The key to sign with: --key, else $HOPPER_KEY, else $HOPPER_AUTH_DIR/operator.yaml
    (if there); empty when none."""
    if args.key:
        return str(args.key)
    if os.environ.get(KEY_ENV):
        return os.environ[KEY_ENV]
    auth_dir = os.environ.get(AUTH_DIR_ENV, "")
    dev = os.path.join(auth_dir, "operator.yaml") if auth_dir else ""
    return dev if dev and os.path.exists(dev) else ""


def no_key_text() -> str:
    return (
        f"this command is signed: give the operator's key file with --key FILE or ${KEY_ENV} "
        f"(or a development key directory in ${AUTH_DIR_ENV}: make run creates one)"
    )


def _add_global_options(parser: argparse.ArgumentParser, *, defaults: bool) -> None:
    """The global options on ``parser``. On a subcommand (``defaults=False``) an option not given
    leaves the value the main parser set, so either place gives the same answer."""
    group = parser.add_argument_group("options of every command (before or after it)")
    for flags, kwargs in GLOBAL_OPTIONS:
        kw = dict(kwargs)
        if not defaults:
            kw["default"] = argparse.SUPPRESS
        group.add_argument(*flags, **kw)


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """Every parser below ``parser`` (verbs, and the actions of ``topic`` and ``bag``)."""
    found: list[argparse.ArgumentParser] = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                found += [child, *_subparsers(child)]
    return found


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="hopper", description="operate the hopper robot")
    _add_global_options(parser, defaults=True)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    p = sub.add_parser("status", help="phase, charge, battery, solar, position, heading, fault")
    p.add_argument("--watch", action="store_true", help="one line a second until Ctrl-C")
    p = sub.add_parser("hop", help="one hop (Ctrl-C cancels)")
    p.add_argument(
        "--heading", type=float, help="deg, odom frame, CCW from x (default: the heading now)"
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--charge", type=float, help="0..1 (default 1)")
    g.add_argument(
        "--range",
        type=float,
        help="m the hop moves the robot (Hop.action range); the model gives the charge",
    )
    p.add_argument("--override-energy", action="store_true", help=OVERRIDE_HELP)
    p = sub.add_parser("goto", help="hop to a point of the odom frame")
    p.add_argument("x", type=float, help="m")
    p.add_argument("y", type=float, help="m")
    p.add_argument("--within", type=float, default=0.15, help="arrived within this, m")
    p.add_argument(
        "--shortest", type=float, help="shortest hop to plan, m (default: the robot's reach)"
    )
    p.add_argument(
        "--longest", type=float, help="longest hop to plan, m (default: the robot's reach)"
    )
    p.add_argument("--max-hops", type=int, default=20)
    for name in ("release", "abort", "discharge", "self-right", "reset"):
        sub.add_parser(name, help=f"the cycle's {name} service")
    p = sub.add_parser("steer", help="turn on the foot to a heading")
    p.add_argument("degrees", type=float, help="heading, deg (odom frame, CCW from x)")
    p = sub.add_parser("charge", help="charge and hold LOCKED")
    p.add_argument("level", type=float, help="0..1")
    p.add_argument("--override-energy", action="store_true", help=OVERRIDE_HELP)
    p = sub.add_parser("param", help="list, get or set a node's parameters")
    p.add_argument("action", choices=("list", "get", "set"))
    p.add_argument("node")
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?", help="YAML value")
    topic.add_parser(sub, Parser)
    bag.add_parser(sub, Parser)
    energy.add_parser(sub, Parser)
    keys.add_parser(sub, Parser)
    commission.add_parser(sub, Parser)
    for s in _subparsers(parser):
        _add_global_options(s, defaults=False)
    return parser


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    return build_parser().parse_known_args(argv)


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except BrokenPipeError:
        # The reader went away (``hopper topic echo T | head``): the answer was taken, no error.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return int(ErrorCode.NONE)


def _main(argv: list[str]) -> int:
    # Everything from --ros-args on is rclpy's (split first: a value like __ns:=/x is no verb's).
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args, rest = parse_args(argv[: len(argv) - len(ros_args)])
    if rest:
        print(f"hopper: error: unknown arguments {rest}", file=sys.stderr)
        return EXIT_USAGE
    out = Out(args.json)
    if args.command == "bag":
        return bag.run(args, out)  # a file on disk: no ROS graph
    if args.command == "energy":
        return energy.run(args, out)  # the planner's forecast from a profile: no ROS graph
    if args.command == "keys":
        return keys.run(args, out)  # files handed around by hand: no ROS graph
    if args.command == "commission":
        return commission.run(args, out)  # the servo bus and the board link: no ROS graph
    signing = args.command in SIGNED_COMMANDS and not (
        args.command == "param" and args.action != "set"
    )
    key = key_file(args) if signing else ""
    if signing and not key:
        print(f"hopper: error: {no_key_text()}", file=sys.stderr)
        return EXIT_USAGE
    if key:
        try:
            load_key(key)  # a key that does not load: said before any ROS is started
        except KeyFileError as e:
            print(f"hopper: error: --key / ${KEY_ENV}: {e}", file=sys.stderr)
            return EXIT_USAGE
    # No rclpy SIGINT handler: Ctrl-C must reach the command (a hop aborts).
    rclpy.init(args=["hopper", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    if args.command == "topic":
        try:
            return topic.run(args, out, key_file(args) if args.action == "pub" else "")
        finally:
            rclpy.try_shutdown()
    client = OperatorClient(args.timeout)
    if key:
        client.use_key(key)
    handlers: dict[str, Callable[[OperatorClient, Out, argparse.Namespace], int]] = {
        "status": cmd_status,
        "hop": cmd_hop,
        "goto": cmd_goto,
        "param": cmd_param,
        **{name: cmd_service for name in SERVICE_COMMANDS},
    }
    try:
        return handlers[args.command](client, out, args)
    except UnavailableError as e:
        out.answer({"error_code": EXIT_UNAVAILABLE, "error_msg": str(e)}, f"hopper: {e}")
        return EXIT_UNAVAILABLE
    except UsageError as e:
        print(f"hopper: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as e:
        code = ErrorCode.INVALID_ARGUMENT
        out.answer({"error_code": code, "error_msg": str(e)}, f"hopper: {e}")
        return int(code)
    except (KeyboardInterrupt, ExternalShutdownException):
        return int(ErrorCode.ABORTED)
    finally:
        client.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
