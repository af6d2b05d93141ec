"""Dead reckoning from hops and the plan of hops to a point (hopper_core.cycle.odometry)."""

from __future__ import annotations

import math

import pytest

from hopper_core.cycle.odometry import HopOdometry, Pose2D, plan_hops
from hopper_core.errors import CommandError


def test_hops_add_up_along_their_headings() -> None:
    odo = HopOdometry()
    odo.hop(0.0, 1.0, 1)
    odo.hop(math.pi / 2, 0.5, 2)
    assert odo.pose.x_m == pytest.approx(1.0)
    assert odo.pose.y_m == pytest.approx(0.5)
    assert odo.pose.yaw_rad == pytest.approx(math.pi / 2)
    assert [landing.hop_number for landing in odo.landings] == [1, 2]
    assert odo.position_variance_m2 == pytest.approx((0.05 * 1.5) ** 2)


def test_a_bad_hop_leaves_the_pose() -> None:
    odo = HopOdometry()
    with pytest.raises(CommandError):
        odo.hop(0.0, math.nan, 1)
    assert odo.pose == Pose2D()
    odo.turned(math.nan)
    assert odo.pose.yaw_rad == 0.0


def test_plan_full_hops_then_a_shorter_last_one() -> None:
    plan = plan_hops(Pose2D(), (2.5, 0.0), (-1.2, 1.2), (0.3, 1.0))
    assert [round(h.distance_m, 6) for h in plan] == [1.0, 1.0, 0.5]
    assert all(h.heading_rad == 0.0 for h in plan)


def test_plan_splits_a_remainder_shorter_than_the_shortest_hop() -> None:
    plan = plan_hops(Pose2D(), (2.2, 0.0), (-1.2, 1.2), (0.3, 1.0), arrive_within_m=0.1)
    assert sum(h.distance_m for h in plan) == pytest.approx(2.2)
    assert all(0.3 <= h.distance_m <= 1.0 for h in plan)


def test_plan_arrived_and_out_of_reach() -> None:
    assert plan_hops(Pose2D(1.0, 1.0), (1.05, 1.0), (-1.2, 1.2), (0.3, 1.0)) == []
    with pytest.raises(CommandError, match="outside the steering reach"):
        plan_hops(Pose2D(), (-2.0, 0.0), (-1.2, 1.2), (0.3, 1.0))
    with pytest.raises(CommandError, match="nearer than the shortest hop"):
        plan_hops(Pose2D(), (0.15, 0.0), (-1.2, 1.2), (0.3, 1.0))
    # Nearer than the shortest hop, but that hop lands within arrive_within_m of it.
    assert [h.distance_m for h in plan_hops(Pose2D(), (0.25, 0.0), (-1.2, 1.2), (0.3, 1.0))] == [
        0.3
    ]


def test_a_short_reach_plans_hops_that_add_up_or_says_which_totals_it_reaches() -> None:
    """The landing model's reach (stand points 0.995-1.359 m on Earth, the packaged file):
    2.1 m is two hops of 1.05 m, not 1.359 and a remainder no hop flies; 1.6 m lies between
    what one hop and two hops reach and is refused with both intervals."""
    reach = (0.995, 1.359)
    plan = plan_hops(Pose2D(), (2.1, 0.0), (-1.2, 1.2), reach)
    assert [round(h.distance_m, 9) for h in plan] == [1.05, 1.05]
    plan = plan_hops(Pose2D(), (1.3, 0.0), (-1.2, 1.2), reach)
    assert [h.distance_m for h in plan] == [1.3]
    plan = plan_hops(Pose2D(), (4.5, 0.0), (-1.2, 1.2), reach)
    assert len(plan) == 4 and all(reach[0] <= h.distance_m <= reach[1] for h in plan)
    assert sum(h.distance_m for h in plan) == pytest.approx(4.5)
    with pytest.raises(CommandError, match=r"1\.60 m away.*0\.99-1\.36, 1\.99-2\.72 m"):
        plan_hops(Pose2D(), (1.6, 0.0), (-1.2, 1.2), reach)
    # 1.40 m: one longest hop leaves 0.04 m, within arrive_within_m.
    assert [h.distance_m for h in plan_hops(Pose2D(), (1.4, 0.0), (-1.2, 1.2), reach)] == [1.359]


def test_a_hop_of_unknown_distance_makes_the_position_unknown_not_stale() -> None:
    odo = HopOdometry()
    odo.hop(0.0, 1.0, 1)
    odo.lost()
    assert not odo.position_known and odo.pose.yaw_rad == 0.0
    odo.hop(0.0, 1.0, 3)  # later hops cannot make it known again
    assert math.isnan(odo.pose.x_m) and math.isnan(odo.pose.y_m)
    with pytest.raises(CommandError, match="position is unknown"):
        plan_hops(odo.pose, (3.0, 0.0), (-1.0, 1.0), (0.3, 0.9))


def test_a_tumble_behind_the_release_and_a_righting_roll_move_the_pose() -> None:
    odo = HopOdometry()
    odo.hop(0.0, -0.2, 1)  # a backward somersault ends behind the release
    assert odo.pose.x_m == pytest.approx(-0.2) and odo.travelled_m == pytest.approx(0.2)
    odo.shift(0.0, 0.1)  # the righting rolls the COM forward
    assert odo.pose.x_m == pytest.approx(-0.1) and odo.landings[-1].pose == odo.pose
    assert odo.travelled_m == pytest.approx(0.3)
    odo.shift(0.0, math.nan)  # nothing known: nothing moves
    assert odo.pose.x_m == pytest.approx(-0.1)
