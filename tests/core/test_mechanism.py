from __future__ import annotations

import numpy as np
import pytest
from _dynamics_helpers import params

from hopper_core.mechanism import (
    NQ,
    PHASES,
    Linkage,
    Phase,
    charge_path,
    locked_pose,
    retract_pose,
    takeoff_pose,
)


def test_phase_table_matches_the_paper() -> None:
    assert PHASES[Phase.RETRACT].topology == "6R-1P-2G" and PHASES[Phase.RETRACT].dof == 2
    assert PHASES[Phase.CHARGE].topology == "4R-1P-1G" and PHASES[Phase.CHARGE].dof == 1
    assert PHASES[Phase.LOCKED].topology == "4R-1G" and PHASES[Phase.LOCKED].dof == 0
    assert PHASES[Phase.TAKEOFF].topology == "6R-2G" and PHASES[Phase.TAKEOFF].dof == 1


def test_locked_pose_closes_the_loop_with_foot_flat() -> None:
    p = params()
    q = locked_pose(p, p.l5_max_m)
    link = Linkage(p, p.l5_max_m)
    assert np.max(np.abs(link.internal_residual(q))) < 1e-12
    assert q[0] == pytest.approx(0.0, abs=1e-12) and q[7] == pytest.approx(0.0, abs=1e-12)
    assert q[2] - q[3] == pytest.approx(p.lock_rad)


def test_jacobian_matches_finite_differences() -> None:
    p = params()
    link = Linkage(p, p.l5_max_m)
    q = locked_pose(p, p.l5_max_m) + 0.01 * np.arange(NQ)
    J = link.internal_jacobian(q)
    eps = 1e-7
    for k in range(NQ):
        dq = np.zeros(NQ)
        dq[k] = eps
        fd = (link.internal_residual(q + dq) - link.internal_residual(q - dq)) / (2 * eps)
        assert np.allclose(J[:, k], fd, atol=1e-7)


def test_takeoff_linkage_has_one_dof_and_extension_shortens_springs() -> None:
    p = params()
    link = Linkage(p, p.l5_max_m)
    q = locked_pose(p, p.l5_max_m)
    lengths, trunk = [], []
    for g2 in np.linspace(q[1], q[1] + 0.25, 6):
        q = takeoff_pose(link, float(g2), q)
        C = np.vstack([link.internal_jacobian(q), np.eye(NQ)[[0, 6, 7]]])
        assert np.linalg.matrix_rank(C) == NQ - 1
        lengths.append(link.spring_length(q))
        trunk.append(q[3])
    assert np.all(np.diff(lengths) < 0.0)
    assert np.ptp(trunk) < np.radians(3.0)  # near-translation of the trunk


def test_charge_phase_stores_more_energy_with_more_charge() -> None:
    p = params()
    poses = charge_path(p, np.linspace(0.0, 1.0, 5))
    energies = [
        Linkage(p, p.l5_for_charge(c)).spring_energy(q)
        for c, q in zip(np.linspace(0.0, 1.0, 5), poses, strict=True)
    ]
    assert np.all(np.diff(energies) > 0.0)


def test_retract_pose_moves_the_second_driver() -> None:
    p = params()
    q0 = locked_pose(p, p.l5_max_m)
    q1 = retract_pose(p, p.l5_max_m, p.lock_rad + 0.05, q0)
    assert q1[2] - q1[3] == pytest.approx(p.lock_rad + 0.05)
