"""The lunation's report: the energy ledger checked, the hops by day and night, and the plots.

    python scripts/lunar_report.py [--dir out/lunar] [--tolerance 0.01] [--json FILE]

Reads the simulator's world log (``DIR/world.jsonl``: its world, the ledger rows, the jumps) and,
when there is one, the newest bag of the run (``DIR/lunar-*.mcap``: the power monitor's
decisions on ``power/budget``). Prints the judgement (:func:`hopper_core.lunar.lunation.judge`)
and writes ``DIR/lunation.png``: state of charge, the panel's power and irradiance, the
temperatures and the heater, the hops and the decisions over the lunation. Exit status 0 when the
ledger closes within the tolerance, no hop flew in the dark, and (if a night ended within the
run) the robot hopped again by light; 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from hopper_core.lunar.lunation import Lunation, judge, read_world_log
from hopper_core.lunar.site import SiteParams
from hopper_core.power.solar import SolarParams

DAY = 86400.0
#: The decisions' rows on the plot, bottom to top.
DECISIONS = ("refused", "HIBERNATE", "WAIT", "HOP")


def site_of(world: dict[str, Any]) -> SiteParams:
    return SiteParams(
        body=world.get("site_body", "moon"),
        latitude_deg=float(world.get("site_latitude_deg", 0.0)),
        longitude_deg=float(world.get("site_longitude_deg", 0.0)),
        slope_deg=float(world.get("site_slope_deg", 0.0)),
        slope_azimuth_deg=float(world.get("site_slope_azimuth_deg", 0.0)),
        epoch_utc=str(world.get("site_epoch_utc", "2026-01-01T00:00:00Z")),
    )


def decision_of(hop_allowed: bool, reason: str) -> str:
    """The budget's verdict as one of DECISIONS (the planner's words start with it)."""
    if hop_allowed:
        return "HOP"
    for word in ("HIBERNATE", "WAIT", "HOP"):
        if reason.startswith(word):
            return word
    return "refused"  # the pack's limits, the charge unknown, the per-hop budget


def read_decisions(bag: Path) -> list[tuple[float, str, str]]:
    """(sim s, decision, reason) of each power/budget in the bag (its header stamp: sim time)."""
    from hopper_tools.bag import read_bag  # noqa: PLC0415 - only with a bag

    out = []
    for _t, msg in read_bag(bag, {"power/budget"}).get("power/budget", []):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        out.append((stamp, decision_of(bool(msg.hop_allowed), str(msg.reason)), str(msg.reason)))
    return out


def plot(
    path: Path,
    *,
    rows: list[dict[str, float]],
    jumps: list[float],
    decisions: list[tuple[float, str, str]],
    lunation: Lunation,
    title: str,
) -> Path:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    t = [r["t_s"] / DAY for r in rows]
    solar = SolarParams()
    per_w_m2 = solar.area_m2 * solar.efficiency * solar.tracking_efficiency
    fig, ax = plt.subplots(4, 1, figsize=(11, 11), sharex=True)
    for a in ax:
        for n in lunation.nights:
            end = n.end_s if math.isfinite(n.end_s) else rows[-1]["t_s"]
            a.axvspan(n.start_s / DAY, end / DAY, color="0.88", zorder=0)
    ax[0].plot(t, [100.0 * r["soc"] for r in rows], color="tab:green")
    cut = [r["power_cut"] for r in rows]
    if any(cut):
        ax[0].fill_between(t, 0, [100.0 * c for c in cut], color="tab:purple", alpha=0.15,
                           step="post", label="hibernating (DO_POWER_CUT)")  # fmt: skip
        ax[0].legend(loc="lower right")
    ax[0].set_ylabel("state of charge, %")
    ax[0].set_ylim(-2, 102)
    ax[1].plot(t, [r["solar_w"] for r in rows], color="tab:orange", label="panel (charger) W")
    ax[1].set_ylabel("panel power, W")
    right = ax[1].twinx()  # the same curve in irradiance: power / (area x cells x charger)
    low, high = ax[1].get_ylim()
    right.set_ylim(low / per_w_m2, high / per_w_m2)
    right.set_ylabel("irradiance on the panel, W/m²")
    ax[1].legend(loc="upper right")
    ax[2].plot(t, [r["core_c"] for r in rows], label="core (pack, electronics)")
    ax[2].plot(t, [r["shell_c"] for r in rows], label="shell", alpha=0.7)
    heat = [r["heater_on"] for r in rows]
    if any(heat):
        ax[2].fill_between(t, -200, [-200 + 250 * h for h in heat], color="tab:red", alpha=0.1,
                           step="post", label="heater on")  # fmt: skip
    ax[2].set_ylabel("temperature, °C")
    ax[2].set_ylim(-200, 60)
    ax[2].legend(loc="lower left")
    ax[3].step([j / DAY for j in jumps], range(1, len(jumps) + 1), where="post", color="k",
               label="hops (cumulative)")  # fmt: skip
    ax[3].set_ylabel("hops")
    if decisions:
        dec = ax[3].twinx()
        colour = {"HOP": "tab:green", "WAIT": "tab:blue", "HIBERNATE": "tab:purple",
                  "refused": "tab:red"}  # fmt: skip
        for name in DECISIONS:
            xs = [d[0] / DAY for d in decisions if d[1] == name]
            dec.scatter(xs, [DECISIONS.index(name)] * len(xs), s=4, color=colour[name])
        dec.set_yticks(range(len(DECISIONS)), DECISIONS)
        dec.set_ylim(-0.5, len(DECISIONS) - 0.5)
        dec.set_ylabel("the planner's decision")
    ax[3].legend(loc="upper left")
    ax[3].set_xlabel("days since the epoch (grey: night)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dir", type=Path, default=Path("out/lunar"))
    ap.add_argument("--tolerance", type=float, default=0.01, help="the ledger's, of the harvest")
    ap.add_argument("--json", type=Path, default=None, help="write the judgement here")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--min-days", type=float, default=0.0, help="the run must cover this much")
    args = ap.parse_args(argv)
    log = read_world_log(args.dir / "world.jsonl")
    world, rows, jumps = log.world, log.rows, log.jumps
    site = site_of(world)
    lunation = judge(rows, jumps, site)
    for line in lunation.lines():
        print(f"lunar: {line}")
    bags = sorted(args.dir.glob("lunar-*.mcap"), key=lambda p: p.stat().st_mtime)
    decisions = read_decisions(bags[-1]) if bags else []
    if decisions:
        counts = {d: sum(1 for x in decisions if x[1] == d) for d in DECISIONS}
        print(f"lunar: decisions on power/budget: {counts}")
    if not args.no_plot:
        title = (
            f"A lunation at {site.latitude_deg:g} N {site.longitude_deg:g} E on the "
            f"{site.body} from {site.epoch_utc}: {lunation.hops} hops, battery "
            f"{world.get('battery_capacity_ah', '?')} Ah, heater {world.get('heater_power_w', '?')} W"
        )
        png = plot(
            args.dir / "lunation.png",
            rows=rows,
            jumps=jumps,
            decisions=decisions,
            lunation=lunation,
            title=title,
        )
        print(f"lunar: plot {png}")
    ok = lunation.ledger_error <= args.tolerance and not lunation.hops_in_dark
    if lunation.duration_s < args.min_days * DAY:
        print(f"lunar: the run covered {lunation.duration_s / DAY:.2f} d, not {args.min_days:g}")
        ok = False
    ended = any(math.isfinite(n.end_s) for n in lunation.nights)
    if ended and not lunation.resumed_by_light:
        ok = False
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {
                    "hops": lunation.hops,
                    "hops_by_day": lunation.hops_by_day,
                    "hops_in_dark": len(lunation.hops_in_dark),
                    "ledger_error": lunation.ledger_error,
                    "harvest_wh": lunation.harvest_wh,
                    "heater_wh": lunation.heater_wh,
                    "load_wh": lunation.load_wh,
                    "spilled_wh": lunation.spilled_wh,
                    "min_soc": lunation.min_soc,
                    "min_core_c": lunation.min_core_c,
                    "soc_empty_s": lunation.soc_empty_s,
                    "first_hop_after_night_s": lunation.first_hop_after_night_s,
                    "nights": [[n.start_s, n.end_s] for n in lunation.nights],
                    "decisions": {d: sum(1 for x in decisions if x[1] == d) for d in DECISIONS},
                    "ok": ok,
                },
                indent=1,
            )
        )
    print(f"lunar: {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
