"""The cycle's charge over lost screw readings: the bridge steps at the cycle's own commands.

A cycle starved just after it started the screw loses the readings over the start from its
queue (the fault suite under load: 0.511 believed, 0.578 thrown). The gap's turn is the old
speed until the command and the reading's after it, not a trapezoid from 0 to full speed.
"""

from __future__ import annotations

import pytest
from test_cycle_supervisor import DT, Rig

from hopper_core.cycle import Operation, Phase
from hopper_core.cycle.controller import ScrewTurn


def test_a_gap_over_a_command_steps_there_and_a_gap_over_none_is_a_trapezoid() -> None:
    turn = ScrewTurn()
    turn.add(10.0, 0.0)
    turn.commanded(10.2, 5.0)
    turn.add(11.5, 4.6)  # the readings between lost: 1.3 s from 5 rad/s (loaded: 4.6 now)
    assert turn.total_rad == pytest.approx(0.5 * (5.0 + 4.6) * 1.3)
    before = turn.total_rad
    turn.add(11.52, 4.0)  # no command: the ramp's trapezoid
    assert turn.total_rad - before == pytest.approx(4.3 * 0.02)
    before = turn.total_rad
    turn.commanded(11.6, 5.0)
    turn.commanded(11.8, 0.0)  # started and stopped inside one gap
    turn.add(12.0, 0.0)
    assert turn.total_rad - before == pytest.approx(4.0 * 0.08 + 5.0 * 0.2 + 0.0 * 0.2)
    turn.commanded(20.0, 5.0)
    turn.add(30.0, 5.0)  # longer than max_gap_s: a dead driver, not bridged
    assert turn.total_rad - before == pytest.approx(4.0 * 0.08 + 5.0 * 0.2)


def test_a_command_seen_after_its_reading_waits_for_the_next_gap() -> None:
    turn = ScrewTurn()
    turn.add(1.0, 0.0)
    turn.add(1.02, 0.0)
    turn.commanded(1.01, 2.0)  # a reading stamped before the command arrived after it
    turn.add(1.04, 2.0)
    assert turn.total_rad == pytest.approx(2.0 * 0.02)  # stepped at 1.02, not inside 1.0-1.02
    turn.commanded(1.05, 0.0)
    turn.add(1.045, 2.0)  # in flight, stamped before the stop: the stop is for the next gap
    turn.add(1.065, 0.0)
    assert turn.total_rad == pytest.approx(2.0 * 0.025 + 2.0 * 0.005)


def test_a_cycle_stalled_over_the_screws_start_still_knows_its_charge() -> None:
    rig = Rig().ready()
    rig.begin(Operation.CHARGE, charge_level=0.8)
    # Stalled at the tick that starts the screw forward (out of its retracted stop): the
    # cycle's process takes no reading and ticks not for 0.6 s while the screw runs.
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.CHARGE, 30.0)
    end = rig.world.time_s + 0.6
    while rig.world.time_s < end:
        rig.world.step(DT)
        rig.steady += DT
    rig.run_until(lambda: rig.sup.ctl.phase is Phase.LOCKED, 30.0)
    # Within a tick of the screw (0.005 of charge) of the spring's, which holds what was asked.
    # The trapezoid from -v (retracting) to +v made the stall's turn negative: the cycle saw
    # no charge, ran the screw to the full-charge stop and held 1.0 for the 0.8 asked.
    assert rig.world.charge_level == pytest.approx(0.8, abs=0.01)
    assert rig.sup.ctl.charge_level == pytest.approx(rig.world.charge_level, abs=0.005)
