"""Mission node: flies a list of hops through the cycle node's ``hop`` action, then exits.

The main job of ``make run``: it waits for the action server and for the robot to report ready
(``hopper/state`` IDLE or LOCKED), sends one Hop goal per entry of
``headings``/``charge_levels``, logs the feedback phase by phase and each result, and sets
``finished`` (the launcher stops the stack when a required node exits).

It waits for the sun (issue 26): before each hop, while the power monitor's ``power/budget``
says no hop is allowed and when one will be (``time_to_next_hop``: the energy planner's
``until_s``, a wait or a hibernation until first light), it does not ask; a hop the cycle refuses
with ENERGY_LOW is asked again once the budget's time has passed. Those waits are on the node's
clock (sim time in the simulator), at most ``energy_wait_max_s`` per hop. After the planner
says HIBERNATE (``EnergyBudget.decision``) nothing is asked until it says hop: a
hibernating robot's budget knows no charge (the board has cut the companion). A budget that never
allows a hop (no time) ends the mission as a refusal did before.

With ``end_after_s`` the mission has an end in time (the lunar profile's lunation): when the
node clock passes it, the mission is over, done if every hop it flew succeeded, however many of
the plan's hops the sun paid for by then (a goal hopped toward as the energy allows).

The exit status says whether the mission was flown: 0 only when every hop succeeded; 1 when a
hop was rejected, refused or failed (the mission stops there, the log says which hop and why),
when the server or a result never came, or when the mission was interrupted (SIGINT/SIGTERM,
or the launcher stopping the stack) before its hops were done.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

from rclpy.action import ActionClient
from rclpy.clock import Clock, ClockType

from hopper_core import names
from hopper_core.auth.receiver import KEY_ENV
from hopper_core.config import check, param
from hopper_core.errors import ConfigError
from hopper_msgs.action import Hop
from hopper_msgs.msg import EnergyBudget, ErrorCode, HopperState, TakeoffReport
from hopper_ros import qos
from hopper_ros.auth import NodeAuth
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run

PHASE_NAMES = {
    value: name.removeprefix("PHASE_").lower()
    for name, value in vars(HopperState).items()
    if name.startswith("PHASE_") and isinstance(value, int)
}
ERROR_NAMES = {
    value: name.lower()
    for name, value in vars(ErrorCode).items()
    if name.isupper() and isinstance(value, int)
}


@dataclass(frozen=True)
class MissionConfig:
    """The mission's plan and its waits."""

    headings: list[float] = param([0.0], "rad", "heading of each hop (map frame, CCW from x)")
    charge_levels: list[float] = param([1.0], "", "charge level of each hop, 0..1", 0.0, 1.0)
    hop_timeout_s: float = param(
        300.0,
        "s",
        "longest wait for one hop's result (steady clock: it guards a process)",
        1.0,
        86400.0,
    )
    start_delay_s: float = param(
        5.0,
        "s",
        "wait after the robot is first ready (steady clock): late joiners (a "
        "recorder, an operator's tools) see the mission from its start",
        0.0,
        3600.0,
    )
    server_timeout_s: float = param(
        30.0, "s", "wait for the hop server and a ready robot (steady clock)", 1.0, 3600.0
    )
    energy_wait_max_s: float = param(
        45.0 * 86400.0,
        "s",
        "longest wait for the sun before one hop (node clock: sim time in the simulator; a "
        "lunar night is about 15 Earth days); 0 = an energy refusal ends the mission",
        0.0,
        1e9,
    )

    end_after_s: float = param(
        0.0,
        "s",
        "the mission ends at this node-clock time (sim time in the simulator), done if every hop "
        "flown by then succeeded; 0 = when the plan's hops are done",
        0.0,
        1e9,
    )

    def __post_init__(self) -> None:
        check(self)
        if len(self.headings) != len(self.charge_levels):
            raise ConfigError(
                f"headings ({len(self.headings)}) and charge_levels ({len(self.charge_levels)}) "
                "differ in length"
            )


class MissionNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("mission", **kwargs)
        c = declare_config(self, MissionConfig)
        # Its goals are signed with its own key (auth.key_file, else HOPPER_KEY, else the
        # development mission key): the cycle refuses an unsigned one.
        self._auth = NodeAuth(self, signs=True, checks=False, key_env=KEY_ENV)
        headings, charges = list(c.headings), list(c.charge_levels)
        self._server_timeout_s = c.server_timeout_s
        self._energy_wait_max_s = c.energy_wait_max_s
        self._end_after_s = c.end_after_s
        self._ended = False  # the node clock passed end_after_s
        self._result_s: float | None = None  # node clock of the last result, until a budget
        self._asleep = False  # the planner's last decision was HIBERNATE
        self._asleep_said = False
        self._budget: EnergyBudget | None = None
        self._sun_until_s: float | None = None  # node clock: no hop asked before this
        self._sun_since_s: float | None = None  # node clock: this hop's wait for the sun began
        self._hop_timeout_s = c.hop_timeout_s
        self._start_delay_s = c.start_delay_s
        self._ready_since_s: float | None = None
        self._hop_started_s = 0.0
        self._plan = list(zip(headings, charges, strict=True))
        self._client = ActionClient(self, Hop, names.HOP_ACTION)
        self._results: list[tuple[int, str, bool]] = []
        self._hops: list[Any] = []  # Hop results, for the table at the end
        self._feedback_phase = -1
        self._predicted: list[TakeoffReport] = []
        self._simulated: list[TakeoffReport] = []
        self.create_subscription(
            TakeoffReport, names.TAKEOFF, self._on_takeoff, qos.of(names.TAKEOFF)
        )
        self._phase: int | None = None
        self.create_subscription(EnergyBudget, names.BUDGET, self._on_budget, qos.of(names.BUDGET))
        self.create_subscription(
            HopperState, names.HOPPER_STATE, self._on_state, qos.of(names.HOPPER_STATE)
        )
        self.finished = False
        self._failed = False
        self.reason = ""  # why the mission stopped short, in words
        self._waited_s = 0.0
        self._busy = False
        # The mission's waits guard processes (a server that never comes, a hop that never
        # ends): wall time on the steady clock, whatever the simulator's time scale.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(0.5, self._next, clock=self._steady)

    @property
    def failed(self) -> bool:
        """True unless every hop of the plan succeeded (an interrupted mission failed too)."""
        return self._failed or not self.completed

    @property
    def completed(self) -> bool:
        """Every hop of the plan done with code 0."""
        flown = len(self._results) == len(self._plan) or self._ended
        return flown and all(code == 0 for code, _, _ in self._results)

    def _fail(self, reason: str) -> None:
        """Stop the mission: one error line (one call site, one severity) and ``finished``."""
        self.reason = reason
        self._failed = self.finished = True
        self.get_logger().error(f"mission failed: {reason}")

    def interrupted(self) -> str:
        """The message for a mission stopped from outside before it was done."""
        done = sum(1 for code, _, _ in self._results if code == 0)
        current = f" (hop {len(self._results) + 1} in flight)" if self._busy else ""
        return f"mission interrupted after {done}/{len(self._plan)} hops{current}"

    def _on_takeoff(self, msg: TakeoffReport) -> None:
        (
            self._predicted if msg.source == TakeoffReport.SOURCE_PREDICTED else self._simulated
        ).append(msg)
        kind = "predicted" if msg.source == TakeoffReport.SOURCE_PREDICTED else "simulated"
        self.get_logger().info(
            f"takeoff {msg.hop_number} ({kind}): {msg.takeoff_speed:.2f} m/s at "
            f"{math.degrees(msg.takeoff_angle):.1f} deg, range {msg.range:.2f} m, apex {msg.apex:.2f} m, "
            f"slide {msg.slide * 1000:.1f} mm, peak Fn {msg.peak_normal_force:.0f} N"
        )

    def _on_state(self, msg: HopperState) -> None:
        self._phase = msg.phase

    def _on_budget(self, msg: EnergyBudget) -> None:
        self._budget = msg
        if msg.decision == EnergyBudget.DECISION_HIBERNATE:
            self._asleep = True
        elif msg.decision == EnergyBudget.DECISION_HOP or msg.hop_allowed:
            # Only a hop ends it: a WAIT between the ACK and the cut (the planner's words
            # flicker at dusk and dawn) must not let a hop be asked of a robot being cut.
            self._asleep = self._asleep_said = False

    def _clock_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _wait_for_sun(self, why: str) -> bool:
        """Hold the next hop until the budget's ``time_to_next_hop`` on the node clock; False
        (nothing held) when the budget gives no time or this hop has waited its longest."""
        b = self._budget
        if b is None or not math.isfinite(b.time_to_next_hop) or self._energy_wait_max_s <= 0.0:
            return False
        now = self._clock_s()
        if self._sun_since_s is None:
            self._sun_since_s = now
        # From the budget's own stamp: read a leap of the simulator's clock late, now + T
        # would wait that leap again. At least a second from now: a fresh budget.
        stamp = b.header.stamp.sec + b.header.stamp.nanosec * 1e-9
        until = max(stamp + float(b.time_to_next_hop), now + 1.0)
        if until - self._sun_since_s > self._energy_wait_max_s:
            return False
        self._sun_until_s = until
        self.get_logger().info(
            f"hop {len(self._results) + 1}/{len(self._plan)} waits for the sun ({why}): "
            f"{b.reason or 'no reason given'}; asking again in {until - now:.0f} s (node clock)"
        )
        return True

    def _stale_budget(self) -> bool:
        """After a hop, wait for a budget stamped after its result: the one held was computed
        before the hop, and would let the next hop start inside the planner's cadence."""
        if self._result_s is None:
            return False
        b = self._budget
        if b is not None and b.header.stamp.sec + b.header.stamp.nanosec * 1e-9 > self._result_s:
            self._result_s = None
            return False
        return True

    def _sun_holds(self) -> bool:
        """True while a wait for the sun holds the next hop."""
        if self._sun_until_s is not None:
            if self._clock_s() < self._sun_until_s:
                return True
            self._sun_until_s = None
        if self._asleep:
            return self._wait_asleep()
        b = self._budget
        return b is not None and not b.hop_allowed and self._wait_for_sun("the budget")

    def _wait_asleep(self) -> bool:
        """The planner said HIBERNATE: the robot sleeps (its budget knows no charge while the
        board has cut the companion) until the planner says hop; at most
        ``energy_wait_max_s`` for one hop."""
        now = self._clock_s()
        if self._sun_since_s is None:
            self._sun_since_s = now
        if now - self._sun_since_s > self._energy_wait_max_s:
            return False
        if not self._asleep_said:
            self._asleep_said = True
            self.get_logger().info(
                f"hop {len(self._results) + 1}/{len(self._plan)} waits: the robot hibernates "
                "until the planner says hop"
            )
        return True

    def _next(self) -> None:
        if self.finished:
            return
        if self._end_after_s > 0.0 and not self._busy and self._clock_s() >= self._end_after_s:
            self._ended = self.finished = True
            done = sum(1 for code, _, _ in self._results if code == 0)
            self.get_logger().info(
                f"mission over at {self._clock_s():.0f} s (node clock): {done} hop(s) flown of "
                f"{len(self._plan)} planned"
            )
            return
        if self._busy:
            waited = self._steady.now().nanoseconds * 1e-9 - self._hop_started_s
            if waited > self._hop_timeout_s:
                self._fail(f"no result for hop {len(self._results) + 1} after {waited:.0f} s")
            return
        ready = self._phase in (HopperState.PHASE_IDLE, HopperState.PHASE_LOCKED)
        now = self._steady.now().nanoseconds * 1e-9
        if ready and self._client.server_is_ready() and self._ready_since_s is None:
            self._ready_since_s = now
        settled = (
            self._ready_since_s is not None and now - self._ready_since_s >= self._start_delay_s
        )
        if not self._client.server_is_ready() or not ready or not settled:
            if self._results and self._asleep and self._wait_asleep():
                self._waited_s = 0.0  # a hibernating robot is not ready, and need not be
                return
            if self._waited_s == 0.0:  # once, from the first tick: the mission is running
                self.get_logger().info(
                    f"{len(self._plan)} hop(s) planned; waiting for the hop server and a ready "
                    "robot (IDLE or LOCKED)"
                )
            self._waited_s += 0.5
            if self._waited_s > self._server_timeout_s:
                self._fail(
                    "no hop action server, or the robot never reported ready (IDLE/LOCKED) "
                    f"within {self._server_timeout_s:.0f} s"
                )
            return
        index = len(self._results)
        if index >= len(self._plan):
            self.finished = True
            return
        if self._stale_budget():
            return
        if self._sun_holds():
            self._waited_s = 0.0  # waiting for the sun is not waiting for the server
            return
        heading, charge = self._plan[index]
        self.get_logger().info(
            f"hop {index + 1}/{len(self._plan)}: heading {heading:.2f} rad, charge {charge:.2f}"
        )
        self._busy = True
        self._feedback_phase = -1
        self._waited_s = 0.0  # the server timeout counts the wait before each hop afresh
        self._hop_started_s = self._steady.now().nanoseconds * 1e-9
        goal = Hop.Goal(heading=float(heading), charge_level=float(charge))
        future = self._client.send_goal_async(
            self._auth.sign(names.HOP_ACTION, goal),
            feedback_callback=self._on_feedback,
        )
        future.add_done_callback(self._on_goal_response)

    def _on_feedback(self, msg: Any) -> None:
        fb = msg.feedback
        if fb.phase == self._feedback_phase:
            return  # one line per phase change, not per feedback message
        self._feedback_phase = fb.phase
        self.get_logger().info(
            f"  {PHASE_NAMES.get(fb.phase, fb.phase)} ({fb.progress * 100:.0f} %): {fb.status}"
        )

    def _on_goal_response(self, future: Any) -> None:
        handle = future.result()
        if handle is None or not handle.accepted:
            self._results.append((-1, "rejected", False))
            self._busy = False
            self._fail(
                f"hop {len(self._results)}/{len(self._plan)} rejected by the hop server "
                "(see the cycle node's log)"
            )
            return
        handle.get_result_async().add_done_callback(self._on_result)

    def _on_result(self, future: Any) -> None:
        response = future.result()
        result = response.result
        if result.error_code == ErrorCode.ENERGY_LOW and self._wait_for_sun(
            f"refused: {result.error_msg or 'energy low'}"
        ):
            self._busy = False  # the same hop again, once the sun has paid for it
            return
        self._sun_since_s = None
        if self._budget is not None:  # (a stack without a power monitor asks on at once)
            self._result_s = self._clock_s()
        self._results.append((result.error_code, result.error_msg, result.landed_upright))
        self._hops.append(result)
        self._busy = False
        index = len(self._results)
        if result.error_code == 0:
            self.get_logger().info(f"hop {index}/{len(self._plan)} done")
            return
        # rclpy fixes a call site's severity at its first call: the error has its own line.
        self._fail(
            f"hop {index}/{len(self._plan)} refused or failed: code {result.error_code} "
            f"({ERROR_NAMES.get(result.error_code, 'unknown')}): {result.error_msg or 'no message'}"
        )

    def summary(self) -> str:
        done = sum(1 for code, _, _ in self._results if code == 0)
        ranges = ", ".join(f"{r.range:.2f}" for r in self._simulated)
        text = f"{done}/{len(self._plan)} hops done; simulated ranges [{ranges}] m"
        if self._ended:
            text += f" (the mission's end at {self._end_after_s:.0f} s of node clock)"
        if self._failed:
            return f"{text} (FAILED: {self.reason})\n" + hop_table(self._hops, self._simulated)
        if not self.completed:
            return f"{text} (INTERRUPTED)"
        return text + "\n" + hop_table(self._hops, self._simulated)


def _metres(value: float) -> str:
    """A distance for the table, or "none" where the world played none (NaN)."""
    return f"{value:6.2f} m" if math.isfinite(value) else "none"


def hop_table(results: list[Any], simulated: list[TakeoffReport]) -> str:
    """The hops of the run: charge, predicted COM range and foot landing, simulated range, pose."""
    sim = {r.hop_number: r for r in simulated}
    rows = [
        " hop  code  charge  COM range  landing  sim range  sim rest  flight (observed)  rest "
        "(tilt switch)  x, y (odom)",
    ]
    for r in results:
        s = sim.get(r.hop_number)
        flight = (
            f"{r.flight_time:4.2f} s to {r.flight_time_resolution:4.2f}"
            if math.isfinite(r.flight_time)
            else "not seen        "
        )
        pose = {Hop.Result.LANDED_UPRIGHT: "upright", Hop.Result.LANDED_FALLEN: "fallen"}.get(
            r.landed_pose, "unknown"
        )
        pose += ", righted" if r.righted else ""
        rows.append(
            f"{r.hop_number:4d}  {r.error_code:4d}  {r.charge_level:6.2f}  {r.com_range:7.2f} m"
            f"  {r.landing_distance:5.2f} m  {(s.range if s else math.nan):7.2f} m"
            f"  {_metres(s.rest_x if s else math.nan):>8}  {flight:>17}  {pose:<19}"
            f"  {r.x:5.2f}, {r.y:5.2f} m"
        )
    return "\n".join(rows)


def main(args: list[str] | None = None) -> None:
    node = run(MissionNode, args, summary=True)
    if not node.finished:
        # Stopped from outside (SIGINT/SIGTERM: rclpy shut the context down) before the end.
        print(f"[mission] {node.interrupted()}", file=sys.stderr, flush=True)
    if node.failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
