"""Flight with joint friction, landing over every body's outline and the tumble to rest."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from _dynamics_helpers import paper_hop, params

from hopper_core.dynamics import GRAVITY, HopResult, RestPose, simulate_hop
from hopper_core.dynamics import flight_kernel as fk
from hopper_core.dynamics.contact_model import RigidOutline, convex_hull, tumble
from hopper_core.dynamics.hop import build_dynamics
from hopper_core.dynamics.landing import (
    LandingOptions,
    LandingRun,
    OutlineTable,
    classify_rest,
    internal_kinetic_energy,
    outline_points,
    reference_acceleration,
    rigid_lock,
    simulate_landing,
)
from hopper_core.dynamics.model import ContactMode
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.errors import ConfigError
from hopper_core.params.design import load_design

G = GRAVITY["earth"]
MU_S, MU_D = 1.1, 0.7


@functools.cache
def hop(charge: float, mu_s: float = MU_S) -> HopResult:
    return simulate_hop(params(), charge, G, mu_s, mu_s * MU_D / MU_S, to_rest=False)


@functools.cache
def landing(charge: float, mu_s: float = MU_S, **opts: float) -> LandingRun:
    return simulate_landing(params(), hop(charge, mu_s), LandingOptions(righting=False, **opts))


def _box(w: float = 0.2, h: float = 0.1, m: float = 1.0) -> RigidOutline:
    v = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
    return RigidOutline(v, ("heel", "toe", "a", "a"), m, m * (w * w + h * h) / 12.0)


# ----- the outline ---------------------------------------------------------------------------
def test_outline_table_is_the_readable_outline_and_its_jacobian() -> None:
    r = paper_hop()
    run = landing(1.0)
    dyn = build_dynamics(params(), 1.0, G, MU_S, MU_D)
    table = OutlineTable(dyn.linkage, load_design())
    rng = np.random.default_rng(7)
    for q in (r.liftoff_q, run.lock_q, *run.flex_q[:: max(len(run.flex_q) // 5, 1)]):
        ref, labels = outline_points(dyn.linkage, load_design(), q)
        assert labels == table.labels
        assert np.max(np.abs(table.points(q) - ref)) < 1e-14
        k = int(rng.integers(len(labels)))
        eps = 1e-7
        num = np.column_stack(
            [
                (table.points(q + eps * e)[k] - table.points(q - eps * e)[k]) / (2 * eps)
                for e in np.eye(8)
            ]
        )
        assert np.max(np.abs(table.jacobian(q, k) - num)) < 1e-7
    # The sole is the foot's bottom: heel H and toe on the axis H → toe.
    pts = table.points(r.liftoff_q)
    assert pts[0] == pytest.approx(r.liftoff_q[6:8])
    assert math.hypot(*(pts[1] - pts[0])) == pytest.approx(params().foot_sole_length_m)


def test_convex_hull_keeps_the_extreme_points_counter_clockwise() -> None:
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0.0]], dtype=float)
    hull = convex_hull(pts)
    assert sorted(hull.tolist()) == [0, 1, 2, 3]
    ring = pts[hull]
    area = 0.5 * sum(
        ring[i, 0] * ring[(i + 1) % 4, 1] - ring[(i + 1) % 4, 0] * ring[i, 1] for i in range(4)
    )
    assert area == pytest.approx(1.0)  # positive: counter-clockwise


# ----- the flight with joint friction ------------------------------------------------------
def test_compiled_friction_flight_equals_the_numpy_reference() -> None:
    r = paper_hop()
    dyn = build_dynamics(params(), 1.0, G, MU_S, MU_D)
    link = dyn.linkage
    t = fk.FrictionTables(link)
    rng = np.random.default_rng(3)
    for tau in (0.0, 0.2, 1.0):
        v = r.liftoff_v + rng.normal(0.0, 1.0, 8) * np.r_[np.ones(6), 0.1, 0.1]
        a, p, ok = fk.accelerate(r.liftoff_q, v, dyn.packed, t.args, tau, 0.2)
        a_ref, p_ref = reference_acceleration(dyn, r.liftoff_q, v, tau, 0.2)
        assert ok
        assert np.max(np.abs(a - a_ref)) <= 1e-9 * np.max(np.abs(a_ref))
        assert p == pytest.approx(p_ref, rel=1e-12, abs=1e-12)
        assert p <= 0.0  # friction only takes energy
        # The friction keeps the constraints: C q̈ is the frictionless γ.
        a0, _ = dyn.solve(r.liftoff_q, v, ContactMode(airborne=True))
        C = link.internal_jacobian(r.liftoff_q)
        assert np.max(np.abs(C @ (a - a0))) < 1e-8
        ke = fk.internal_energy(r.liftoff_q, v, t.args)
        assert ke == pytest.approx(internal_kinetic_energy(dyn, r.liftoff_q, v), rel=1e-10)


def test_joint_friction_takes_exactly_the_energy_it_works() -> None:
    run = landing(1.0)
    assert run.lock_reason == "locked" and run.scuffs == 0
    assert run.scuff_loss_j == 0.0
    lost = run.rest.energy_liftoff_j - run.energy_lock_before_j
    assert run.friction_work_j > 0.5  # it does damp the legs
    assert abs(lost - run.friction_work_j) < 1e-5 * run.rest.energy_liftoff_j


def test_frictionless_flight_conserves_energy_and_the_step_converges() -> None:
    r = hop(1.0)
    e = []
    for h in (4e-4, 2e-4, 1e-4):
        run = simulate_landing(
            params(),
            r,
            LandingOptions(joint_friction_nm=0.0, flight_step_s=h, righting=False),
        )
        assert run.friction_work_j == 0.0
        assert run.scuff_loss_j >= 0.0  # a strike on the way up only takes energy
        e.append(abs(run.energy_lock_before_j + run.scuff_loss_j - run.rest.energy_liftoff_j))
    assert e[-1] < 1e-6 * r.spring_energy_j
    # It falls with the step: at least second order over two halvings (RK4 between the
    # strikes; the scuff's location, to 1 ns, and the singular passes cost some of the 16x).
    assert e[0] > e[1] > e[2]
    assert e[0] > 16.0 * e[2]


def test_the_legs_lock_with_the_momenta_they_had_and_lose_energy() -> None:
    r = paper_hop()
    dyn = build_dynamics(params(), 1.0, G, MU_S, MU_D)
    link = dyn.linkage
    q, v = r.liftoff_q, r.liftoff_v
    body, state, _ = rigid_lock(dyn, q, v, load_design())
    vcom = link.com_jacobian(q) @ v
    assert state[3:5] == pytest.approx(vcom, abs=1e-12)
    assert state[:2] == pytest.approx(link.com(q), abs=1e-12)
    # Angular momentum about the COM: the bodies' before, the rigid body's after.
    com = link.com(q)
    Jx, Jz = link.body_jacobians(q)
    pts = link.points(q)
    h = float(link.inertia @ v[:6])
    for i in range(6):
        rr = pts[f"com{i + 1}"] - com
        h += float(link.mass[i] * (rr[0] * (Jz[i] @ v) - rr[1] * (Jx[i] @ v)))
    assert body.inertia_kgm2 * state[5] == pytest.approx(h, rel=1e-12)
    ke_before = dyn.energy(q, v)[0]
    ke_after = 0.5 * body.mass_kg * (state[3] ** 2 + state[4] ** 2)
    ke_after += 0.5 * body.inertia_kgm2 * state[5] ** 2
    assert ke_after < ke_before
    assert ke_before - ke_after == pytest.approx(internal_kinetic_energy(dyn, q, v), rel=1e-10)


def test_joint_friction_fit_rule_locks_the_full_hop_in_the_first_half_of_its_flight() -> None:
    # The packaged value is the smallest multiple of 0.05 N*m that does (LandingOptions).
    default = LandingOptions().joint_friction_nm
    weaker = landing(1.0, joint_friction_nm=default - 0.05)
    fitted = landing(1.0)
    for run, inside in ((fitted, True), (weaker, False)):
        t_lift = hop(1.0).takeoff_duration_s
        half = t_lift + 0.5 * (run.rest.touchdown_time_s - t_lift)
        assert (run.lock_reason == "locked" and run.rest.lock_time_s <= half) is inside


# ----- the contact model ---------------------------------------------------------------------
def test_a_dropped_box_rebounds_to_e_squared_of_its_height() -> None:
    box = _box()
    e, h0 = 0.3, 0.2
    run = tumble(
        box,
        np.array([0.0, 0.05 + h0, 0.0, 0.0, 0.0, 0.0]),
        gravity=G,
        mu_s=MU_S,
        mu_d=MU_D,
        restitution=e,
        step_s=1e-4,
        record_every=1,
    )
    assert run.at_rest and run.lowest_z_m >= -1e-12
    traj = run.traj
    after = traj[traj[:, 0] > run.touchdown_t_s + 0.01]
    apex = float(after[: int(0.2 / 1e-4), 2].max()) - 0.05
    assert apex == pytest.approx(e * e * h0, rel=0.02)
    assert run.bounces >= 2
    assert run.energy_end_j == pytest.approx(box.mass_kg * G * 0.05, rel=1e-9)


def test_a_sliding_box_stops_after_v_squared_over_two_mu_d_g() -> None:
    box = _box()
    v0 = 1.5
    run = tumble(
        box,
        np.array([0.0, 0.05, 0.0, v0, 0.0, 0.0]),
        gravity=G,
        mu_s=MU_S,
        mu_d=MU_D,
        restitution=0.2,
        step_s=1e-4,
    )
    assert run.at_rest
    assert run.state[0] == pytest.approx(v0 * v0 / (2 * MU_D * G), rel=0.01)
    assert abs(run.state[2]) < 1e-6  # it slid, it did not tip
    # The work of friction is all the kinetic energy.
    assert run.energy_start_j - run.energy_end_j == pytest.approx(0.5 * v0 * v0, rel=1e-9)


def test_static_friction_holds_a_box_that_dynamic_friction_would_not() -> None:
    # A tilted box leaning on one corner stays put only while |Ft| <= mu_s Fn at that corner.
    box = _box(0.05, 0.4)
    start = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    c, s = math.cos(0.1), math.sin(0.1)
    start[1] = -min(s * vx + c * vz for vx, vz in box.vertices)
    low = tumble(box, start, gravity=G, mu_s=0.05, mu_d=0.04, restitution=0.0)
    high = tumble(box, start, gravity=G, mu_s=1.5, mu_d=1.0, restitution=0.0)
    # With little friction the foot of the box slides out as it falls; with much it pivots.
    assert abs(low.state[0] - start[0]) > abs(high.state[0] - start[0]) + 0.01


def test_contacts_never_create_energy_or_let_a_point_below_the_ground() -> None:
    for c in (0.3, 0.6, 1.0):
        for mu in (0.5, 1.2):
            run = landing(c, mu)
            rest = run.rest
            assert rest.at_rest
            assert rest.lowest_z_m >= -1e-12
            assert rest.energy_created_j < 1e-9
            assert rest.dissipated_contact_j > 0.0 and rest.dissipated_joint_j >= 0.0
            # The whole account: what was there at liftoff is dissipated or left at rest.
            balance = rest.energy_liftoff_j - run.energy_rest_j
            spent = rest.dissipated_joint_j + rest.dissipated_contact_j
            assert abs(balance - spent) < 1e-4 * rest.energy_liftoff_j
            # The flexible flight stayed above the ground too.
            table = OutlineTable(build_dynamics(params(), c, G, mu, mu).linkage, load_design())
            assert min(float(table.points(q)[:, 1].min()) for q in run.flex_q) >= -1e-12


def test_the_robot_rests_on_a_face_with_its_com_over_the_support() -> None:
    for c in (0.3, 0.6, 1.0):
        run = landing(c)
        b, s = run.body, run.tumble.state
        cth, sth = math.cos(s[2]), math.sin(s[2])
        x = s[0] + cth * b.vertices[:, 0] - sth * b.vertices[:, 1]
        z = s[1] + sth * b.vertices[:, 0] + cth * b.vertices[:, 1]
        ground = x[z < 1e-5]
        assert len(ground) >= 2
        assert ground.min() - 1e-9 <= s[0] <= ground.max() + 1e-9
        assert np.linalg.norm(s[3:5]) < 1e-3 and abs(s[5]) < 0.05


def test_the_tumble_converges_in_its_step() -> None:
    run = landing(1.0)
    xs = []
    poses = set()
    for h in (1e-3, 5e-4, 2.5e-4, 1.25e-4):
        t = tumble(
            run.body, run.lock_state, gravity=G, mu_s=MU_S, mu_d=MU_D, restitution=0.2, step_s=h
        )
        assert t.at_rest
        xs.append(float(t.state[0]))
        poses.add(classify_rest(run.body, t.state, float(run.lock_q[0])))
    assert len(poses) == 1
    d = np.abs(np.diff(xs))
    assert d[-1] < 5e-4 and d[-1] < d[0]


def test_the_rest_converges_in_every_step_of_the_chain() -> None:
    """Takeoff (with its toe pivot), flexible flight and tumble: halving the takeoff's step and
    the landing's two steps moves the rest point by under a millimetre, in the same pose and
    first touching with the same body, at part and full charge."""
    for c in (0.3, 0.6, 1.0):
        ends = []
        for takeoff_step in (2.5e-4, 1.25e-4):
            r = simulate_hop(
                params(), c, G, MU_S, MU_D, IntegratorOptions(step_s=takeoff_step), to_rest=False
            )
            for scale in (1.0, 0.5):
                opts = LandingOptions(
                    flight_step_s=scale * LandingOptions().flight_step_s,
                    contact_step_s=scale * LandingOptions().contact_step_s,
                    righting=False,
                )
                rest = simulate_landing(params(), r, opts).rest
                assert rest.at_rest
                ends.append((rest.pose, rest.touchdown_body, rest.rest_x_m, rest.touchdown_x_m))
        assert len({(pose, body) for pose, body, _, _ in ends}) == 1, (c, ends)
        for k in (2, 3):
            spread = max(e[k] for e in ends) - min(e[k] for e in ends)
            assert spread < 1e-3, (c, k, ends)


def test_rest_pose_classification() -> None:
    run = landing(1.0)
    b = run.body
    heel = b.vertices[b.labels.index("heel")]
    toe = b.vertices[b.labels.index("toe")]
    th = -math.atan2(toe[1] - heel[1], toe[0] - heel[0])
    up = np.array([0.0, 0.0, th, 0.0, 0.0, 0.0])
    c, s = math.cos(th), math.sin(th)
    up[1] = -min(s * vx + c * vz for vx, vz in b.vertices)
    assert classify_rest(b, up, float(run.lock_q[0])) is RestPose.UPRIGHT
    for turn, pose in ((-1.2, RestPose.ON_SIDE), (1.2, RestPose.ON_BACK), (3.0, RestPose.ON_BACK)):
        st = up.copy()
        st[2] += turn
        c, s = math.cos(st[2]), math.sin(st[2])
        st[1] = -min(s * vx + c * vz for vx, vz in b.vertices)
        assert classify_rest(b, st, float(run.lock_q[0])) is pose


def test_simulate_hop_carries_the_rest_and_its_timeline() -> None:
    r = paper_hop()
    rest = r.rest
    assert rest is not None and isinstance(rest.pose, RestPose)
    assert r.takeoff_duration_s < rest.lock_time_s <= rest.touchdown_time_s < rest.rest_time_s
    # Lands about where the ballistic COM does, and tumbles on from there.
    assert abs(rest.rest_x_m - r.range_m) < 0.5 * r.range_m
    assert rest.yaw_rad == 0.0
    assert rest.touchdown_body in {"heel", "toe", "foot", "shank", "thigh", "trunk", "bar5", "bar6"}
    # A pure function of its inputs.
    again = simulate_landing(params(), hop(1.0), LandingOptions())
    assert again.rest == rest


def test_landing_options_are_checked() -> None:
    with pytest.raises(ConfigError, match="restitution"):
        LandingOptions(restitution=1.0)
    with pytest.raises(ConfigError, match="joint friction"):
        LandingOptions(joint_friction_nm=-0.1)
    with pytest.raises(ConfigError, match="flight_step_s"):
        LandingOptions(flight_step_s=0.0)


def test_lower_gravity_lands_farther_and_lower_charge_nearer() -> None:
    moon = simulate_hop(params(), 1.0, GRAVITY["moon"], MU_S, MU_D)
    assert moon.rest is not None and moon.rest.at_rest
    assert moon.rest.touchdown_x_m > 3.0 * paper_hop().rest.touchdown_x_m  # type: ignore[union-attr]
    assert landing(0.3).rest.touchdown_x_m < landing(1.0).rest.touchdown_x_m


def test_the_study_tables_and_figures(tmp_path: Path) -> None:
    from hopper_core.dynamics import landing_study
    from hopper_core.dynamics.rest_plan import RestPoint, RestTable

    points = landing_study.sweep(params(), charges=(0.5, 1.0), frictions=(1.1,))
    assert [p.charge for p in points] == [0.5, 1.0]
    assert all(p.pose is not None and p.mu_d == pytest.approx(0.7) for p in points)
    full = points[-1]
    assert full.rest_x_m == pytest.approx(paper_hop().rest.rest_x_m)  # type: ignore[union-attr]
    # The toe stance shows in the table: at half charge it carries the hop, at full it is none.
    assert points[0].stance_s > 0.005 and full.stance_s == 0.0
    table = landing_study.sweep_table(points).splitlines()
    assert len(table) == 2 + len(points)
    # The grid's table and figure from given points (the model's table is test_rest_plan's).
    grid = RestTable(
        G,
        MU_S,
        MU_D,
        (
            RestPoint(0.8, 0.9, RestPose.ON_BACK, "trunk", True, 1.1),
            RestPoint(0.9, 1.0, RestPose.ON_BACK, "trunk", True, 1.2),
            RestPoint(1.0, 1.2, RestPose.ON_SIDE, "toe", False, math.nan),
        ),
    )
    old = landing_study.without_toe_stance(params(), [1.0], G, MU_S, MU_D)
    assert old == [landing(1.0).rest.rest_x_m]  # no stance at full charge: the same rest
    lines = landing_study.grid_table(grid, [0.0, 0.0, 0.0]).splitlines()
    assert len(lines) == 2 + len(grid.points)
    assert lines[2].endswith("| 1.100 | yes | 0.000 |") and "**no**" in lines[4]
    paths = landing_study.write_figures(
        points, landing(1.0), tmp_path, grid, [0.0] * len(grid.points), (hop(0.3), landing(0.3))
    )
    assert [p.name for p in paths] == [
        "landing_points.png",
        "rest_pose_map.png",
        "righting.png",
        "tumble_full_charge.png",
        "rest_vs_charge.png",
        "toe_stance.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_the_report_carries_the_rest_only_when_there_is_one() -> None:
    with_rest = paper_hop().report()
    assert with_rest["rest_pose"] == paper_hop().rest.pose.value  # type: ignore[union-attr]
    assert with_rest["rest_x_m"] == paper_hop().rest.rest_x_m  # type: ignore[union-attr]
    without = hop(1.0).report()
    assert not any(k.startswith(("rest_", "righting_")) for k in without)
    assert {k: v for k, v in with_rest.items() if k in without} == without
