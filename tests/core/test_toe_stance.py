"""The stance on the toe: where the takeoff's centre of pressure passes the toe, the foot
pivots on it (a unilateral contact with Coulomb friction) until the toe leaves the ground."""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from _dynamics_helpers import params

from hopper_core.dynamics import GRAVITY, HopResult, simulate_hop
from hopper_core.dynamics import flight_kernel as fk
from hopper_core.dynamics.hop import build_dynamics, simulate_takeoff
from hopper_core.dynamics.landing import (
    LandingOptions,
    LandingRun,
    OutlineTable,
    simulate_landing,
)
from hopper_core.dynamics.model import ContactMode, HopperDynamics
from hopper_core.dynamics.newmark import IntegratorOptions
from hopper_core.dynamics.toe_stance import (
    _Free,
    _Mode,
    _Point,
    contact_acceleration,
    contact_acceleration_numpy,
    run_stance,
    toe_takeover,
)
from hopper_core.params.design import load_design

#: The flat-foot-only takeoff: these tests are of the landing's takeover of it.
FLAT_ONLY = IntegratorOptions(toe_pivot=False)
G = GRAVITY["earth"]
MU_S, MU_D = 1.1, 0.7


@functools.cache
def hop(charge: float) -> HopResult:
    return simulate_hop(params(), charge, G, MU_S, MU_D, FLAT_ONLY, to_rest=False)


@functools.cache
def landing(charge: float, **opts: Any) -> LandingRun:
    return simulate_landing(params(), hop(charge), replace(LandingOptions(righting=False), **opts))


def _tables(charge: float) -> tuple[HopperDynamics, fk.FrictionTables, OutlineTable]:
    dyn = build_dynamics(params(), charge, G, MU_S, MU_D)
    link = dyn.linkage
    tables = fk.FrictionTables(link)
    return dyn, tables, OutlineTable(link, load_design())


def test_a_contact_at_the_heel_is_the_takeoff_models_tilting_heel() -> None:
    # The stance's contact rows on outline point 0 (the heel H) are the takeoff model's
    # tilt mode (zH = 0, xH held or sliding, the foot free): same q̈, same Fn and Ft.
    dyn, tables, outline = _tables(0.6)
    free = _Free(dyn, tables, 0.0, 0.2)
    heel = _Point(outline.amp[0], outline.phase[0])
    rec = simulate_takeoff(params(), 0.6, G, MU_S, MU_D, FLAT_ONLY)[2]
    for i in np.linspace(0, len(rec.t) - 1, 4).astype(int):
        q, v = rec.q[i], rec.v[i]
        for stick, sigma in ((True, 0), (False, 1), (False, -1)):
            mode = ContactMode(airborne=False, flat=False, stick=stick, sigma=sigma)
            a_ref, f_ref = dyn.solve(q, v, mode)
            a, fn, ft, _ = contact_acceleration_numpy(
                free, heel, _Mode(stick, sigma, float(q[6])), MU_D, q, v
            )
            assert np.max(np.abs(a - a_ref)) <= 1e-9 * max(1.0, float(np.max(np.abs(a_ref))))
            assert fn == pytest.approx(f_ref[0], rel=1e-9, abs=1e-9)
            assert ft == pytest.approx(f_ref[1], rel=1e-9, abs=1e-9)


def test_compiled_contact_equals_its_numpy_form() -> None:
    dyn, tables, outline = _tables(0.3)
    rng = np.random.default_rng(11)
    st = landing(0.3).stances[0]
    for tau in (0.0, 0.2):
        free = _Free(dyn, tables, tau, 0.2)
        for corner in (outline.labels.index("toe"), 0, 7):
            point = _Point(outline.amp[corner], outline.phase[corner])
            q = st.qs[len(st.qs) // 2]
            v = rng.normal(0.0, 1.0, 8)
            for mode in (_Mode(True, 0, 0.0), _Mode(False, 1, 0.0), _Mode(False, -1, 0.0)):
                a, fn, ft, p = contact_acceleration(free, point, mode, MU_D, q, v)
                a_r, fn_r, ft_r, p_r = contact_acceleration_numpy(free, point, mode, MU_D, q, v)
                assert np.max(np.abs(a - a_r)) <= 1e-10 * max(1.0, float(np.max(np.abs(a_r))))
                assert (fn, ft, p) == pytest.approx((fn_r, ft_r, p_r), rel=1e-10, abs=1e-10)


def test_the_toe_takes_the_stance_over_where_the_centre_of_pressure_reaches_it() -> None:
    sole = params().foot_sole_length_m
    low = hop(0.3)
    dyn = build_dynamics(params(), 0.3, G, MU_S, MU_D)
    rec = simulate_takeoff(params(), 0.3, G, MU_S, MU_D, FLAT_ONLY)[2]
    over = toe_takeover(dyn, rec.t, rec.q, rec.v, rec.forces, rec.modes, sole)
    assert over is not None
    # The takeoff model's flat foot would have pressed the ground far beyond its toe.
    assert over.s1_max_m > 10.0 * sole
    assert 0.0 < over.t_s < low.takeoff_duration_s
    # At the takeover the flat foot's centre of pressure is at the toe (to the interpolation).
    _, f = dyn.solve(over.q, over.v, ContactMode(airborne=False, x_stick_m=float(over.q[6])))
    assert f[2] / f[0] == pytest.approx(sole, rel=2e-3)
    # The toe takes the foot's load over as it is (the takeover stance has the takeoff
    # model's frictionless joints): the same Fn and Ft at the switch.
    st = landing(0.3).stances[0]
    assert st.t0 == over.t_s
    # (To 1e-4 of the load: the crossing is interpolated between the takeoff's steps.)
    assert (st.fn[0], st.ft[0]) == pytest.approx((f[0], f[1]), abs=1e-4 * f[0])
    # With the flight's joint friction the toe's load would have jumped (by 9 N at 0.3).
    dyn_t, tables, outline = _tables(0.3)
    toe = outline.labels.index("toe")
    point = _Point(outline.amp[toe], outline.phase[toe])
    rubbing = _Free(dyn_t, tables, LandingOptions().joint_friction_nm, 0.2)
    mode = _Mode(True, 0, float(point.xz(over.q)[0]))
    fn_rub = contact_acceleration(rubbing, point, mode, MU_D, over.q, over.v)[1]
    assert abs(fn_rub - f[0]) > 5.0
    # The paper's hop (full charge): s1 falls to 0 and the foot tilts about the heel; no
    # takeover, and its landing is the one without the toe stance.
    rec1 = simulate_takeoff(params(), 1.0, G, MU_S, MU_D, FLAT_ONLY)[2]
    dyn1 = build_dynamics(params(), 1.0, G, MU_S, MU_D)
    assert toe_takeover(dyn1, rec1.t, rec1.q, rec1.v, rec1.forces, rec1.modes, sole) is None
    assert landing(1.0).stances == ()
    assert landing(1.0).rest == landing(1.0, toe_stance=False).rest


def test_the_toe_stance_is_a_unilateral_contact_inside_its_friction_cone() -> None:
    run = landing(0.3)
    assert run.stances and run.lock_reason == "locked" and run.scuffs == 0
    st = run.stances[0]
    _, _, outline = _tables(0.3)
    toe = outline.labels.index("toe")
    assert st.corner == toe and st.reason == "toe_off"
    # The toe stays on the ground (to round-off) while every other point stays above it.
    pts = np.array([outline.points(q) for q in st.qs])
    assert np.max(np.abs(pts[:, toe, 1])) < 1e-12
    assert np.delete(pts[:, :, 1], toe, axis=1).min() >= -1e-12
    # It pushes, never pulls, within the friction cone, and leaves when its push is gone.
    # (The last sample is the toe-off and a slip's sample is 1 ns past the saturation: each
    # event is located to 1 ns.)
    fn, ft = st.fn[1:-1], st.ft[1:-1]
    assert fn.min() > 0.0 and fn.max() > 20.0
    assert np.all(np.abs(ft) <= MU_S * fn * (1.0 + 1e-5))
    assert np.any(np.abs(ft) > 0.999 * MU_S * fn)  # it does saturate: the toe slips
    assert abs(st.fn[-1]) < 1e-5 * fn.max()
    # It ends before the flexible flight starts, after the takeoff model's own liftoff.
    assert st.t > hop(0.3).takeoff_duration_s
    assert run.flex_t[0] == pytest.approx(st.t0)


def test_the_stance_creates_no_energy_and_its_losses_are_its_friction() -> None:
    dyn, tables, outline = _tables(0.3)
    start_q = landing(0.3).stances[0].qs[0]
    toe = outline.labels.index("toe")
    rec = simulate_takeoff(params(), 0.3, G, MU_S, MU_D, FLAT_ONLY)[2]
    over = toe_takeover(
        dyn,
        rec.t,
        rec.q,
        rec.v,
        rec.forces,
        rec.modes,
        params().foot_sole_length_m,
    )
    assert over is not None and np.allclose(over.q, start_q)

    def energy(q: np.ndarray, v: np.ndarray) -> float:
        return float(sum(dyn.energy(q, v)))

    e0 = energy(over.q, over.v)
    for tau in (0.0, 0.2):
        st = run_stance(
            dyn,
            tables,
            outline.amp,
            outline.phase,
            toe,
            over.t_s,
            over.q,
            over.v,
            tau,
            0.2,
            2e-4,
        )
        lost = e0 - energy(st.q, st.v)
        assert lost >= -1e-9  # nothing is created
        # What is lost is the joints' and the sliding toe's friction work, nothing else.
        assert lost == pytest.approx(st.joint_work_j + st.slide_work_j, abs=2e-5 * e0)
        if tau == 0.0:
            assert st.joint_work_j == 0.0


def test_the_toe_stance_converges_in_its_step() -> None:
    offs, rests, poses = [], [], set()
    for h in (4e-4, 2e-4, 1e-4):
        run = landing(0.3, flight_step_s=h)
        st = run.stances[0]
        offs.append(np.concatenate([[st.t], st.q]))
        rests.append(run.rest.rest_x_m)
        poses.add(run.rest.pose)
    d1 = np.max(np.abs(offs[0] - offs[1]))
    d2 = np.max(np.abs(offs[1] - offs[2]))
    assert d2 < 1e-6 and d2 < d1
    assert abs(rests[1] - rests[2]) < 2e-3 and len(poses) == 1  # the same pose at every step


def test_with_the_toe_stance_no_low_hop_ends_behind_its_release() -> None:
    # Session 9's model (no stance) rested 0.145 m behind the release at charge 0.3; with the
    # stance the rest is ahead and rises with the charge over 0.1-0.5 (docs/dynamics.md).
    assert landing(0.3, toe_stance=False).rest.rest_x_m < -0.1
    rests = [landing(c).rest.rest_x_m for c in (0.1, 0.3, 0.5)]
    assert 0.0 < rests[0] < rests[1] < rests[2]
    # Still a backward tumble: the legs lock pitching backward (counter-clockwise).
    assert landing(0.3).lock_state[5] > 5.0 > -landing(1.0).lock_state[5] > 0.0
