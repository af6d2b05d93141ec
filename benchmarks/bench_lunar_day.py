"""Benchmark and figures: a whole lunar day and night at a coarse step (issue 26).

Prints the wall time of one lunation (29.53 d at 600 s steps, the planner deciding every step;
and the simulated world's rest step over one, with its ledger),
the day's numbers at two sites (the equator and 60 N, the shipped 2S 1 Ah pack), what a night
costs, and a sweep of the pack's capacity against surviving the night; writes the figures of
docs/lunar-day.md to docs/figures/lunar/.

Run with the project venv: ``.venv/bin/python benchmarks/bench_lunar_day.py``.

``--real-nodes`` flies whole lunations on the real nodes instead (the lunar profile, as
``make lunar``: the simulator leaping while the robot rests, every hop played in full) at the
equator and at 60 N with the shipped pack, and at the equator over a sweep of pack capacities,
one run after another under ``scripts/ros_env.sh``'s loopback domain; prints each run's judgement
(``scripts/lunar_report.py``) and writes ``docs/figures/lunar/real_nodes.png``. Each run is a
generated profile extending ``lunar`` (``out/lunar-bench/<run>/``).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hopper_core.lunar import (
    ON_BACK,
    ON_SIDE,
    Body,
    DayRun,
    EnergyPlanner,
    HeaterThermostat,
    PlannerParams,
    Site,
    fly_day,
    j2000_seconds,
    panel_normal_enu,
    panel_power_w,
    solar_day_s,
    sun_track,
)
from hopper_core.params import load_params
from hopper_core.power.battery import BatteryParams
from hopper_core.power.budget import BudgetParams, energy_budget
from hopper_core.power.spring import SpringEnergyCurve
from hopper_core.robot import load_servo_table
from hopper_core.world import HopperWorld, StandInServos, WorldParams

OUT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "lunar"
START = j2000_seconds(datetime(2026, 1, 1, tzinfo=UTC))
LUNATION = solar_day_s(Body.MOON)
EQUATOR = Site(Body.MOON, 0.0, 0.0)
NORTH = Site(Body.MOON, 60.0, 0.0)
CAPACITIES_AH = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 60.0)


def fly(site: Site, capacity_ah: float = 1.0, *, heater: bool = True, normal=(0, 0, 1)) -> DayRun:
    battery = BatteryParams(capacity_ah=capacity_ah)
    planner = EnergyPlanner(
        site, PlannerParams(), battery.energy_j, battery_capacity_ah=capacity_ah
    )
    return fly_day(
        planner,
        start_s=START,
        duration_s=LUNATION,
        battery=battery,
        heater=HeaterThermostat() if heater else None,
        normal_enu=normal,
    )


def days(run: DayRun) -> np.ndarray:
    return (run.t_s - START) / 86400.0


def hop_cost() -> None:
    budget = BudgetParams().resolved(SpringEnergyCurve(load_params()).full_j)
    b = energy_budget(
        budget, charge_level=1.0, soc=0.9, battery_energy_full_j=BatteryParams().energy_j,
        solar_power_w=0.0, load_power_w=0.0,
    )  # fmt: skip
    marginal = b.spring_energy_j / budget.charge_efficiency
    print(
        f"hop at full charge (power.budget): {b.energy_per_hop_j:.1f} J, of which the spring "
        f"through the screw {marginal:.1f} J (the planner's hop_cost_j default "
        f"{PlannerParams().hop_cost_j:g} J: the awake load is counted apart)"
    )


def bench() -> None:
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        run = fly(EQUATOR)
        times.append(time.perf_counter() - t0)
    print(
        f"one lunation, {run.t_s.size} steps of 600 s: best {min(times):.2f} s, "
        f"median {statistics.median(times):.2f} s"
    )


def world_rest() -> None:
    """The simulated world's rest step (HopperWorld.rest): a lunation at 600 s steps from START at
    the equator, still and upright, the servos holding; wall time and the ledger."""
    table = load_servo_table()
    epoch = datetime(2026, 1, 1, tzinfo=UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    params = WorldParams(site_body="moon", site_epoch_utc=epoch)
    times = []
    for _ in range(3):
        world = HopperWorld(table, StandInServos(table), params=params)
        t0 = time.perf_counter()
        world.rest(LUNATION, step_s=600.0)
        times.append(time.perf_counter() - t0)
    print(
        f"world rest, one lunation at 600 s steps: best {min(times):.3f} s; harvest "
        f"{world.harvest_j / 3600:.1f} Wh (spilled {world.spilled_j / 3600:.1f}), load "
        f"{world.load_j / 3600:.1f}, heater {world.heater_j / 3600:.1f} Wh; ledger error "
        f"{world.ledger_error_j:.1e} J; end soc {world.soc:.2f}, core "
        f"{world.thermal.state.core_c:.0f} degC"
    )


def figure_elevation() -> None:
    t = START + np.arange(0.0, LUNATION, 600.0)
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for site, label in ((EQUATOR, "equator 0 N 0 E"), (NORTH, "60 N 0 E")):
        tr = sun_track(site, t)
        ax.plot((t - START) / 86400.0, tr.elevation_deg, label=label)
        up = tr.elevation_deg > 0
        print(
            f"sun at {label}: max elevation {tr.elevation_deg.max():.1f} deg, "
            f"daylight {up.mean() * LUNATION / 86400:.2f} d of {LUNATION / 86400:.2f} d"
        )
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set(xlabel="Earth days from 2026-01-01 00:00 UTC", ylabel="sun elevation, deg",
           title="The sun over a lunar day (hopper_core.lunar.sun)")  # fmt: skip
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "elevation.png", dpi=110)
    plt.close(fig)


def figure_panel() -> None:
    t = START + np.arange(0.0, LUNATION, 600.0)
    fig, ax = plt.subplots(figsize=(8, 3.4))
    poses = (
        ("upright", 0.0, np.eye(3)),
        ("on its side, facing east", 90.0, ON_SIDE),
        ("on its side, facing west", 270.0, ON_SIDE),
        ("on its side, facing north", 0.0, ON_SIDE),
    )
    back = panel_power_w(EQUATOR, t, heading_deg=90.0, body_to_ground=ON_BACK)
    print(f"panel on its back, heading east (faces west): day's harvest {back.sum() / 6:.0f} Wh")
    for label, heading, pose in poses:
        p = panel_power_w(EQUATOR, t, heading_deg=heading, body_to_ground=pose)
        ax.plot((t - START) / 86400.0, p, label=label, lw=1.4 if label == "upright" else 1.0)
        print(f"panel {label}: peak {p.max():.2f} W, day's harvest {p.sum() * 600 / 3600:.0f} Wh")
    ax.set(xlabel="Earth days from 2026-01-01 00:00 UTC", ylabel="delivered power, W",
           title="Panel power at the lunar equator by pose (0.018 m², 20 %, charger 85 %)")  # fmt: skip
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "panel_power.png", dpi=110)
    plt.close(fig)


def figure_temperature(shipped: DayRun) -> None:
    cold = fly(EQUATOR, heater=False)
    big = fly(EQUATOR, 40.0)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(days(big), big.core_c, label="40 Ah pack, heater 0.5 W (thermostat -10/-5 degC)")
    ax.plot(days(shipped), shipped.core_c, label="1 Ah pack (shipped), heater until 2 %")
    ax.plot(days(cold), cold.core_c, label="1 Ah pack, no heater", ls="--")
    ax.plot(days(big), big.ground_k - 273.15, color="0.6", lw=0.8, label="ground (Diviner-like)")
    for lo, hi in ((-20, 60),):
        ax.axhspan(lo, hi, color="g", alpha=0.07, label="LiPo discharge window -20..60 degC")
    ax.set(xlabel="Earth days from 2026-01-01 00:00 UTC", ylabel="degC",
           title="Battery + electronics (core) temperature over a lunation, equator")  # fmt: skip
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "battery_temperature.png", dpi=110)
    plt.close(fig)
    for name, run in (("no heater", cold), ("40 Ah + heater", big)):
        print(f"{name}: core {run.core_c.min():.0f}..{run.core_c.max():.0f} degC; {run.summary()}")


def figure_hops(runs: dict[str, DayRun]) -> None:
    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.7 * len(runs)), sharex=True)
    for ax, (label, run) in zip(axes, runs.items(), strict=True):
        d = days(run)
        asleep = ~np.array(run.awake)
        ax.fill_between(d, 0, 100, where=asleep, color="0.88", label="asleep")
        ax.plot(d, 100 * run.soc, color="C0", label="state of charge")
        ax.set(ylabel="state of charge, %", ylim=(0, 102), title=label)
        hops = (np.array(run.hops_s) - START) / 86400.0
        twin = ax.twinx()
        twin.plot(hops, np.arange(1, hops.size + 1), color="C3", label="hops so far")
        twin.set_ylabel("hops", color="C3")
        lines = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
        ax.legend(lines, [str(x.get_label()) for x in lines], fontsize=7, loc="center right")
    axes[-1].set_xlabel("Earth days from 2026-01-01 00:00 UTC")
    fig.tight_layout()
    fig.savefig(OUT / "planner_hops.png", dpi=110)
    plt.close(fig)


def sweep() -> None:
    fig, ax = plt.subplots(figsize=(7, 3.4))
    for site, label in ((EQUATOR, "equator"), (NORTH, "60 N")):
        hold = []
        for cap in CAPACITIES_AH:
            run = fly(site, cap)
            sleep = next(x for x in run.decisions if x.cause == "night")
            night = sleep.night
            assert night is not None
            end = min(run.empty_at_s, run.too_cold_at_s)
            held = (min(end, night.end_s) - sleep.t_s) / 86400.0
            hold.append(held)
            print(
                f"  {label:8s} {cap:5.0f} Ah ({BatteryParams(capacity_ah=cap).energy_j / 3600:6.1f}"
                f" Wh): hops {len(run.hops_s):5d}, night {(night.end_s - sleep.t_s) / 86400:.1f} d "
                f"needs {night.energy_j / 3600:6.1f} Wh; "
                + ("survived" if run.survived else f"held {held:.1f} d after sleeping")
            )
        ax.plot(
            CAPACITIES_AH,
            hold,
            "o-",
            label=f"{label} (night {(night.end_s - sleep.t_s) / 86400:.1f} d)",
        )
    ax.set(xlabel="pack capacity at 2S, Ah", ylabel="days the core stays warm\nafter going to sleep",
           title="Surviving the lunar night on the pack (0.5 W heater, thermostat -10 degC)")  # fmt: skip
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "capacity_sweep.png", dpi=110)
    plt.close(fig)


REAL_RUNS = (
    ("equator-1Ah", 0.0, 1.0),
    ("60N-1Ah", 60.0, 1.0),
    ("equator-10Ah", 0.0, 10.0),
    ("equator-40Ah", 0.0, 40.0),
)


def _real_profile(run_dir: Path, latitude_deg: float, capacity_ah: float) -> Path:
    """A profile extending ``lunar`` at ``latitude_deg`` with a ``capacity_ah`` pack (the world's
    and the power monitor's alike), its outputs in ``run_dir``."""
    overlay = run_dir / "overlay.yaml"
    overlay.write_text(
        "/**/sim_node:\n  ros__parameters:\n"
        f"    site_latitude_deg: {latitude_deg}\n    battery_capacity_ah: {capacity_ah}\n"
        f"    world_log: {run_dir / 'world.jsonl'}\n"
        "/**/power_monitor:\n  ros__parameters:\n"
        f"    site:\n      latitude_deg: {latitude_deg}\n"
        f"    battery:\n      capacity_ah: {capacity_ah}\n"
        "/**/recorder:\n  ros__parameters:\n"
        f"    output_dir: {run_dir}\n",
        encoding="utf-8",
    )
    profile = run_dir / "profile.yaml"
    profile.write_text(
        "extends: lunar\n"
        f"description: a lunation at {latitude_deg} N with a {capacity_ah} Ah pack\n"
        f"parameter_files: [common.yaml, mission.yaml, sim.yaml, lunar.yaml, {overlay}]\n"
        f"parameters:\n  cycle.event_log: {run_dir / 'events.jsonl'}\n",
        encoding="utf-8",
    )
    return profile


def real_nodes() -> None:
    """Whole lunations on the real nodes (see the module docstring)."""
    root = Path(__file__).resolve().parents[1]
    results: dict[str, dict[str, float]] = {}
    for name, latitude, capacity in REAL_RUNS:
        run_dir = root / "out" / "lunar-bench" / name
        run_dir.mkdir(parents=True, exist_ok=True)
        for old in run_dir.glob("*"):
            old.unlink()
        profile = _real_profile(run_dir, latitude, capacity)
        print(f"real nodes: {name} ...", flush=True)
        t0 = time.monotonic()
        launch = subprocess.run(
            [sys.executable, "-m", "hopper_bringup.launcher", "--profile", str(profile),
             "--duration", "420"],
            cwd=root, capture_output=True, text=True, check=False,
        )  # fmt: skip
        wall = time.monotonic() - t0
        summary = run_dir / "summary.json"
        report = subprocess.run(
            [sys.executable, str(root / "scripts" / "lunar_report.py"), "--dir", str(run_dir),
             "--json", str(summary)],
            cwd=root, capture_output=True, text=True, check=False,
        )  # fmt: skip
        print(report.stdout.rstrip())
        if not summary.exists():
            print(f"  {name}: no judgement (launcher rc {launch.returncode})")
            print(launch.stdout[-3000:])
            continue
        row = json.loads(summary.read_text())
        row.update(wall_s=wall, launcher_rc=launch.returncode, latitude=latitude,
                   capacity_ah=capacity)  # fmt: skip
        summary.write_text(json.dumps(row, indent=1))
        results[name] = row
        print(
            f"  {name}: {row['hops']} hops ({row['hops_in_dark']} in the dark), harvest "
            f"{row['harvest_wh']:.1f} Wh, heater {row['heater_wh']:.1f} Wh, ledger error "
            f"{row['ledger_error'] * 100:.2g} %, core down to {row['min_core_c']:.0f} degC, "
            f"wall {wall:.0f} s, launcher rc {launch.returncode}",
            flush=True,
        )
    (root / "out" / "lunar-bench" / "results.json").write_text(json.dumps(results, indent=1))
    if not results:
        return
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    sweep_rows = [r for r in results.values() if r["latitude"] == 0.0]
    sweep_rows.sort(key=lambda r: r["capacity_ah"])
    caps = [r["capacity_ah"] for r in sweep_rows]
    ax[0].plot(caps, [r["hops"] for r in sweep_rows], "o-", label="equator")
    for r in results.values():
        if r["latitude"] != 0.0:
            ax[0].plot([r["capacity_ah"]], [r["hops"]], "s", label=f"{r['latitude']:g} N")
    ax[0].set(xlabel="pack capacity at 2S, Ah", ylabel="hops in the lunation",
              title="Hops over a lunation, real nodes")  # fmt: skip
    ax[0].legend()
    ax[1].plot(caps, [r["min_core_c"] for r in sweep_rows], "o-", label="coldest core")
    ax[1].axhline(-20.0, color="tab:red", ls="--", label="discharge limit -20 degC")
    ax[1].set(xlabel="pack capacity at 2S, Ah", ylabel="degC",
              title="Coldest core over the lunation (equator)")  # fmt: skip
    ax[1].legend()
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / "real_nodes.png", dpi=110)
    plt.close(fig)


def main() -> None:
    if "--real-nodes" in sys.argv[1:]:
        real_nodes()
        return
    OUT.mkdir(parents=True, exist_ok=True)
    hop_cost()
    bench()
    world_rest()
    figure_elevation()
    figure_panel()
    shipped = fly(EQUATOR)
    north = fly(NORTH)
    print(
        f"equator, shipped pack: {shipped.summary()}; ledger error {shipped.ledger_error_j:.2e} J"
    )
    print(f"60 N, shipped pack: {north.summary()}; ledger error {north.ledger_error_j:.2e} J")
    for run, label in ((shipped, "equator"), (north, "60 N")):
        for dec in run.decisions:
            print(f"  {label} day {(dec.t_s - START) / 86400:5.2f}: {dec}")
    side = panel_normal_enu(EQUATOR, 0.0, ON_SIDE)
    stuck = fly(EQUATOR, normal=tuple(side))
    print(f"equator, stuck on its side facing north: {stuck.summary()}")
    figure_temperature(shipped)
    battery = BatteryParams()
    dusty_planner = EnergyPlanner(
        EQUATOR, PlannerParams(min_hop_interval_s=60.0, hop_cost_j=97.0), battery.energy_j
    )
    dusty = fly_day(
        dusty_planner, start_s=START, duration_s=LUNATION, heater=HeaterThermostat(),
        panel_truth_scale=0.25,
    )  # fmt: skip
    print(
        f"equator, panel at 25 % (dust), 97 J hops, 1 min cadence: {dusty.summary()}; "
        f"learned scale {dusty_planner.scale:.3f}"
    )
    for dec in dusty.decisions:
        print(f"  dusty day {(dec.t_s - START) / 86400:5.2f}: {dec}")
    figure_hops(
        {
            "equator, 1 Ah (shipped), 49 J hops, 10 min cadence": shipped,
            "60 N, 1 Ah": north,
            "equator, panel at 25 % (dust), 97 J hops, 1 min cadence (1 hop per 600 s step)": dusty,
        }
    )
    print("capacity sweep:")
    sweep()


if __name__ == "__main__":
    main()
