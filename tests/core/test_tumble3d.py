"""The 3-D tumble (MuJoCo) against the parameter file and the planar contact model (issue 25)."""

from __future__ import annotations

import math
import shutil
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics.contact_model import RigidOutline
from hopper_core.dynamics.result import RestPose
from hopper_core.dynamics.tumble3d import (
    CORNER_RADIUS_M,
    Lock,
    Perturbation,
    Pose3D,
    Tumble3DOptions,
    classify_rest_3d,
    damping_ratio_for_restitution,
    draw_perturbation,
    inertia_tensor,
    lock_for_hop,
    mjcf,
    model_for,
    peak_penetration_m,
    prism_vertices,
    restitution_of_damping_ratio,
    static_penetration_m,
    tumble3d,
)
from hopper_core.params import HopperParams, default_params_path, load_params
from hopper_core.params.design import load_design

#: Out-of-plane motion of an unperturbed tumble: the model is laterally symmetric, so y, yaw
#: and roll stay at round-off (seen: 2e-13 m and 2e-12 rad at most over the six charges).
IN_PLANE_TOL = 1e-9
#: The rest x of the 3-D and the planar tumble from the same lock (m). The two differ where the
#: models do: MuJoCo's one friction coefficient (μd, no static μs), a bounce at every speed
#: (the planar model is plastic below 0.05 m/s), soft contacts 1-2.5 mm deep at the strikes.
#: 0.02 m is a tenth of the robot's 0.2 m length and below the planar rest's own spread over
#: its assumed restitution (0.1-0.3: 0.016 m at charge 0.6, 0.071 m at 1.0, docs/dynamics.md).
#: Over the study's six charges the 3-D rest lies 0.007-0.030 m further (docs/landing-3d.md).
AGREEMENT_M = 0.02
#: The largest rise of kinetic + potential energy allowed through a tumble, relative to the
#: energy at the lock. MuJoCo's soft contacts are not passive by construction as the planar
#: model's impulses are (that holds to 1e-9 J): the regularized friction of a contact that
#: slides and spins in 3-D returned up to 6.3e-5 J of 8.6 J (7e-6) over 30 tumbles (the six
#: charges, lateral and roll perturbations), 2.2e-4 J with solimp 0.99.
ENERGY_REL_TOL = 1e-4


@pytest.fixture(scope="module")
def params() -> HopperParams:
    return load_params()


@pytest.fixture(scope="module")
def locks(params: HopperParams) -> dict[float, Lock]:
    return {c: lock_for_hop(params, c) for c in (0.6, 1.0)}


def _box(height_m: float) -> Lock:
    """A 0.2 m x 0.04 m box of the robot's mass, its sole (heel, toe) down, COM ``height_m``
    above the ground, at rest."""
    length, h, m = 0.2, 0.04, 1.3
    body = RigidOutline(
        vertices=np.array(
            [[-length / 2, -h / 2], [length / 2, -h / 2], [length / 2, h / 2], [-length / 2, h / 2]]
        ),
        labels=("heel", "toe", "foot", "foot"),
        mass_kg=m,
        inertia_kgm2=m * (length**2 + h**2) / 12.0,
    )
    return Lock(
        body=body,
        state=np.array([0.0, height_m, 0.0, 0.0, 0.0, 0.0]),
        foot_angle_rad=0.0,
        release_com_x_m=0.0,
        t_lock_s=0.0,
        gravity_mps2=EARTH_GRAVITY_MPS2,
        mu_s=DEFAULT_MU_S,
        mu_d=DEFAULT_MU_D,
        restitution=0.2,
        inplane_moments_kgm2=np.array([m * length**2 / 12.0, m * h**2 / 12.0, 0.0]),
    )


def test_the_damping_ratio_gives_the_restitution_of_a_dashpot_that_only_pushes() -> None:
    zeta = damping_ratio_for_restitution(0.2)
    assert restitution_of_damping_ratio(zeta) == pytest.approx(0.2, abs=1e-12)
    # The closed form against the oscillator integrated until its force would pull.
    omega, h, r, v = 1.0, 1e-5, 0.0, -1.0
    while True:
        a = -2.0 * zeta * omega * v - omega * omega * r
        if a < 0.0 and r > -0.5:
            break
        v += h * a
        r += h * v
    assert v == pytest.approx(0.2, abs=1e-4)
    # Without the cut-off (exp(-πζ/√(1-ζ²))) the same ζ would give 0.034: the cut-off matters.
    assert math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)) < 0.05


def test_the_model_is_built_from_the_parameter_file(params: HopperParams, tmp_path: Path) -> None:
    heavier = tmp_path / "hopper.yaml"
    shutil.copy(default_params_path(), heavier)
    tree = yaml.safe_load(heavier.read_text(encoding="utf-8"))
    tree["parameters"]["trunk"]["mass"]["value"] = 0.9
    heavier.write_text(yaml.safe_dump(tree, allow_unicode=True), encoding="utf-8")
    other = load_params(heavier)
    base = lock_for_hop(params, 1.0)
    lock = lock_for_hop(other, 1.0, design=load_design(heavier))
    model = model_for(lock)
    assert model.body_mass[1] == pytest.approx(other.total_mass_kg, rel=1e-9)
    assert model.body_mass[1] == pytest.approx(model_for(base).body_mass[1] + 0.1, rel=1e-9)
    # The inertia MuJoCo holds is the tensor built from the linkage: pitch the landing's.
    tensor = inertia_tensor(lock, Tumble3DOptions().width_m)
    assert tensor[1, 1] == pytest.approx(lock.body.inertia_kgm2, rel=1e-12)
    assert np.sort(model.body_inertia[1]) == pytest.approx(np.linalg.eigvalsh(tensor), rel=1e-6)
    assert lock.body.inertia_kgm2 != pytest.approx(base.body.inertia_kgm2, rel=1e-3)
    # The contact corners are the landing's hull extruded across the width.
    verts, _ = prism_vertices(lock.body, 0.08)
    corners = [model.geom_pos[g] for g in range(model.ngeom) if model.geom_type[g] == 2]
    assert np.array(corners) == pytest.approx(verts, abs=1e-9)
    narrow = mujoco.MjModel.from_xml_string(mjcf(lock, Tumble3DOptions(width_m=0.05)))
    ys = {
        round(float(narrow.geom_pos[g][1]), 9)
        for g in range(narrow.ngeom)
        if narrow.geom_type[g] == 2
    }
    assert ys == {0.025, -0.025}


@pytest.mark.parametrize("charge", [0.6, 1.0])
def test_without_perturbation_the_tumble_stays_in_the_plane(
    locks: dict[float, Lock], charge: float
) -> None:
    r = tumble3d(locks[charge])
    assert r.at_rest
    assert np.abs(r.traj[:, 2]).max() < IN_PLANE_TOL  # y
    # The quaternion's x and z parts are the roll and yaw (a pitch turns about y only).
    assert np.abs(r.traj[:, [5, 7]]).max() < IN_PLANE_TOL
    assert abs(r.yaw_rad) < IN_PLANE_TOL
    assert abs(r.roll_rad) < IN_PLANE_TOL


@pytest.mark.parametrize("charge", [0.6, 1.0])
def test_the_rest_agrees_with_the_planar_tumble(locks: dict[float, Lock], charge: float) -> None:
    lock = locks[charge]
    r = tumble3d(lock)
    assert r.pose.planar is lock.planar_pose
    assert r.x_m == pytest.approx(lock.planar_rest_x_m, abs=AGREEMENT_M)
    assert r.touchdown_body == lock.planar_touchdown_body


def test_the_tumble_never_creates_energy(locks: dict[float, Lock]) -> None:
    lock = locks[1.0]
    for pert in (Perturbation(), Perturbation(lateral_velocity_mps=0.15, roll_rate_rad_s=2.0)):
        r = tumble3d(lock, pert)
        e, free = r.energy_j, ~r.contact
        # In contact the soft constraint stores some of it; no instant may exceed the energy
        # of the last instant without a contact (the lock's the first).
        last_free = np.maximum.accumulate(np.where(free, np.arange(len(e)), 0))
        rise = float((e - e[last_free]).max())
        assert rise <= ENERGY_REL_TOL * r.energy_start_j, rise
        assert float(e.max()) <= r.energy_start_j * (1.0 + ENERGY_REL_TOL)
        assert r.energy_end_j < r.energy_start_j - 1.0


def test_a_box_dropped_flat_rests_upright_within_the_soft_contact_s_depth() -> None:
    opts = Tumble3DOptions()
    g = EARTH_GRAVITY_MPS2
    # Dropped so that it strikes at the speed the contact's damping was set for (2 m/s).
    fall = opts.calibration_speed_mps**2 / (2.0 * g)
    lock = _box(0.02 + CORNER_RADIUS_M + fall)
    r = tumble3d(lock, None, replace(opts, record_every=1))
    assert r.at_rest
    assert r.pose is Pose3D.UPRIGHT
    assert abs(r.x_m) < 1e-9 and abs(r.y_m) < 1e-9
    # No deeper than one contact's spring-damper struck at that speed (1.30 mm; a single
    # sphere in MuJoCo reaches it to 4 % at this step): the four corners reach 0.89 of it at
    # this step, 0.96 at a tenth of it.
    peak = peak_penetration_m(2.0, g, opts)
    assert 0.8 * peak <= -r.lowest_z_m <= 1.05 * peak
    # At rest the soft contacts sink less than one point mass on one contact would (1 µm).
    assert 0.0 < -r.rest_penetration_m <= static_penetration_m(g, opts)


def _rebound(strike_mps: float, opts: Tumble3DOptions) -> float:
    """The restitution of the box dropped flat to strike at ``strike_mps`` (apex of its
    first rebound)."""
    g = EARTH_GRAVITY_MPS2
    fall = strike_mps**2 / (2.0 * g)
    r = tumble3d(_box(0.02 + CORNER_RADIUS_M + fall), None, replace(opts, record_every=1))
    t0 = r.traj[0, 0] + math.sqrt(2.0 * fall / g)
    after = r.traj[(r.traj[:, 0] > t0 + 0.005) & (r.traj[:, 0] < t0 + 0.1)]
    return math.sqrt((after[:, 3].max() - 0.02 - CORNER_RADIUS_M) / fall)


def test_the_box_rebounds_with_the_restitution_the_contact_was_set_for() -> None:
    # The damping ratio is set on one sphere struck at 2 m/s (0.2 to 1e-9). Four corners
    # striking at once, in whichever part of a 0.25 ms step the onset falls (the contact lasts
    # ~4.5 ms), rebound 0.171-0.198 (mean 0.186) over strikes at 1.8-2.2 m/s; at a 0.1 ms step
    # 0.191-0.198: the step, not the setting.
    coarse = [_rebound(v, Tumble3DOptions()) for v in (1.8, 1.9, 2.0, 2.1, 2.2)]
    assert float(np.mean(coarse)) == pytest.approx(0.2, abs=0.02)
    assert max(abs(e - 0.2) for e in coarse) < 0.035
    assert _rebound(2.0, Tumble3DOptions(step_s=1e-4)) == pytest.approx(0.2, abs=0.01)


def test_a_tilted_ground_makes_the_robot_drift_downhill_and_turn(params: HopperParams) -> None:
    tilt = math.radians(6.0)
    lock = lock_for_hop(params, 1.0, ground_tilt_rad=tilt)
    r = tumble3d(lock, Perturbation(ground_tilt_rad=tilt))
    assert r.at_rest
    assert r.y_m < -0.1  # downhill is the robot's right, -y
    assert abs(r.yaw_rad) > 1e-3
    mirrored = tumble3d(
        lock_for_hop(params, 1.0, ground_tilt_rad=-tilt), Perturbation(ground_tilt_rad=-tilt)
    )
    assert mirrored.y_m == pytest.approx(-r.y_m, abs=1e-6)
    assert mirrored.yaw_rad == pytest.approx(-r.yaw_rad, abs=1e-6)


def test_a_roll_rate_can_lay_the_robot_on_a_side(locks: dict[float, Lock]) -> None:
    rolled = tumble3d(locks[0.6], Perturbation(roll_rate_rad_s=3.0))
    assert rolled.pose in (Pose3D.ON_LEFT_SIDE, Pose3D.ON_RIGHT_SIDE)
    assert rolled.pose.planar is None
    assert abs(abs(rolled.roll_rad) - math.pi / 2) < 0.2


def test_side_and_pitch_classification() -> None:
    body = _box(0.02).body
    verts, labels = prism_vertices(body, 0.08)
    up = np.array([1.0, 0.0, 0.0, 0.0])
    pos = np.array([0.0, 0.0, 0.02 + CORNER_RADIUS_M])
    pose, yaw, _, _ = classify_rest_3d(verts, labels, pos, up, 0.0, CORNER_RADIUS_M)
    assert pose is Pose3D.UPRIGHT and yaw == pytest.approx(0.0)
    # Rolled +90° about the heading: +y (left) points up, it lies on its right side.
    roll = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])
    assert classify_rest_3d(verts, labels, pos, roll, 0.0)[0] is Pose3D.ON_RIGHT_SIDE
    assert classify_rest_3d(verts, labels, pos, roll * [1, -1, 1, 1], 0.0)[0] is (
        Pose3D.ON_LEFT_SIDE
    )
    # Turned 30° about the vertical, lifted off: the yaw is read, the pitch decides.
    yaw30 = np.array([math.cos(math.pi / 12), 0.0, 0.0, math.sin(math.pi / 12)])
    pose, yaw, _, _ = classify_rest_3d(verts, labels, pos + np.array([0, 0, 0.1]), yaw30, -0.3)
    assert pose is Pose3D.ON_FRONT and yaw == pytest.approx(math.pi / 6)
    assert Pose3D.ON_FRONT.planar is RestPose.ON_SIDE


def test_the_perturbations_come_from_the_generator_given() -> None:
    a = [draw_perturbation(np.random.default_rng(7), "combined") for _ in range(2)]
    assert a[0] == a[1]
    b = draw_perturbation(np.random.default_rng(8), "combined")
    assert b != a[0]
    lateral = draw_perturbation(np.random.default_rng(7), "lateral")
    assert lateral.roll_rate_rad_s == 0.0 and lateral.ground_tilt_rad == 0.0
    assert 0.05 <= abs(lateral.lateral_velocity_mps) <= 0.2
    assert mujoco.__version__ == "4.2.0"
