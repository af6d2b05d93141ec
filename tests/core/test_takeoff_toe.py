"""The takeoff's toe pivot: where the flat foot's centre of pressure reaches the toe, the foot
pivots on its toe and the liftoff is the toe-off (hop.simulate_takeoff, toe_stance.run_stance)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from _dynamics_helpers import FLAT_ONLY, MU_D, MU_S, G, params

from hopper_core.dynamics.hop import build_dynamics, simulate_hop, simulate_takeoff
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.dynamics.result import HopResult
from hopper_core.mechanism.linkage import ROW_TOE


@functools.cache
def hop(charge: float, step_s: float = 2.5e-4, toe_pivot: bool = True) -> HopResult:
    opts = IntegratorOptions(step_s=step_s, toe_pivot=toe_pivot)
    return simulate_hop(params(), charge, G, MU_S, MU_D, opts, flight=False)


def test_the_full_charge_never_reaches_the_toe_and_is_the_papers_hop_unchanged() -> None:
    new, old = hop(1.0), hop(1.0, toe_pivot=False)
    assert "toe" not in [e.kind for e in new.events]
    assert not any(m.startswith("toe") for m in new.series.modes)
    # Bit for bit the model without the toe pivot: the event is monitored but never crosses.
    assert new.range_m == old.range_m and new.takeoff_duration_s == old.takeoff_duration_s
    assert np.array_equal(new.liftoff_q, old.liftoff_q)
    assert np.array_equal(new.liftoff_v, old.liftoff_v)
    assert new.slide_m == old.slide_m
    # The centre of pressure stays on the sole, and the foot tilts about the heel.
    assert new.series.s1.max() < params().foot_sole_length_m
    assert "tilt" in [e.kind for e in new.events]
    assert new.toe_pivot_s == 0.0


@pytest.mark.parametrize("charge", [0.3, 0.7])
def test_up_to_the_switch_the_stance_is_the_flat_foots_exactly(charge: float) -> None:
    _, _, new = simulate_takeoff(params(), charge, G, MU_S, MU_D)
    _, _, old = simulate_takeoff(params(), charge, G, MU_S, MU_D, FLAT_ONLY)
    toe = [e for e in new.events if e.kind == "toe"]
    assert len(toe) == 1 and toe[0].before.startswith("flat")
    t_toe = toe[0].t
    n = int(np.searchsorted(new.t, t_toe))  # the rows before the located event
    assert n > 10
    assert np.array_equal(new.t[:n], old.t[:n])
    assert np.array_equal(new.q[:n], old.q[:n]) and np.array_equal(new.v[:n], old.v[:n])
    assert np.array_equal(new.forces[:n], old.forces[:n])
    # The earlier model held the foot flat past the toe and lifted off from there.
    sole = params().foot_sole_length_m
    fo = old.forces
    s1_old = fo[fo[:, 0] > 0.0, 2] / fo[fo[:, 0] > 0.0, 0]
    assert s1_old.max() > 1.05 * sole
    # At the located switch the flat foot's centre of pressure is at the toe.
    fn, _, tau = new.forces[n]
    assert new.t[n] == t_toe
    assert tau / fn == pytest.approx(sole, rel=1e-9)


@pytest.mark.parametrize("charge", [0.1, 0.3, 0.7, 0.76, 0.82])
def test_the_toe_pivot_is_a_unilateral_contact_in_its_cone_and_ends_at_toe_off(
    charge: float,
) -> None:
    res = hop(charge)
    s = res.series
    on_toe = np.array([m.startswith("toe") for m in s.modes])
    assert on_toe.sum() > 10 and on_toe[-1]  # it lifts off from the toe
    first_on_toe = s.t[-1] - s.t[np.argmax(on_toe)]  # the switch's own row may be the flat one
    assert first_on_toe <= res.toe_pivot_s <= first_on_toe + 2.5e-4
    assert res.takeoff_duration_s > hop(charge, toe_pivot=False).takeoff_duration_s
    link_pts = s.poses[on_toe]
    amp, phase = _toe_row(charge)
    toe_z = link_pts[:, 7] + (amp * np.sin(link_pts[:, :6] + phase)).sum(axis=1)
    assert np.max(np.abs(toe_z)) < 1e-12  # the toe stays on the ground
    assert link_pts[1:, 7].min() > 0.0  # the heel H above it: the foot has rotated heel-up
    assert np.all(s.q1[on_toe][1:] < 0.0)
    fn, ft = s.normal_force[on_toe], s.tangential_force[on_toe]
    assert fn[:-1].min() > 0.0  # pushes, never pulls
    assert np.all(np.abs(ft[:-1]) <= MU_S * fn[:-1] * (1.0 + 1e-5))
    assert abs(fn[-1]) < 1e-5 * fn.max()  # the toe-off: its push is gone
    # The centre of pressure never passes the toe (it is the toe while the foot pivots).
    sole = params().foot_sole_length_m
    assert s.s1.max() <= sole * (1.0 + 1e-9)
    # The contact point moves continuously through the switch; the slide is the toe's own.
    assert s.contact_x is not None
    assert np.max(np.abs(np.diff(s.contact_x))) < 5e-4  # 2 m/s over a step: no 0.16 m jump
    assert res.slide_m < 4e-3


def _toe_row(charge: float) -> tuple[np.ndarray, np.ndarray]:
    link = build_dynamics(params(), charge, G, MU_S, MU_D).linkage
    return link.amp[ROW_TOE, :6], link.phase[ROW_TOE, :6]


@pytest.mark.parametrize("charge", [0.3, 0.7])
def test_the_toe_pivot_converges_in_the_step_and_its_energy_balance_closes(charge: float) -> None:
    coarse, fine, finer = (hop(charge, h) for h in (5e-4, 2.5e-4, 1.25e-4))
    d1 = abs(coarse.range_m - fine.range_m)
    d2 = abs(fine.range_m - finer.range_m)
    assert d2 < 0.35 * d1  # second order (the ratio is ~4)
    assert d2 < 1e-4
    # Spring + gravity + kinetic energy change equals the friction work (which is dissipative),
    # to an error that converges with the step: none is created.
    for r in (coarse, fine, finer):
        assert r.series.friction_work[-1] < 0.0
    e = [abs(r.energy_error_j) for r in (coarse, fine, finer)]
    assert e[2] < 0.35 * e[1] < 0.35 * 0.35 * e[0] or e[2] < 1e-6
    assert e[1] < 2e-4


def test_low_charges_hop_forward_with_the_toe_pivot() -> None:
    # The flat foot held past its toe sent the low hops backward (range < 0 up to ~0.25).
    for c in (0.1, 0.2):
        assert hop(c, toe_pivot=False).range_m < 0.0
        assert hop(c).range_m > 0.0
    assert hop(0.1).range_m < hop(0.3).range_m < hop(0.5).range_m < hop(0.7).range_m


def test_a_mode_change_that_puts_the_pressure_past_the_toe_pivots_at_once() -> None:
    # At 0.76 the heel re-sticks with the flat foot's centre of pressure already past the toe
    # (the sticking friction moves it there at once): no crossing for the event, a pivot still.
    res = hop(0.76)
    kinds = [e.kind for e in res.events]
    i = kinds.index("toe")
    assert kinds[i - 1] == "stick" and res.events[i - 1].t == res.events[i].t
    assert res.series.s1.max() <= params().foot_sole_length_m * (1.0 + 1e-9)


def test_no_charge_presses_the_ground_beyond_the_toe() -> None:
    sole = params().foot_sole_length_m
    for c in np.round(np.arange(0.05, 1.0001, 0.05), 2):
        s1 = simulate_takeoff(params(), float(c), G, MU_S, MU_D)[2].forces
        on = s1[:, 0] > 0.0
        assert np.all(s1[on, 2] <= sole * s1[on, 0] * (1.0 + 1e-9) + 1e-12), c


@pytest.mark.parametrize("gravity", [9.81, 1.62, 3.71])
def test_no_full_charge_pivots_on_its_toe_at_any_friction(gravity: float) -> None:
    # The friction sweep (paper §4.2) and the other bodies' gravity: the paper's takeoff.
    for mu_s in (0.5, 0.8, 1.0, 1.1, 1.3):
        mu_d = mu_s * MU_D / MU_S
        new = simulate_hop(params(), 1.0, gravity, mu_s, mu_d, flight=False)
        old = simulate_hop(params(), 1.0, gravity, mu_s, mu_d, FLAT_ONLY, flight=False)
        assert new.toe_pivot_s == 0.0 and "toe" not in [e.kind for e in new.events]
        assert new.range_m == old.range_m and new.slide_m == old.slide_m
