from __future__ import annotations

import numpy as np
import pytest
from _dynamics_helpers import paper_hop

from hopper_core.dynamics import ballistic


def test_flight_com_follows_the_closed_form_ballistic() -> None:
    r = paper_hop()
    land = r.landing
    assert land is not None
    t = land.flight_t - land.flight_t[0]
    com = land.flight_com
    v0 = np.array(
        [
            r.takeoff_speed_mps * np.cos(r.takeoff_angle_rad),
            r.takeoff_speed_mps * np.sin(r.takeoff_angle_rad),
        ]
    )
    exact = com[0] + np.outer(t, v0) + np.outer(0.5 * t * t, [0.0, -r.gravity_mps2])
    assert np.max(np.abs(com - exact)) < 1e-6
    rng, apex, _ = ballistic(v0[0], v0[1], r.gravity_mps2)
    assert np.max(com[:, 1]) - com[0, 1] == pytest.approx(apex, abs=1e-4)
    assert rng == pytest.approx(r.range_m)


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
