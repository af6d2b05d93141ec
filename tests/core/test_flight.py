from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from _dynamics_helpers import paper_hop, params

from hopper_core.dynamics import ballistic, simulate_hop
from hopper_core.dynamics.hop import MAX_SCUFFS


def test_flight_com_follows_the_closed_form_ballistic() -> None:
    r = paper_hop()
    land = r.landing
    assert land is not None
    # Up to the first strike on the way up (a scuff, if any) the COM is the takeoff's ballistic.
    first = land.scuff_times_s[0] if land.scuffs else land.touchdown_time_s
    seg = land.flight_t <= first
    t = land.flight_t[seg] - land.flight_t[0]
    com = land.flight_com[seg]
    v0 = np.array(
        [
            r.takeoff_speed_mps * np.cos(r.takeoff_angle_rad),
            r.takeoff_speed_mps * np.sin(r.takeoff_angle_rad),
        ]
    )
    exact = com[0] + np.outer(t, v0) + np.outer(0.5 * t * t, [0.0, -r.gravity_mps2])
    assert np.max(np.abs(com - exact)) < 1e-6
    rng, apex, _ = ballistic(v0[0], v0[1], r.gravity_mps2)
    assert rng == pytest.approx(r.range_m)
    if not land.scuffs:
        assert np.max(com[:, 1]) - com[0, 1] == pytest.approx(apex, abs=1e-4)
    # Between strikes it is ballistic too: x linear, z a parabola of curvature -g/2.
    edges = (land.flight_t[0], *land.scuff_times_s, land.touchdown_time_s)
    for a, b in itertools.pairwise(edges):
        inside = (land.flight_t > a) & (land.flight_t < b)
        if inside.sum() < 10:
            continue
        ts = land.flight_t[inside] - a
        cz = np.polyfit(ts, land.flight_com[inside, 1], 2)
        cx = np.polyfit(ts, land.flight_com[inside, 0], 2)
        assert cz[0] == pytest.approx(-0.5 * r.gravity_mps2, rel=1e-6), (a, b)
        assert abs(cx[0]) < 1e-6, (a, b)


def test_touchdown_and_rest_state() -> None:
    r = paper_hop()
    land = r.landing
    assert land is not None
    assert land.contact in {"heel", "toe"}
    assert land.impact_normal_ns > 0.0
    assert land.touchdown_time_s > r.takeoff_duration_s
    # The foot lands near where the COM comes back down, roughly one range ahead.
    assert 0.6 * r.range_m < r.landing_x_m < 1.4 * r.range_m
    assert r.landed_upright == land.upright
    assert land.upright == (land.tip_margin_j <= 0.0)


def test_a_strike_on_the_way_up_is_a_scuff_not_the_landing() -> None:
    """The legs swing at liftoff: at charges near 0.9 the toe strikes again a few ms later with
    the COM rising. That strike is not the landing (it once put a 0.84 m hop 0.15 m ahead)."""
    hops = [simulate_hop(params(), c) for c in (0.8, 0.85, 0.875, 0.9, 0.925, 0.95)]
    assert any(h.landing is not None and h.landing.scuffs > 0 for h in hops)  # the path is run
    for h in hops:
        land = h.landing
        assert land is not None
        if land.contact == "unresolved":  # the toe kept pressing in: unknown, and said so
            assert math.isnan(h.landing_x_m) and math.isnan(land.tip_margin_j)
            assert not h.landed_upright and land.scuffs > MAX_SCUFFS
            continue
        # The landing is a strike with the COM coming down, about one range ahead.
        vz_end = np.diff(land.flight_com[-3:, 1])
        assert np.all(vz_end < 0.0), (h.charge, vz_end)
        assert land.touchdown_time_s > h.takeoff_duration_s + 0.2, h.charge
        assert 0.5 * h.range_m < h.landing_x_m < 2.0 * h.range_m, (h.charge, h.landing_x_m)
