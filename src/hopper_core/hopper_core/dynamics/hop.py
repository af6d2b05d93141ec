"""One hop: release, takeoff with unilateral contact, flight, landing impact and rest state.

:func:`simulate_hop` is what the rest of the stack calls: the cycle node predicts the takeoff
before each release, the simulator steps the world from it, the CLI reports it. Result fields
are named like the ``hopper-model takeoff --json`` keys and map 1:1 onto
``hopper_msgs/TakeoffReport``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from hopper_core.bodies import DEFAULT_MU_D, DEFAULT_MU_S, EARTH_GRAVITY_MPS2
from hopper_core.dynamics import flight_kernel
from hopper_core.dynamics.model import (
    FLIGHT,
    IX_G1,
    IX_X,
    IX_Z,
    ContactMode,
    HopperDynamics,
)
from hopper_core.dynamics.newmark import (
    BallisticPath,
    EventRecord,
    IntegratorOptions,
    StepRecord,
    Trajectory,
    run_phase,
    select_mode,
)
from hopper_core.dynamics.result import (
    GRAVITY,
    HopResult,
    LandingState,
    TakeoffSeries,
    ballistic,
    resolve_gravity,
)
from hopper_core.dynamics.toe_stance import _Free, _Mode, _Point, contact_acceleration, run_stance
from hopper_core.errors import ConfigError, DynamicsError, HopperError
from hopper_core.mechanism.linkage import (
    FLAT_FOOT_ANGLE,
    NQ,
    ROW_B,
    ROW_P,
    ROW_TIP,
    ROW_TOE,
    Linkage,
    locked_pose,
)
from hopper_core.params import HopperParams

__all__ = [
    "GRAVITY",
    "HopResult",
    "LandingState",
    "TakeoffSeries",
    "ballistic",
    "build_dynamics",
    "initial_record",
    "plan_charge",
    "resolve_gravity",
    "simulate_hop",
    "simulate_takeoff",
]

FloatArray = npt.NDArray[np.float64]


def build_dynamics(
    params: HopperParams, charge: float, gravity: float, mu_s: float, mu_d: float
) -> HopperDynamics:
    """The index-1 model of one charge state."""
    return HopperDynamics(Linkage(params, params.l5_for_charge(charge)), gravity, mu_s, mu_d)


def initial_record(dyn: HopperDynamics, params: HopperParams, charge: float) -> StepRecord:
    """The locked crouch at ``charge``, at rest, in its consistent contact mode at release."""
    q0 = locked_pose(params, params.l5_for_charge(charge))
    v0 = np.zeros(NQ)
    mode = select_mode(dyn, q0, v0, ContactMode(airborne=False, x_stick_m=float(q0[IX_X])))
    q0, v0 = dyn.project(q0, v0, mode)
    a0, f0 = dyn.solve(q0, v0, mode)
    return StepRecord(0.0, q0, v0, a0, f0, mode)


def _series(dyn: HopperDynamics, traj: Trajectory) -> TakeoffSeries:
    link = dyn.linkage
    all_modes = traj.modes
    keep = np.array([not m.airborne for m in all_modes], dtype=bool)
    if not keep.any():
        keep[:1] = True
    modes = [m for m, k in zip(all_modes, keep, strict=True) if k]
    t = traj.t[keep]
    f = traj.forces[keep]
    q = traj.q[keep]
    v = traj.v[keep]
    a = traj.a[keep]
    fn = f[:, 0]
    s1 = np.where(fn > 0.0, f[:, 2] / np.where(fn > 0.0, fn, 1.0), 0.0)
    # Every point-table row at every step at once: (n, row, bar) terms.
    ang = q[:, None, :6] + link.phase[None, :, :]
    cc = link.amp[None, :, :] * np.cos(ang)
    ss = link.amp[None, :, :] * np.sin(ang)
    xs = q[:, 6, None] + cc.sum(axis=2)
    zs = q[:, 7, None] + ss.sum(axis=2)
    spring_len = np.hypot(xs[:, ROW_B] - xs[:, ROW_P], zs[:, ROW_B] - zs[:, ROW_P])
    stretch = np.maximum(spring_len - link.spring_l0_m, 0.0)
    spring = link.spring_k_npm * stretch
    # Body-COM velocities: ẋ_i = ẋH − Σ_k S_ik γ̇_k, ż_i = żH + Σ_k C_ik γ̇_k.
    w = v[:, None, :6]
    vx = v[:, 6, None] - (ss[:, :6] * w).sum(axis=2)
    vz = v[:, 7, None] + (cc[:, :6] * w).sum(axis=2)
    com4 = np.stack([xs[:, 3], zs[:, 3]], axis=1)
    vel4 = np.stack([vx[:, 3], vz[:, 3]], axis=1)
    w2 = v[:, :6] ** 2
    acc4 = np.stack(
        [
            a[:, 6] - (ss[:, 3] * a[:, :6]).sum(axis=1) - (cc[:, 3] * w2).sum(axis=1),
            a[:, 7] + (cc[:, 3] * a[:, :6]).sum(axis=1) - (ss[:, 3] * w2).sum(axis=1),
        ],
        axis=1,
    )
    mass = link.mass
    kin = 0.5 * ((vx * vx + vz * vz) @ mass + (v[:, :6] ** 2) @ link.inertia)
    grav = dyn.gravity * (zs[:, :6] @ mass)
    ela = 0.5 * link.spring_k_npm * stretch * stretch
    # The contact point's velocity along the ground: H's, or the toe's while it pivots on it.
    on_toe = np.array([m.toe for m in modes], dtype=bool)
    v_toe = v[:, IX_X] - (ss[:, ROW_TOE] * v[:, :6]).sum(axis=1)
    v_contact = np.where(on_toe, v_toe, v[:, IX_X])
    power = f[:, 1] * v_contact
    sole = float(np.hypot(xs[0, ROW_TOE] - q[0, IX_X], zs[0, ROW_TOE] - q[0, IX_Z]))
    contact_x = np.where(on_toe, xs[:, ROW_TOE] - sole, q[:, IX_X])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    return TakeoffSeries(
        t=t,
        normal_force=fn,
        tangential_force=f[:, 1],
        spring_force=spring,
        s1=s1,
        s0=q[:, IX_X],
        q1=q[:, IX_G1] - FLAT_FOOT_ANGLE,
        trunk_angle=q[:, 3],
        trunk_com=com4,
        trunk_velocity=vel4,
        trunk_acceleration=acc4,
        kinetic=kin,
        gravitational=grav,
        elastic=ela,
        friction_work=work,
        modes=tuple(m.name for m in modes),
        poses=q,
        contact_x=contact_x,
    )


#: The free mechanism's joint-friction smoothing speed (rad/s); without joint friction (the
#: takeoff's) it has no effect.
_W_EPS = 0.2


def _toe_pivot(
    dyn: HopperDynamics,
    at_toe: StepRecord,
    opts: IntegratorOptions,
    traj: Trajectory,
    stored: bool = True,
) -> StepRecord:
    """The stance on the toe from the record where the flat foot's centre of pressure reached
    it, to the toe-off (Fn = 0); its samples go into ``traj`` (mode ``toe-…``, forces
    [Fn, Ft, τ] with τ = (x_toe − xH) Fn, so s1 stays at the toe). The liftoff record is
    returned with its flight accelerations. ``stored``: ``at_toe`` is the trajectory's last row
    (a located crossing); otherwise (a mode change that put the centre of pressure past the toe
    at once) the stance's first sample, the toe's forces, is stored in its place.

    The toe is a unilateral point contact with Coulomb stick/slide
    (:func:`~hopper_core.dynamics.toe_stance.run_stance`, the same stance the landing model
    uses, here with the takeoff's frictionless joints): at the switch the toe's Fn and Ft are
    the flat foot's (the moment about the toe is zero there, so both modes are consistent).
    """
    link = dyn.linkage
    tables = flight_kernel.FrictionTables(link)
    # The toe and the heel H: the heel coming down again ends the pivot (a strike).
    amp = np.stack([link.amp[ROW_TOE, :6], np.zeros(6)])
    phase = np.stack([link.phase[ROW_TOE, :6], np.zeros(6)])
    q0, v0 = at_toe.q, at_toe.v
    run = run_stance(dyn, tables, amp, phase, 0, at_toe.t, q0, v0, 0.0, _W_EPS, opts.step_s)
    if run.reason != "toe_off":
        what = "the heel came down" if run.reason == "strike" else "no toe-off"
        raise DynamicsError(f"toe pivot from t={at_toe.t:.6f} s: {what} (not modelled)")
    free = _Free(dyn, tables, 0.0, _W_EPS)
    point = _Point(amp[0], phase[0])
    n = len(run.ts)
    acc = np.zeros((n, NQ))
    forces = np.zeros((n, 3))
    for i in range(n):
        sigma = int(run.sigmas[i])
        x_toe = float(point.xz(run.qs[i])[0])
        mode = _Mode(sigma == 0, sigma, x_toe)
        a, fn, ft, _ = contact_acceleration(free, point, mode, dyn.mu_d, run.qs[i], run.vs[i])
        acc[i] = a
        forces[i] = (fn, ft, (x_toe - float(run.qs[i][IX_X])) * fn)

    def toe_mode(sigma: int) -> ContactMode:
        return ContactMode(airborne=False, flat=False, stick=sigma == 0, sigma=sigma, toe=True)

    # One chunk per contact mode (from row 1 when the switch's row is already stored).
    start = 1 if stored else 0
    for i in range(start + 1, n + 1):
        if i == n or run.sigmas[i] != run.sigmas[start]:
            sigma = int(run.sigmas[start])
            sl = slice(start, i)
            traj.extend(run.ts[sl], run.qs[sl], run.vs[sl], acc[sl], forces[sl], toe_mode(sigma))
            start = i
    sig = [int(x) for x in run.sigmas]
    traj.events.append(EventRecord(at_toe.t, "toe", at_toe.mode.name, toe_mode(sig[0]).name))
    for i in range(1, n - 1):
        if sig[i + 1] != sig[i]:
            kind = "slip" if sig[i] == 0 else "stick"
            before, after = toe_mode(sig[i]).name, toe_mode(sig[i + 1]).name
            traj.events.append(EventRecord(float(run.ts[i]), kind, before, after))
    a_fl, f_fl = dyn.solve(run.q, run.v, FLIGHT)
    return StepRecord(run.t, run.q.copy(), run.v.copy(), a_fl, f_fl, FLIGHT)


def simulate_takeoff(  # noqa: PLR0917
    params: HopperParams,
    charge: float,
    gravity: float,
    mu_s: float,
    mu_d: float,
    options: IntegratorOptions | None = None,
) -> tuple[HopperDynamics, StepRecord, Trajectory]:
    """Release to liftoff; returns the model, the liftoff record and the stance trajectory.

    Every condition is given: the paper's case as defaults lives in :func:`simulate_hop`, the
    entry point, alone.

    The foot stands flat on H and its sole (the paper's model) until its centre of pressure
    leaves the sole: behind the heel (s1 = 0) it tilts about H, as the paper's; past the toe
    (s1 = the sole's length: charges 0.1-0.825 of the packaged file, never at full charge)
    it pivots on its toe (:func:`_toe_pivot`) and the liftoff is the toe-off. With
    ``options.toe_pivot`` False the flat foot is held flat past the toe (the earlier model).
    """
    opts = options or IntegratorOptions()
    dyn = build_dynamics(params, charge, gravity, mu_s, mu_d)
    start = initial_record(dyn, params, charge)
    if start.mode.airborne:
        raise DynamicsError("the crouch does not stand on the ground at release")
    end, kind, traj = run_phase(dyn, start, opts, lambda k: k in {"liftoff", "toe"}, t_max_s=2.0)
    if kind in {"toe", "toe_past"}:
        end = _toe_pivot(dyn, end, opts, traj, stored=kind == "toe")
        kind = "liftoff"
    if kind != "liftoff":
        raise DynamicsError(f"no liftoff within 2 s (charge {charge:g} too low to hop?)")
    return dyn, end, traj


#: Foot strikes on the way up that leave the COM rising (scuffs) the flight goes on
#: through; more than this many in one flight is a foot chattering on the ground, not a flight.
MAX_SCUFFS = 16


@dataclass(frozen=True)
class _Impact:
    """One foot strike: the contact, its point, v⁺ and the impulses (N·s)."""

    contact: str
    point: FloatArray
    v_plus: FloatArray
    normal_ns: float
    tangential_ns: float
    slid: bool


def _impact(dyn: HopperDynamics, q: FloatArray, v: FloatArray) -> _Impact:
    """The strike of the lower foot point: plastic normal, Coulomb tangential (stick if inside
    the cone, else sliding at mu_d against the contact's velocity)."""
    link = dyn.linkage
    heel_z = float(q[IX_Z])
    toe = link.point_xy(q, ROW_TOE)
    contact_row = None if heel_z <= toe[1] else ROW_TOE
    Jc = np.zeros((2, NQ))
    if contact_row is None:
        Jc[0, IX_X] = Jc[1, IX_Z] = 1.0
        cpt = np.array([q[IX_X], q[IX_Z]])
    else:
        Jc = link.point_jacobian(q, contact_row)
        cpt = np.asarray(toe, dtype=np.float64)
    v_plus, pn, pt, slid = dyn.strike(q, v, Jc)
    return _Impact("heel" if contact_row is None else "toe", cpt, v_plus, pn, pt, slid)


def _unresolved_landing(
    traj: Trajectory, link: Linkage, t: float, scuff_times: tuple[float, ...]
) -> LandingState:
    """A flight whose landing the model cannot resolve: every landing figure is NaN, and the
    robot is taken to need righting (``upright`` False: the safe assumption for the world)."""
    nan = float("nan")
    return LandingState(
        landing_x_m=nan,
        touchdown_time_s=t,
        contact="unresolved",
        impact_normal_ns=nan,
        impact_tangential_ns=nan,
        slid_at_impact=False,
        upright=False,
        tip_margin_j=nan,
        flight_com=link.coms(traj.q),
        flight_t=traj.t,
        scuff_times_s=scuff_times,
    )


def _flight_and_landing(
    dyn: HopperDynamics, liftoff: StepRecord, opts: IntegratorOptions
) -> tuple[LandingState, float]:
    """Flight from liftoff to the landing, then the landing impact and the rest state.

    The legs leave the ground swinging, and at some charges the toe strikes the ground again a
    few ms after liftoff while the COM still rises at ~2 m/s. Such a strike is an impact like
    any other (plastic normal, Coulomb tangential); if the COM was rising and still rises after
    it, it was a scuff and the flight goes on from v⁺. The landing is the first strike on the
    way down (or one that stops the rise). (Taking the scuff for the landing put the robot
    0.15 m ahead after a 0.84 m hop, and made the landing jump by 0.9 m between neighbouring
    charges.)
    """
    link = dyn.linkage
    traj = Trajectory()
    airborne = ContactMode(airborne=True)
    start = StepRecord(liftoff.t, liftoff.q, liftoff.v, liftoff.a, liftoff.forces, airborne)
    scuff_times: list[float] = []
    while True:
        # In flight the COM is exactly ballistic; the integrator's O(h²) error in the COM is
        # removed by translating the whole mechanism (H) onto the closed form, an exact
        # invariant projection that leaves every constraint untouched.
        c0 = link.com(start.q)
        v0 = link.com_jacobian(start.q) @ start.v
        end, kind, traj = run_phase(
            dyn,
            start,
            opts,
            lambda k: k == "touchdown",
            t_max_s=liftoff.t + 60.0,
            trajectory=traj,
            ballistic=BallisticPath(c0, v0, start.t),
        )
        if kind != "touchdown":
            raise DynamicsError("no touchdown within 60 s of flight")
        q, v = end.q, end.v
        strike = _impact(dyn, q, v)
        vz_row = link.com_jacobian(q)[1]
        if float(vz_row @ v) <= 0.0 or float(vz_row @ strike.v_plus) <= 0.0:
            break  # struck on the way down, or the strike stopped the rise: the landing
        scuff_times.append(end.t)
        if len(scuff_times) > MAX_SCUFFS:
            # The toe keeps pressing into the ground with the COM rising: a contact this model
            # has no stance mode for (it stands on the heel only). Where and how it lands is
            # unknown, and said so.
            return _unresolved_landing(traj, link, end.t, tuple(scuff_times)), traj.residual_max
        a, f = dyn.solve(q, strike.v_plus, airborne)
        start = StepRecord(end.t, q, strike.v_plus, a, f, airborne)
    flight_t = traj.t
    flight_com = link.coms(traj.q)
    cpt, v_plus = strike.point, strike.v_plus
    pn, pt, slid, contact = strike.normal_ns, strike.tangential_ns, strike.slid, strike.contact
    # Rest state: the robot pivots about the contact point as one body; it tips over the
    # contact if its forward rotational energy exceeds the barrier of lifting the COM above it.
    masses = link.mass
    Jx, Jz = link.body_jacobians(q)
    pos = np.array([link.points(q)[f"com{i + 1}"] for i in range(6)])
    vel = np.stack([Jx @ v_plus, Jz @ v_plus], axis=1)
    rel = pos - cpt
    ang_mom = float(np.sum(masses * (rel[:, 0] * vel[:, 1] - rel[:, 1] * vel[:, 0])))
    ang_mom += float(link.inertia @ v_plus[:6])
    inertia_c = float(np.sum(masses * np.sum(rel * rel, axis=1)) + link.inertia.sum())
    omega = ang_mom / inertia_c
    com = link.com(q)
    r = com - cpt
    dist = float(np.hypot(r[0], r[1]))
    mg = link.total_mass * dyn.gravity
    tip = link.point_xy(q, ROW_TIP)
    ahead = r[0] > 0.0  # COM already ahead of the contact: it falls forward regardless
    forward_rotation = omega < 0.0  # clockwise = pitching forward over the contact
    if ahead:
        margin = float("inf")
    elif forward_rotation:
        margin = 0.5 * inertia_c * omega * omega - mg * (dist - r[1])
    else:
        margin = -mg * (dist - r[1])
    del tip
    upright = margin <= 0.0
    energy_after = dyn.energy(q, v_plus)
    energy_before = dyn.energy(q, v)
    del energy_after, energy_before
    state = LandingState(
        landing_x_m=float(cpt[0]),
        touchdown_time_s=end.t,
        contact=contact,
        impact_normal_ns=pn,
        impact_tangential_ns=pt,
        slid_at_impact=slid,
        upright=upright,
        tip_margin_j=margin,
        flight_com=flight_com,
        flight_t=flight_t,
        scuff_times_s=tuple(scuff_times),
    )
    return state, traj.residual_max


def simulate_hop(  # noqa: PLR0917
    params: HopperParams,
    charge: float = 1.0,
    gravity: float = EARTH_GRAVITY_MPS2,
    mu_s: float = DEFAULT_MU_S,
    mu_d: float = DEFAULT_MU_D,
    options: IntegratorOptions | None = None,
    flight: bool = True,
    to_rest: bool = True,
) -> HopResult:
    """Predict one hop (SI units): takeoff report, stance series and landing rest state.

    With ``flight`` and ``to_rest`` the result's ``rest`` also holds the flight with joint
    friction, the landing and tumble to rest and the self-righting from there
    (:func:`hopper_core.dynamics.landing.simulate_landing`, defaults of
    :class:`~hopper_core.dynamics.landing.LandingOptions`); ``rest`` is None if that model
    fails (the takeoff and its report stand).
    """
    opts = options or IntegratorOptions()
    dyn, lift, traj = simulate_takeoff(params, charge, gravity, mu_s, mu_d, opts)
    link = dyn.linkage
    series = _series(dyn, traj)
    contact_x = series.contact_x if series.contact_x is not None else series.s0
    Jc = link.com_jacobian(lift.q)
    vcom = Jc @ lift.v
    speed = float(np.hypot(vcom[0], vcom[1]))
    angle = float(math.atan2(vcom[1], vcom[0]))
    rng, apex, _ = ballistic(float(vcom[0]), float(vcom[1]), gravity)
    e0 = series.kinetic[0] + series.gravitational[0] + series.elastic[0]
    e1 = series.kinetic[-1] + series.gravitational[-1] + series.elastic[-1]
    energy_error = float(e1 - e0 - series.friction_work[-1])
    landing = None
    residual = traj.residual_max
    if flight:
        landing, res_f = _flight_and_landing(dyn, lift, opts)
        residual = max(residual, res_f)
    n_steps = len(traj)
    result = HopResult(
        charge=charge,
        gravity_mps2=gravity,
        mu_s=mu_s,
        mu_d=mu_d,
        spring_energy_j=float(series.elastic[0]),
        takeoff_speed_mps=speed,
        takeoff_angle_rad=angle,
        takeoff_duration_s=float(lift.t),
        kinetic_energy_j=float(series.kinetic[-1]),
        range_m=rng,
        apex_m=apex,
        slide_m=float(np.max(np.abs(contact_x - contact_x[0]))),
        s1_initial_m=float(series.s1[0]),
        peak_fn_n=float(np.max(series.normal_force)),
        peak_ft_n=float(np.max(np.abs(series.tangential_force))),
        trunk_rotation_rad=float(np.ptp(series.trunk_angle)),
        constraint_residual_max=residual,
        energy_error_j=energy_error,
        landed_upright=bool(landing.upright) if landing else False,
        landing_x_m=landing.landing_x_m if landing else float("nan"),
        events=tuple(traj.events),
        series=series,
        landing=landing,
        liftoff_q=lift.q,
        liftoff_v=lift.v,
        steps=n_steps,
        evaluations=traj.evaluations,
    )
    if flight and to_rest:
        from hopper_core.dynamics.landing import simulate_landing  # noqa: PLC0415 - cycle

        try:
            rest = simulate_landing(params, result).rest
        except (HopperError, np.linalg.LinAlgError, ValueError):
            rest = None  # the landing model failed: the takeoff and its report stand
        result = replace(result, rest=rest)
    return result


def plan_charge(  # noqa: PLR0917
    params: HopperParams,
    range_m: float,
    gravity: float = EARTH_GRAVITY_MPS2,
    mu_s: float = DEFAULT_MU_S,
    mu_d: float = DEFAULT_MU_D,
    tol_m: float = 1e-3,
    options: IntegratorOptions | None = None,
    max_slide_m: float | None = None,
) -> tuple[float, HopResult]:
    """The charge level whose hop range is ``range_m`` (bisection; range grows with charge).

    With ``max_slide_m`` the charge is also held to a foot slide within it: if the charge for
    ``range_m`` slides farther, the answer is the largest charge that does not (a shorter hop;
    compare the result's ``range_m`` with the request).
    """
    if not (math.isfinite(range_m) and range_m > 0.0):
        raise ConfigError(f"requested range must be positive (m), got {range_m!r}")
    if max_slide_m is not None and not (math.isfinite(max_slide_m) and max_slide_m > 0.0):
        raise ConfigError(f"slide limit must be positive (m), got {max_slide_m!r}")
    charge, res = _plan_range(params, range_m, gravity, mu_s, mu_d, tol_m, options)
    if max_slide_m is None or res.slide_m <= max_slide_m:
        return charge, res
    lo, hi = 0.0, charge
    best_c: float | None = None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        try:
            slide = simulate_hop(params, mid, gravity, mu_s, mu_d, options, flight=False).slide_m
        except DynamicsError:
            lo = mid
            continue
        if slide <= max_slide_m:
            lo, best_c = mid, mid
        else:
            hi = mid
        if hi - lo < 1e-5:
            break
    if best_c is None:
        raise ConfigError(f"no charge hops with a slide within {max_slide_m * 1e3:.2f} mm")
    return best_c, simulate_hop(params, best_c, gravity, mu_s, mu_d, options)


#: How far (charge) each side of a planned charge the range is checked for a jump, and how
#: much the two one-sided rises may differ (ratio) before it is one: on a smooth stretch they
#: agree to a few %; across the model's jumps (contact-mode boundaries) they differ in sign
#: or by a factor of tens.
JUMP_PROBE_CHARGE = 2.5e-3
JUMP_RATIO = 3.0


def _plan_range(  # noqa: PLR0917
    params: HopperParams,
    range_m: float,
    gravity: float,
    mu_s: float,
    mu_d: float,
    tol_m: float,
    options: IntegratorOptions | None,
) -> tuple[float, HopResult]:
    """Bisection on the charge, holding range(lo) < ``range_m`` ≤ range(hi).

    The range is not monotone in the charge (docs/dynamics.md, "Range vs charge"): with the toe
    pivot it rises to 0.95 m at charge 0.81, drops to 0.78 m where the foot no longer reaches
    its toe, and again at 0.83 (0.80 -> 0.75 m) where it no longer comes down flat, then rises
    to the full charge's 0.99 m. Its jumps are all downward, so the bracket always closes on
    a charge where the range crosses ``range_m`` continuously: the answer is checked to be
    within ``tol_m`` of the request, and refused (ConfigError, in words) if it is not or if it
    lies within :data:`JUMP_PROBE_CHARGE` of a jump (a charge error that small would change
    the hop by the jump).
    """

    def hop(c: float) -> HopResult:
        return simulate_hop(params, c, gravity, mu_s, mu_d, options, flight=False)

    def range_at(c: float) -> float:
        try:
            return hop(c).range_m
        except DynamicsError:
            return 0.0

    hi_res = hop(1.0)
    if range_m > hi_res.range_m + tol_m:
        raise ConfigError(
            f"requested range {range_m:.3f} m exceeds the full-charge range {hi_res.range_m:.3f} m"
        )
    lo, hi = 0.0, 1.0
    found: float | None = None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        r = range_at(mid)
        if abs(r - range_m) <= tol_m:
            found = mid
            break
        if r < range_m:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-6:
            break
    if found is None:
        r_lo, r_hi = range_at(lo), range_at(hi)
        if abs(r_hi - range_m) > tol_m:
            raise ConfigError(
                f"no charge hops {range_m:.3f} m: the model's range jumps from {r_lo:.3f} m at "
                f"charge {lo:.4f} to {r_hi:.3f} m at {hi:.4f} (a change of contact mode)"
            )
        found = hi
    r_c = range_at(found)
    rises: list[tuple[float, float]] = []  # (neighbour charge, its rise towards higher charge)
    if found - JUMP_PROBE_CHARGE >= 0.0:
        c = found - JUMP_PROBE_CHARGE
        rises.append((c, r_c - range_at(c)))
    if found + JUMP_PROBE_CHARGE <= 1.0:
        c = found + JUMP_PROBE_CHARGE
        rises.append((c, range_at(c) - r_c))
    d = [x for _, x in rises]
    if d and (min(d) <= 0.0 or (len(d) == 2 and max(d) > JUMP_RATIO * min(d))):
        c, rise = max(rises, key=lambda cr: abs(cr[1]))
        raise ConfigError(
            f"{range_m:.3f} m is the range at charge {found:.4f}, within "
            f"{JUMP_PROBE_CHARGE:g} of a jump in the model's range vs charge (charge {c:.4f} "
            f"hops {range_at(c):.3f} m): a charge that far off would hop "
            f"{abs(rise) * 1e3:.0f} mm from it; refused"
        )
    return found, simulate_hop(params, found, gravity, mu_s, mu_d, options)
