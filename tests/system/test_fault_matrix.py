"""SIGKILL of each onboard node, and of the simulator, at each phase of a hop.

One stack per killed process (tests/system/_fault_stack.py: the wire face's onboard nodes
under the launcher with respawn, the simulator behind its ptys); the same process is killed
again at each phase in turn, and brought back by the launcher's respawn (or, for the
simulator, started again behind the same pty links, as a replugged adapter and board). After
each kill: the spring was not released unless a release was asked for, every other process
is the one that was running before, every complete event-log line parses and the cycle's
state file reads, the killed process is back (its first message is the recovery time), and
the cycle resumes or refuses as docs/supervision.md says; a final hop flies the charge asked
for. The figures (recovery time, data lost) are printed per kill.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from _bag_readers import durable_messages
from _fault_stack import CHARGE_MATCH, NAMES, ONBOARD, SIMULATOR, Kill, Stack, stamp_s
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from hopper_msgs.msg import ErrorCode
from hopper_msgs.msg import HopperState as P

CHARGE = 0.5
#: Phases at which each process is killed, in the order a hop passes them; a group is one
#: kill at whichever of its phases the probe sees first (the jump's are a few 100 ms each).
SCHEDULE: tuple[tuple[int, ...], ...] = (
    (P.PHASE_IDLE,),
    (P.PHASE_RETRACT,),
    (P.PHASE_CHARGE,),
    (P.PHASE_LOCKED,),
    (P.PHASE_RELEASE, P.PHASE_TAKEOFF, P.PHASE_FLIGHT),
    (P.PHASE_LANDING, P.PHASE_SELF_RIGHTING),
)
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
        print(f"\nfault figures: {s.figures()}")


def reach(stack: Stack, group: tuple[int, ...]) -> None:
    """Bring the robot to the first phase of ``group`` (a request running towards it). A
    request refused at once (the energy budget still unknown after an outage) is sent again."""
    first = group[0]
    for _ in range(20):
        stack.to_rest(want_locked=first >= P.PHASE_LOCKED, charge=CHARGE)
        if first in (P.PHASE_IDLE, P.PHASE_LOCKED):
            return
        if first in (P.PHASE_RETRACT, P.PHASE_CHARGE):
            answer = stack.charge_async(CHARGE)
        else:
            goal = stack.hop_async(CHARGE)
            stack.spin_for(goal.done, "hop goal not answered")
            answer = goal.result().get_result_async()
        stack.spin_for(
            lambda answer=answer: stack.phase() in group or answer.done(),
            f"never reached {[NAMES[p] for p in group]}",
        )
        if stack.phase() in group:
            return
        stack.notes.append(f"refused: {answer.result()}")
        stack.pause(20)
    raise AssertionError(f"never reached {[NAMES[p] for p in group]}: {stack.notes[-3:]}")


def back(stack: Stack, k: Kill) -> None:
    """Wait until the killed process is back and working; its first message is the recovery."""
    t = k.at_s
    if k.target == SIMULATOR:
        stack.start_sim()  # behind the same links: the drivers must reopen them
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


def recorder_back(stack: Stack, k: Kill) -> None:
    """The cut bag keeps its complete chunks (data lost = the kill minus its last durable
    message); the respawned recorder writes a new bag next to it."""
    bags_before = k.notes.pop("bags")
    stack.spin_for(
        lambda: (
            len(list(stack.bags.glob("*.mcap"))) > len(bags_before)
            and all(durable_messages(b) for b in stack.bags.glob("*.mcap"))
        ),
        "the respawned recorder wrote no bag beside the cut one",
    )
    cut = max(bags_before, key=lambda b: b.stat().st_mtime)
    kept = durable_messages(cut)
    new = [b for b in stack.bags.glob("*.mcap") if b not in bags_before]
    first_new = min(m.log_time for b in new for m in durable_messages(b)) * 1e-9
    k.back_s = first_new
    k.notes["lost_s"] = round(k.at_s - max(m.log_time for m in kept) * 1e-9, 2)
    k.notes["cut_bag_messages"] = len(kept)


def check_after(stack: Stack, k: Kill, before: dict[str, int | None], held: bool) -> None:
    # No crash of another process: every other one is the process that ran before the kill.
    now = stack.pids()
    for name, pid in before.items():
        if name != k.target:
            assert now[name] == pid, f"{name} died when {k.target} was killed in {k.phase}"
    # No release that was not asked for, and a held spring is still held (if the world lives).
    stack.check_jumps()
    if held and k.target != SIMULATOR:
        assert stack.pawl_held(), f"the spring was released when {k.target} died in {k.phase}"
    # Durable records: every complete event-log line parses, the state file reads, and the
    # hops it counts are the jumps the robot made.
    records = stack.durable_records_intact()
    k.notes["events"] = records["events"]
    stack.spin_for(
        lambda: stack.durable_records_intact()["record"].hop_count == len(stack.jumps()),
        f"the cycle's durable hop count is not the {len(stack.jumps())} jumps made",
    )
    # Recovery as documented: the cycle resumes (a lost input latched a fault it can reset).
    s = stack.settled(since_s=k.at_s)
    k.after = NAMES[s.phase] + (f" ({s.fault_text})" if s.fault_text else "")
    if k.target in INPUTS:
        assert s.phase == P.PHASE_FAULT, f"no FAULT after {k.target} died: {k.after}"
    elif k.target == "cycle":
        # Whatever the dead cycle left running, the new one stops: the screw comes to rest.
        stack.spin_for(lambda: stack.screw_still(since_s=k.at_s), "the screw runs on")
        if k.phase == "LOCKED":  # the durable state came back, checked against the switches
            assert s.phase == P.PHASE_LOCKED, k.after
            assert s.charge_level == pytest.approx(CHARGE, abs=CHARGE_MATCH)
    else:  # monitors and the recorder are not in the control loop: nothing faults
        assert s.fault_code == P.FAULT_NONE, k.after


def fly_a_clean_hop(stack: Stack) -> None:
    """After every kill the stack still flies the charge asked for, and nothing else."""
    stack.to_rest(want_locked=True, charge=CHARGE)
    n = len(stack.jumps())
    r = stack.hop(CHARGE)
    assert r.error_code == ErrorCode.NONE, r.error_msg
    assert len(stack.jumps()) == n + 1
    stack.check_jumps()


@pytest.mark.timeout(900)
@pytest.mark.parametrize("target", [*ONBOARD, SIMULATOR])
def test_kill_at_every_phase_neither_releases_nor_crashes_nor_loses_records(
    stack: Stack, target: str
) -> None:
    for group in SCHEDULE:
        reach(stack, group)
        before = stack.pids()
        held = stack.phase() in (P.PHASE_CHARGE, P.PHASE_LOCKED) and stack.pawl_held()
        bags = list(stack.bags.glob("*.mcap"))
        k = stack.kill(target)
        k.notes["bags"] = bags
        back(stack, k)
        if "bags" in k.notes:
            del k.notes["bags"]
        check_after(stack, k, before, held)
        stack.check_jumps()
    fly_a_clean_hop(stack)
