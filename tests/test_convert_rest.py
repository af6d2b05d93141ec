"""hopper_ros.convert.takeoff_report carries the landing model's rest and righting (issue 25):
the pose, where and when it rests, whether the arm can right it and at what cost; unknown is
REST_UNKNOWN with NaN. Checked against the model's own RestState at full charge (rests on its
front, righted) and at 0.3 (on its back, which the arm cannot right)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from builtin_interfaces.msg import Time

from hopper_core.dynamics import RestPose, simulate_hop
from hopper_core.params import load_params
from hopper_msgs.msg import TakeoffReport
from hopper_ros.convert import REST_POSE, takeoff_report


@pytest.fixture(scope="module")
def hops() -> dict[float, object]:
    params = load_params()
    return {c: simulate_hop(params, charge=c) for c in (0.3, 1.0)}


def test_every_rest_pose_has_its_report_constant() -> None:
    assert set(REST_POSE) == {p.name for p in RestPose}
    assert len(set(REST_POSE.values()) | {TakeoffReport.REST_UNKNOWN}) == len(RestPose) + 1


@pytest.mark.parametrize("charge", [0.3, 1.0])
def test_the_report_says_the_models_rest_and_righting(
    hops: dict[float, object], charge: float
) -> None:
    result = hops[charge]
    rest = result.rest  # type: ignore[attr-defined]
    assert rest is not None and rest.at_rest
    report = takeoff_report(result, TakeoffReport.SOURCE_PREDICTED, 1, Time())  # type: ignore[arg-type]
    assert report.rest_pose == REST_POSE[rest.pose.name]
    assert report.rest_x == rest.rest_x_m and report.rest_time == rest.rest_time_s
    r = rest.righting
    if charge == 1.0:
        assert rest.pose is RestPose.ON_SIDE and r is not None and r.success
        assert report.righting_possible
        assert (report.righting_time, report.righting_energy) == (r.duration_s, r.energy_j)
        assert report.righting_energy > 0.0
    else:
        assert rest.pose is RestPose.ON_BACK and r is not None and not r.success
        assert not report.righting_possible
        assert math.isnan(report.righting_time) and math.isnan(report.righting_energy)


def test_no_rest_is_unknown_and_nan(hops: dict[float, object]) -> None:
    result = dataclasses.replace(hops[1.0], rest=None)  # type: ignore[type-var]
    report = takeoff_report(result, TakeoffReport.SOURCE_PREDICTED, 1, Time())
    assert report.rest_pose == TakeoffReport.REST_UNKNOWN and not report.righting_possible
    for value in (report.rest_x, report.rest_time, report.righting_time, report.righting_energy):
        assert math.isnan(value)
