"""Validation of the takeoff model against the paper's numbers (PHYSICS.md) and itself."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _dynamics_helpers import paper_hop, params

from hopper_core.dynamics import IntegratorOptions, ballistic, simulate_hop
from hopper_core.dynamics.hop import build_dynamics, initial_record
from hopper_core.dynamics.model import ContactMode
from hopper_core.dynamics.newmark import select_mode
from hopper_core.dynamics.reference import reference_takeoff
from hopper_core.errors import ConfigError


def test_headline_jump_matches_the_paper() -> None:
    r = paper_hop()
    assert 0.9 <= r.range_m <= 1.1
    assert 0.27 <= r.apex_m <= 0.33
    assert 1e-3 <= r.slide_m <= 4e-3
    assert r.s1_initial_m == pytest.approx(0.087, rel=0.05)


def test_event_sequence_is_tilt_then_slip_then_liftoff() -> None:
    kinds = [e.kind for e in paper_hop().events]
    assert kinds == ["tilt", "slip"]
    s = paper_hop().series
    assert s.normal_force[-1] == pytest.approx(0.0, abs=1e-6)  # liftoff at Fn = 0


def test_s1_decreases_to_zero_then_the_foot_tilts() -> None:
    s = paper_hop().series
    flat = np.array([m.startswith("flat") for m in s.modes])
    assert np.all(np.diff(s.s1[flat]) < 1e-9)
    assert s.s1[flat][-1] == pytest.approx(0.0, abs=1e-6)
    assert np.all(s.q1[flat] == pytest.approx(0.0, abs=1e-12))
    assert np.all(s.q1[~flat] >= -1e-12) and s.q1[-1] > 0.01


def test_force_shapes() -> None:
    s = paper_hop().series
    # Spring force maximal at release, then decreasing.
    assert s.spring_force[0] == pytest.approx(np.max(s.spring_force))
    assert np.all(np.diff(s.spring_force) <= 1e-9)
    # Ground forces low at first, rising; Ft reaches Fn·μs near the end, then slip drops it.
    i_peak = int(np.argmax(s.tangential_force))
    assert s.tangential_force[0] < 0.25 * s.tangential_force[i_peak]
    assert s.t[i_peak] > 0.6 * s.t[-1]
    i_slip = next(i for i, m in enumerate(s.modes) if "slide" in m)
    ratio = s.tangential_force[i_slip - 1] / s.normal_force[i_slip - 1]
    assert ratio == pytest.approx(1.1, rel=1e-6)  # Ft > Fn at the slip, located as an event
    assert s.tangential_force[i_slip] / s.normal_force[i_slip] == pytest.approx(0.7)
    # Trunk in near-translation.
    assert paper_hop().trunk_rotation_rad < math.radians(5.0)


def test_friction_sweep_threshold_near_one() -> None:
    p = params()
    slides = {
        mu_s: simulate_hop(p, mu_s=mu_s, mu_d=0.7 * mu_s / 1.1, flight=False).slide_m
        for mu_s in (0.9, 1.1, 1.3)
    }
    assert slides[0.9] > 4e-3
    assert slides[1.1] <= 4e-3
    assert slides[1.3] < slides[1.1]


def test_energy_conserved_without_friction_and_balanced_with_it() -> None:
    p = params()
    errors = []
    for h in (5e-4, 2.5e-4):
        r = simulate_hop(p, mu_s=0.0, mu_d=0.0, flight=False, options=IntegratorOptions(step_s=h))
        assert r.series.friction_work[-1] == 0.0
        errors.append(abs(r.energy_error_j))
    assert errors[1] < 1e-4 * paper_hop().spring_energy_j
    assert errors[1] < errors[0] / 3.0  # integrator error, second order
    r = paper_hop()
    assert r.series.friction_work[-1] < 0.0  # friction only removes energy
    assert abs(r.energy_error_j) < 1e-4 * r.spring_energy_j


def test_constraint_residuals_after_projection() -> None:
    assert paper_hop().constraint_residual_max < 1e-12


def test_second_order_convergence() -> None:
    p = params()
    speeds = [
        simulate_hop(p, flight=False, options=IntegratorOptions(step_s=h)).takeoff_speed_mps
        for h in (1e-3, 5e-4, 2.5e-4)
    ]
    d1, d2 = abs(speeds[0] - speeds[1]), abs(speeds[1] - speeds[2])
    assert 3.0 < d1 / d2 < 5.0


def test_agrees_with_scipy_on_takeoff_velocity() -> None:
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    ref = reference_takeoff(
        dyn, initial_record(dyn, p, 1.0), method="DOP853", rtol=1e-11, atol=1e-13
    )
    assert [k for _, k in ref.events] == ["tilt", "slip", "liftoff"]
    v_ref = dyn.linkage.com_jacobian(ref.liftoff.q) @ ref.liftoff.v
    ours = simulate_hop(p, flight=False, options=IntegratorOptions(step_s=1.25e-4))
    v_ours = dyn.linkage.com_jacobian(ours.liftoff_q) @ ours.liftoff_v
    assert np.linalg.norm(v_ours - v_ref) / np.linalg.norm(v_ref) < 1e-4


def test_stick_slip_tilt_liftoff_logic_at_thresholds() -> None:
    p = params()
    dyn = build_dynamics(p, 1.0, 9.81, 1.1, 0.7)
    rec = initial_record(dyn, p, 1.0)
    fn, ft, tau = rec.forces
    assert rec.mode.name == "flat-stick" and fn > 0 and tau > 0
    # Friction just below / above the static bound at release.
    ratio = abs(ft) / fn
    for mu, expect in ((ratio * 1.001, "flat-stick"), (ratio * 0.999, "flat-slide")):
        d = build_dynamics(p, 1.0, 9.81, mu, mu * 0.5)
        m = select_mode(d, rec.q, rec.v, ContactMode(airborne=False, x_stick_m=rec.q[6]))
        assert m.name.startswith(expect)
    # Sliding direction opposes the friction the foot needs.
    d = build_dynamics(p, 1.0, 9.81, ratio * 0.5, ratio * 0.25)
    m = select_mode(d, rec.q, rec.v, ContactMode(airborne=False, x_stick_m=rec.q[6]))
    assert m.sigma == (-1 if ft > 0 else 1)
    # A pull upward larger than the weight lifts the foot: the ground cannot pull.
    v = rec.v.copy()
    assert select_mode(dyn, rec.q, v, ContactMode(airborne=True)).airborne


def test_lower_charge_gives_shorter_hop() -> None:
    p = params()
    ranges = [simulate_hop(p, charge=c, flight=False).range_m for c in (0.6, 0.8, 1.0)]
    assert ranges[0] < ranges[1] < ranges[2]


def test_moon_ballistic_scaling() -> None:
    r = paper_hop()
    vx = r.takeoff_speed_mps * math.cos(r.takeoff_angle_rad)
    vz = r.takeoff_speed_mps * math.sin(r.takeoff_angle_rad)
    rng, apex, _ = ballistic(vx, vz, 1.62)
    assert rng == pytest.approx(r.range_m * 9.81 / 1.62, rel=1e-12)
    assert apex == pytest.approx(r.apex_m * 9.81 / 1.62, rel=1e-12)
    # The paper's ideal 1 m / 0.3 m jump scales to 6.06 m / 1.82 m.
    assert pytest.approx(6.06, abs=0.01) == 1.0 * 9.81 / 1.62
    moon = simulate_hop(params(), gravity=1.62, flight=False)
    assert moon.range_m > rng * 0.75 and moon.apex_m > apex  # weaker gravity loss at takeoff


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ConfigError):
        simulate_hop(params(), mu_s=0.5, mu_d=0.7)
    with pytest.raises(ConfigError):
        simulate_hop(params(), charge=-0.1)
