"""Self-righting as mechanics: torque against the pose, the servo's limits, time and energy."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from _dynamics_helpers import params

from hopper_core.dynamics import GRAVITY, RestPose
from hopper_core.dynamics.hop import simulate_hop
from hopper_core.dynamics.landing import LandingOptions, LandingRun, classify_rest, simulate_landing
from hopper_core.dynamics.righting import RightingArm, resting_faces, self_right, servo_torque_limit
from hopper_core.robot import STALL_TORQUE_NM, ServoRole, load_servo_table

G = GRAVITY["earth"]
MU_S, MU_D = 1.1, 0.7


@functools.cache
def run(charge: float) -> LandingRun:
    hop = simulate_hop(params(), charge, G, MU_S, MU_D, to_rest=False)
    return simulate_landing(params(), hop, LandingOptions(righting=False))


def _faces(charge: float) -> list[tuple[RestPose, np.ndarray]]:
    r = run(charge)
    return [(classify_rest(r.body, s, float(r.lock_q[0])), s) for s in resting_faces(r.body)]


def _right(charge: float, state: np.ndarray, g: float = G, **kw: float):  # type: ignore[no-untyped-def]
    return self_right(
        run(charge).body, state, gravity=g, mu_s=MU_S, mu_d=MU_D, restitution=0.2, **kw
    )


def test_the_torque_limit_is_the_servo_tables() -> None:
    servo = load_servo_table().by_role(ServoRole.RIGHTING)
    limit, speed, lo, hi = servo_torque_limit()
    assert limit == pytest.approx(STALL_TORQUE_NM * servo.max_torque)
    assert (speed, lo, hi) == (servo.max_speed, servo.min_angle, servo.max_angle)


def test_an_upright_robot_needs_no_righting_and_every_face_is_a_rest() -> None:
    faces = _faces(1.0)
    poses = [p for p, _ in faces]
    assert poses.count(RestPose.UPRIGHT) == 1
    assert RestPose.ON_SIDE in poses and RestPose.ON_BACK in poses
    up = next(s for p, s in faces if p is RestPose.UPRIGHT)
    r = _right(1.0, up)
    assert r.success and r.rolls == 0 and r.duration_s == 0.0 and r.energy_j == 0.0


def test_the_landed_rest_is_one_of_the_faces() -> None:
    r = run(1.0)
    th = float(r.tumble.state[2])
    assert any(abs(math.remainder(th - s[2], 2 * math.pi)) < 1e-3 for s in resting_faces(r.body))


def test_torque_is_the_weight_about_the_pivot_through_the_reduction() -> None:
    arm = RightingArm()
    for pose, s in _faces(0.5):
        if pose is RestPose.UPRIGHT:
            continue
        r = _right(0.5, s)
        body = run(0.5).body
        # The largest lever the COM can have about a hull vertex bounds the torque asked.
        reach = float(np.max(np.hypot(body.vertices[:, 0], body.vertices[:, 1])))
        bound = body.mass_kg * G * reach / (arm.reduction * arm.efficiency)
        assert 0.0 < r.peak_torque_nm <= bound
        if r.success:
            # Mechanical work at the servo: the COM's lifts over the pivots, through η (the
            # falls give the lift back to the ground).
            assert r.work_j > 0.0
            assert r.energy_j > r.work_j  # the motor draws more than it delivers


def test_the_work_of_one_roll_is_the_com_lift_over_the_efficiency() -> None:
    arm = RightingArm()
    for pose, s in _faces(1.0):
        if pose is RestPose.UPRIGHT:
            continue
        r = _right(1.0, s)
        if not (r.success and r.rolls == 1):
            continue
        body = run(1.0).body
        c, sn = math.cos(s[2]), math.sin(s[2])
        x = s[0] + c * body.vertices[:, 0] - sn * body.vertices[:, 1]
        z = s[1] + sn * body.vertices[:, 0] + c * body.vertices[:, 1]
        ground = np.flatnonzero(z < 1e-5)
        # The roll toward upright: about the ground vertex on the side it turns to.
        lifts = []
        for v in (ground[np.argmin(x[ground])], ground[np.argmax(x[ground])]):
            d = math.hypot(s[0] - x[v], s[1])
            lifts.append(d - s[1])  # the COM rises to straight above the pivot
        work = [body.mass_kg * G * h / arm.efficiency for h in lifts]
        assert min(abs(r.work_j - w) for w in work) < 0.01 * r.work_j
        return
    pytest.fail("no single-roll righting among the full-charge faces")


def test_a_weaker_servo_cannot_right_what_needs_more_torque() -> None:
    _, s = next((p, s) for p, s in _faces(1.0) if p is RestPose.ON_SIDE)
    full = _right(1.0, s)
    assert full.success
    weak = _right(1.0, s, torque_limit_nm=0.9 * full.peak_torque_nm)
    assert not weak.success
    assert "N*m" in weak.reason and weak.torque_limit_nm == pytest.approx(0.9 * full.peak_torque_nm)


def test_on_the_moon_the_same_pose_needs_a_sixth_of_the_torque() -> None:
    _, s = next((p, s) for p, s in _faces(1.0) if p is RestPose.ON_SIDE)
    earth = _right(1.0, s)
    moon = _right(1.0, s, g=GRAVITY["moon"])
    assert moon.success
    assert moon.peak_torque_nm == pytest.approx(
        earth.peak_torque_nm * GRAVITY["moon"] / G, rel=1e-9
    )


def test_some_poses_cannot_be_righted_and_say_why() -> None:
    results = [(p, _right(c, s)) for c in (0.5, 1.0) for p, s in _faces(c)]
    failed = [(p, r) for p, r in results if not r.success]
    assert failed, "every face of both hops is rightable: the check below says nothing"
    for p, r in failed:
        assert p is not RestPose.UPRIGHT
        assert r.reason
        assert r.com_shift_m == 0.0
    assert any(r.success for p, r in results if p is not RestPose.UPRIGHT)


def test_the_landing_reports_its_righting() -> None:
    hop = simulate_hop(params(), 1.0, G, MU_S, MU_D)
    rest = hop.rest
    assert rest is not None
    if rest.pose is RestPose.UPRIGHT:
        assert rest.righting is None
    else:
        assert rest.righting is not None
        again = _right(1.0, run(1.0).tumble.state)
        assert again == rest.righting


def test_each_roll_s_demand_is_where_a_servo_stalls() -> None:
    """Per roll begun, the sweep at its start and the torque it asks: the peak is the largest;
    a torque failure is the first roll asking more than the limit, the last one begun, and the
    arm stalls at its start. The same figures tell where a weaker servo would stall: at the
    start of the first roll asking more than it gives (the mechanics' own answer for it)."""
    torque_failures = 0
    for charge in (0.5, 1.0):
        for pose, s in _faces(charge):
            if pose is RestPose.UPRIGHT:
                continue
            full = _right(charge, s)
            assert full.roll_demand and full.roll_demand[0][0] == 0.0
            sweeps = [a for a, _ in full.roll_demand]
            assert sweeps == sorted(sweeps)
            assert full.peak_torque_nm == max(need for _, need in full.roll_demand)
            if not full.failed_by_torque:
                assert math.isnan(full.stall_sweep_rad())
            for share in (0.6, 0.8, 0.95):
                limit = share * full.peak_torque_nm
                weak = _right(charge, s, torque_limit_nm=limit)
                if not weak.failed_by_torque:
                    continue
                torque_failures += 1
                first = next(i for i, (_, need) in enumerate(weak.roll_demand) if need > limit)
                assert first == len(weak.roll_demand) - 1  # it ends the attempt
                assert weak.reason.startswith(f"roll {first + 1} needs ")
                assert weak.stall_sweep_rad() == weak.roll_demand[first][0]
                if weak.roll_demand[: first + 1] == full.roll_demand[: first + 1]:  # same way
                    assert full.stall_sweep_rad(limit) == weak.stall_sweep_rad()
    assert torque_failures >= 3, "too few torque failures: the checks above say little"


def test_a_stall_in_a_later_roll_is_past_the_sweep_of_the_rolls_before() -> None:
    """Charge 0.9 on its side with a servo of 1.4 N*m: the first roll (0.51 N*m) goes, the
    second (1.46 N*m) stalls the arm 0.44 rad into its sweep."""
    _, s = next((p, s) for p, s in _faces(0.9) if p is RestPose.ON_SIDE)
    weak = _right(0.9, s, torque_limit_nm=1.4)
    assert weak.failed_by_torque and weak.reason.startswith("roll 2 needs 1.46 N*m")
    assert weak.roll_demand[0][1] < 1.4 < weak.roll_demand[1][1]
    assert weak.stall_sweep_rad() == weak.roll_demand[1][0] == pytest.approx(0.444, abs=1e-3)
    assert weak.stall_sweep_rad(2.0) != weak.stall_sweep_rad(2.0)  # NaN: 2 N*m would push it
