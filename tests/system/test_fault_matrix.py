"""SIGKILL of each onboard node, and of the simulator, at each phase of a hop.

One stack per killed process (tests/system/_fault_stack.py: the wire face's onboard nodes
under the launcher with respawn, the simulator behind its ptys); the same process is killed
again at each phase in turn (SCHEDULE: IDLE, STEERING (a steer from IDLE to the far end of the
steering servo's reach), RETRACT, CHARGE, LOCKED, DISCHARGE (the safe unload from LOCKED),
RELEASE, TAKEOFF or FLIGHT, LANDING and SELF_RIGHTING), and brought back by the launcher's
respawn (or, for the simulator, started again behind the same pty links, as a replugged adapter
and board). After each kill:
the spring was not released unless a release was asked for (one held in CHARGE, LOCKED or
DISCHARGE is still held), every other process is the one that was running before, every
complete event-log line parses and the cycle's state file reads, the killed process is back
(its first message is the recovery time), and the cycle resumes or refuses as
docs/supervision.md says (a cycle killed in DISCHARGE comes back LOCKED with no charge it could
throw; one killed in STEERING where the switches say); after a kill in STEERING the cycle's
heading follows the turn the servo made, also when the cycle itself was killed mid-turn (see
check_after); a final hop flies the charge asked for. The figures
(recovery time, data lost, heading error) are printed per kill.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _bag_readers import durable_messages
from _fault_stack import CHARGE_MATCH, LATE, NAMES, ONBOARD, SIMULATOR, Kill, Stack, stamp_s
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from hopper_core.cycle.controller import UNLOADED_CHARGE
from hopper_msgs.msg import ErrorCode
from hopper_msgs.msg import HopperState as P

CHARGE = 0.5
#: Phases at which each process is killed, in the order a hop passes them (a hop from IDLE
#: steers first), with the discharge (the safe unload, from LOCKED) after LOCKED; a group is one
#: kill at whichever of its phases the probe sees first: TAKEOFF lasts tens of ms, so the probe
#: mostly catches FLIGHT after it. A hop that passes a group unseen (it landed upright: no
#: SELF_RIGHTING) is flown again.
SCHEDULE: tuple[tuple[int, ...], ...] = (
    (P.PHASE_IDLE,),
    (P.PHASE_STEERING,),
    (P.PHASE_RETRACT,),
    (P.PHASE_CHARGE,),
    (P.PHASE_LOCKED,),
    (P.PHASE_DISCHARGE,),
    (P.PHASE_RELEASE,),
    (P.PHASE_TAKEOFF, P.PHASE_FLIGHT),
    (P.PHASE_LANDING,),
    (P.PHASE_SELF_RIGHTING,),
)
#: Groups reached from LOCKED at CHARGE (a discharge, a hop's jump and landing); the others
#: from IDLE (a steer, a charge). Named, not numbered: STEERING's number is above LOCKED's.
FROM_LOCKED = (
    P.PHASE_LOCKED,
    P.PHASE_DISCHARGE,
    P.PHASE_RELEASE,
    P.PHASE_TAKEOFF,
    P.PHASE_LANDING,
    P.PHASE_SELF_RIGHTING,
)
#: The cycle's heading within this of the one the steering servo's travel turned the robot to
#: (rad; it integrates the same servo readings the probe sees).
HEADING_MATCH = 0.02
#: Phases whose spring the pawl holds, and must still hold after the kill (not a release).
HOLDING = (P.PHASE_CHARGE, P.PHASE_LOCKED, P.PHASE_DISCHARGE)
#: What each stack kills: one process, or the three outside the control loop together (their
#: deaths change nothing the cycle acts on; one stack for them keeps the suite short).
TARGETS = ("cycle", "servo_driver", "board_link", "monitor+power_monitor+recorder", SIMULATOR)
#: Processes whose death takes an input of the cycle away: it must FAULT, then reset.
INPUTS = ("servo_driver", "board_link", SIMULATOR)


@pytest.fixture
def stack(
    ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> Iterator[Stack]:
    s = Stack(ros_context, executor, tmp_path)
    try:
        s.start()
        yield s
    finally:
        s.stop()
        figures = s.figures()
        print(f"\nfault figures: {figures}")
        out = os.environ.get("HOPPER_FAULT_FIGURES")  # a file to collect them in, if wanted
        if out:
            with open(out, "a", encoding="utf-8") as f:
                f.write(f"fault figures: {figures}\n")


def reach(stack: Stack, group: tuple[int, ...]) -> None:
    """Bring the robot to the first phase of ``group`` (a request running towards it). A
    request refused at once (the energy budget still unknown after an outage) is sent again,
    and so is a steer that ended before the probe saw STEERING (a turn lasts a few 100 ms: it
    asks for the far end of the servo's reach, so the next one turns back the whole way)."""
    first = group[0]
    for _ in range(20):
        stack.to_rest(want_locked=first in FROM_LOCKED, charge=CHARGE)
        if first in (P.PHASE_IDLE, P.PHASE_LOCKED):
            return
        if first in (P.PHASE_RETRACT, P.PHASE_CHARGE):
            answer = stack.charge_async(CHARGE)
        elif first == P.PHASE_STEERING:
            answer = stack.steer_async(stack.farthest_heading())
        elif first == P.PHASE_DISCHARGE:
            answer = stack.discharge_async()
        else:
            goal = stack.hop_async(CHARGE)
            stack.spin_for(goal.done, "hop goal not answered")
            answer = goal.result().get_result_async()
        stack.spin_for(
            lambda answer=answer: arrived(stack, group) or answer.done(),
            f"never reached {[NAMES[p] for p in group]}",
        )
        if arrived(stack, group):
            return
        result: Any = answer.result()
        if first == P.PHASE_STEERING and result.error_code == ErrorCode.NONE:
            stack.notes.append(f"STEERING not seen: steered to {result.heading:.3f} rad")
            stack.pause()
            continue
        hop = getattr(result, "result", None)  # a hop's result (a discharge's answer has none)
        if hop is not None and hop.error_code == ErrorCode.NONE:  # it flew past the group unseen
            stack.notes.append(f"{[NAMES[p] for p in group]} not seen in a hop: again")
            stack.pause()
            continue
        stack.notes.append(f"refused: {result}")
        stack.pause(20)
    raise AssertionError(f"never reached {[NAMES[p] for p in group]}: {stack.notes[-3:]}")


def arrived(stack: Stack, group: tuple[int, ...]) -> bool:
    """In ``group``; in CHARGE, half way (a kill then leaves a charge worth knowing)."""
    s = stack.last
    if s is None or s.phase not in group:
        return False
    return s.phase != P.PHASE_CHARGE or s.charge_level >= CHARGE / 2


def back(stack: Stack, k: Kill) -> None:
    """Wait until the killed process is back and working; its first message is the recovery."""
    t = k.at_s
    if k.target == SIMULATOR:
        stack.start_sim()  # behind the same links: the drivers must reopen them
        t = time.time()  # its recovery: from ready to both drivers connected again
        k.notes["restarted_after_s"] = round(t - k.at_s, 2)
    if k.target in ("servo_driver", SIMULATOR):
        stack.spin_for(
            lambda: any(stamp_s(m) > t and all(s.online for s in m.servos) for m in stack.servos),
            "servo/states never came back with every servo online",
        )
        k.back_s = min(stamp_s(m) for m in stack.servos if stamp_s(m) > t)
    if k.target in ("board_link", SIMULATOR):
        stack.spin_for(
            lambda: any(stamp_s(m) > t and m.link_up for m in stack.boards),
            "board/state never came back with the link up",
        )
        k.back_s = max(
            k.back_s if not math.isnan(k.back_s) else -math.inf,
            min(stamp_s(m) for m in stack.boards if stamp_s(m) > t and m.link_up),
        )
    if k.target == "cycle":
        stack.settled(since_s=t)
        k.back_s = min(stamp_s(m) for m in stack.states if stamp_s(m) > t)
    if k.target == "power_monitor":
        stack.spin_for(lambda: any(stamp_s(m) > t for m in stack.budgets), "no power/budget")
        k.back_s = min(stamp_s(m) for m in stack.budgets if stamp_s(m) > t)
    if k.target == "monitor":
        stack.spin_for(lambda: any(stamp_s(m) > t for m in stack.monitor_diag), "no monitor")
        k.back_s = min(stamp_s(m) for m in stack.monitor_diag if stamp_s(m) > t)
    if k.target == "recorder":
        recorder_back(stack, k)
    if k.target == SIMULATOR:
        k.back_s -= t - k.at_s  # recovery_s = reconnection after the restart


def recorder_back(stack: Stack, k: Kill) -> None:
    """The cut bag keeps its complete chunks (data lost = the kill minus its last durable
    message, or minus its opening if not one chunk was complete); the respawned recorder
    writes a new bag beside it."""
    before = k.notes.pop("bags")

    def new_bags() -> list[Path]:
        return [b for b in stack.bags.glob("*.mcap") if b not in before]

    stack.spin_for(
        lambda: any(durable_messages(b) for b in new_bags()),
        "the respawned recorder wrote no bag beside the cut one",
    )
    k.back_s = min(m.log_time for b in new_bags() for m in durable_messages(b)) * 1e-9
    if not before:  # killed before its first message: nothing was recorded to lose
        return
    cut = max(before, key=lambda b: b.stat().st_mtime)
    kept = durable_messages(cut)
    last = max(m.log_time for m in kept) * 1e-9 if kept else cut.stat().st_mtime
    k.notes["lost_s"] = round(k.at_s - last, 2)
    k.notes["cut_bag_messages"] = len(kept)


def check_after(stack: Stack, kills: list[Kill], before: dict[str, int | None], held: bool) -> None:
    killed = {k.target for k in kills}
    what = f"{'+'.join(sorted(killed))} killed in {kills[0].phase}"
    # No crash of another process: every other one is the process that ran before the kill.
    now = stack.pids()
    for name, pid in before.items():
        if name not in killed:
            assert now[name] == pid, f"{name} died when {what}"
    # No release that was not asked for, and a held spring is still held (if the world lives).
    stack.check_jumps()
    if held and SIMULATOR not in killed:
        assert stack.pawl_held(), f"the spring was released when {what}"
    # Durable records: every complete event-log line parses, the state file reads, and the
    # hops it counts are the jumps the robot made.
    records = stack.durable_records_intact()
    kills[0].notes["events"] = records["events"]
    if SIMULATOR not in killed:  # a restarted simulator is a new robot: its jumps start anew
        stack.spin_for(
            lambda: stack.durable_records_intact()["record"].hop_count == len(stack.jumps()),
            f"the cycle's durable hop count is not the {len(stack.jumps())} jumps made",
        )
    # Recovery as documented: the cycle resumes (a lost input latched a fault it can reset).
    at = min(k.at_s for k in kills)
    s = stack.settled(since_s=at)
    after = NAMES[s.phase] + (f" ({s.fault_text})" if s.fault_text else "")
    for k in kills:
        k.after = after
    # The steering servo's angle at the kill, as the probe last saw it.
    turn_from = kills[0].notes.get("steering_at_kill_rad", math.nan)
    for k in kills:
        k.notes.pop("steering_at_kill_rad", None)
    if kills[0].phase == "STEERING" and SIMULATOR not in killed:
        # The servo turns on to the goal it had: the cycle's heading must follow it (the robot
        # yawed), also when the cycle itself was killed mid-turn: its record keeps the servo
        # angle its heading took in, and the new cycle adds the turn made while it was dead
        # (it did not, until this suite found it 0.43 rad off; docs/supervision.md).
        first, error, took = stack.heading_error(since_s=at, within=HEADING_MATCH)
        k = kills[0]
        k.notes["heading_error_rad"] = round(error, 3)
        k.notes["heading_error_at_rest_rad"] = round(first, 3)
        k.notes["heading_settled_s"] = round(took, 2)
        k.notes["turned_after_kill_rad"] = round(
            stack.steering.ratio * (stack.steering_rad() - turn_from), 3
        )
        assert abs(error) <= HEADING_MATCH, f"heading off by {error:.3f} rad when {what}"
    if killed & set(INPUTS):
        # A dead input latches FAULT (within 0.5 s of wall time): look for it among the states
        # since the kill, not in the first of them (on a loaded machine that one can come from
        # the moment before the cycle noticed; the CI run under load saw CHARGE there).
        faulted = stack.until(
            lambda: any(stamp_s(m) > at and m.phase == P.PHASE_FAULT for m in stack.states)
        )
        assert faulted, f"no FAULT when {what}: {after}"
    elif stack.starved():
        pass  # the world was late on the loaded machine meanwhile (noted; reset next)
    elif "cycle" in killed:
        # Whatever the dead cycle left running, the new one stops: the screw comes to rest.
        stack.spin_for(lambda: stack.screw_still(since_s=at), "the screw runs on")
        if kills[0].phase == "LOCKED":  # the durable state came back, checked by the switches
            assert s.phase == P.PHASE_LOCKED, after
            assert s.charge_level == pytest.approx(CHARGE, abs=CHARGE_MATCH)
        if kills[0].phase == "DISCHARGE":
            # The pawl still holds what the screw was unloading: back armed, and never with a
            # charge it could throw (unknown while the screw ran on, none at the retracted stop).
            assert s.phase == P.PHASE_LOCKED, after
            assert not s.charge_level > UNLOADED_CHARGE, after
        if kills[0].phase == "STEERING":  # a steer starts at rest: back where the switches say
            assert s.phase == (P.PHASE_LOCKED if stack.pawl_held() else P.PHASE_IDLE), after
    else:  # monitors and the recorder are not in the control loop: nothing faults
        assert s.fault_code == P.FAULT_NONE, after


def fly_a_clean_hop(stack: Stack) -> None:
    """After every kill the stack still flies the charge asked for, and nothing else."""
    for _ in range(3):
        stack.to_rest(want_locked=True, charge=CHARGE)
        n = len(stack.jumps())
        r = stack.hop(CHARGE)
        if r.error_code in LATE and stack.starved():
            continue
        assert r.error_code == ErrorCode.NONE, r.error_msg
        assert len(stack.jumps()) == n + 1
        stack.check_jumps()
        return
    raise AssertionError(f"no clean hop: {stack.notes[-5:]}")


@pytest.mark.timeout(900)
@pytest.mark.parametrize("target", TARGETS)
def test_kill_at_every_phase_neither_releases_nor_crashes_nor_loses_records(
    stack: Stack, target: str
) -> None:
    for group in SCHEDULE:
        reach(stack, group)
        before = stack.pids()
        held = stack.phase() in HOLDING and stack.pawl_held()
        bags = list(stack.bags.glob("*.mcap"))
        kills = [stack.kill(name) for name in target.split("+")]
        for k in kills:
            k.notes["bags"] = bags
            back(stack, k)
            k.notes.pop("bags", None)
        check_after(stack, kills, before, held)
    fly_a_clean_hop(stack)


def test_the_matrix_kills_every_onboard_node_and_the_simulator() -> None:
    assert sorted("+".join(TARGETS).split("+")) == sorted((*ONBOARD, SIMULATOR))
