"""The teleop arbiter: duplicates, deadman, abort without deadman, supervision timeout."""

from __future__ import annotations

from hopper_core.teleop.arbiter import TeleopArbiter, TeleopInput
from hopper_core.teleop.keys import ACTION_ABORT, ACTION_CHARGE, ACTION_NONE, ACTION_RELEASE


def cmd(seq: int, stamp: float, action: int, deadman: bool = True) -> TeleopInput:
    return TeleopInput(seq, stamp, action, 0.3, 0.8, deadman)


def test_start_refuse_and_abort_without_deadman() -> None:
    a = TeleopArbiter(0.5)
    assert a.receive(cmd(1, 1.0, ACTION_CHARGE, deadman=False), 0.0, None).kind == "refuse"
    d = a.receive(cmd(2, 1.1, ACTION_CHARGE), 0.1, None)
    assert (d.kind, d.operation, d.heading_rad, d.charge_level) == ("start", "charge", 0.3, 0.8)
    assert a.receive(cmd(3, 1.2, ACTION_ABORT, deadman=False), 0.2, "charge").kind == "abort"
    assert a.receive(cmd(4, 1.3, 99), 0.3, None).kind == "refuse"


def test_duplicates_dropped_and_restart_accepted() -> None:
    a = TeleopArbiter(0.5)
    a.receive(cmd(10, 5.0, ACTION_NONE), 0.0, None)
    assert a.receive(cmd(9, 4.9, ACTION_RELEASE), 0.1, None).reason == "delayed duplicate"
    assert a.receive(cmd(1, 6.0, ACTION_RELEASE), 0.2, None).kind == "start"  # restarted teleop


def test_held_key_does_not_restart_the_running_operation() -> None:
    a = TeleopArbiter(0.5)
    assert a.receive(cmd(1, 1.0, ACTION_CHARGE), 0.0, "charge").kind == "none"


def test_supervision_by_deadman_and_silence() -> None:
    a = TeleopArbiter(0.5)
    a.receive(cmd(1, 1.0, ACTION_CHARGE), 0.0, None)
    assert a.deadman(10.0)  # not supervising: nothing to lose
    a.started()
    assert a.deadman(0.4) and not a.deadman(0.6)  # silence beyond the timeout
    a.receive(cmd(2, 1.1, ACTION_NONE, deadman=False), 0.7, "charge")
    assert not a.deadman(0.7)  # deadman let go
    a.idle()
    assert a.deadman(0.8)
