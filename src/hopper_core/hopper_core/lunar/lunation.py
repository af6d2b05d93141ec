"""A lunation flown on the real nodes, judged: the energy ledger, the hops by day and by night.

The simulator's world writes its ledger rows (``PacedSim.sample``: time, state of charge, panel,
heat and the energy terms since the start, J at the pack's terminal voltage); the hops are the
simulator's jumps (their release times). :func:`judge` closes the ledger
(harvest = spilled + stored + load + heater: what the panel delivered went into the pack, was
spent by the electronics and the servos or by the heater, or could not be taken) and finds the
site's nights (the sun below the horizon, from :func:`~hopper_core.lunar.sun.sun_track`): a hop
in the dark is a fault, and after a night the robot should hop again by light. Pure: rows and
times in, a :class:`Lunation` out; :func:`read_world_log` takes them from the simulator's world
log (``sim_node.world_log``), for the report script and the lunar system test alike.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hopper_core.lunar.site import SiteParams
from hopper_core.lunar.sun import sun_track

#: The ledger's terms in a world row (J since the start).
LEDGER_TERMS = ("harvest_j", "spilled_j", "stored_j", "load_j", "heater_j")
_WH = 3600.0


@dataclass(frozen=True)
class Night:
    """The sun below the horizon from ``start_s`` to ``end_s`` (sim s; inf: not over by the end)."""

    start_s: float
    end_s: float


@dataclass(frozen=True)
class Lunation:
    """What a lunation on the real nodes did (energies in Wh, times in sim s)."""

    duration_s: float
    harvest_wh: float
    spilled_wh: float
    stored_wh: float
    load_wh: float
    heater_wh: float
    hops: int
    hops_by_day: int
    hops_in_dark: tuple[float, ...]  # release times of hops with the sun down
    nights: tuple[Night, ...]
    first_hop_after_night_s: float  # the first hop after the first night's end (nan: none)
    min_soc: float
    min_core_c: float
    max_core_c: float
    soc_empty_s: float  # first time the pack was empty (nan: never)

    @property
    def ledger_error_wh(self) -> float:
        """harvest - (spilled + stored + load + heater), Wh."""
        used = self.spilled_wh + self.stored_wh + self.load_wh + self.heater_wh
        return self.harvest_wh - used

    @property
    def ledger_error(self) -> float:
        """The ledger's error as a share of the harvest (0 when nothing was harvested)."""
        return abs(self.ledger_error_wh) / self.harvest_wh if self.harvest_wh > 0.0 else 0.0

    @property
    def resumed_by_light(self) -> bool:
        """A night ended within the run and the robot hopped after it."""
        return math.isfinite(self.first_hop_after_night_s)

    def lines(self) -> list[str]:
        """The judgement in words, one fact a line."""
        out = [
            f"lunation: {self.duration_s / 86400.0:.2f} d simulated, {self.hops} hops "
            f"({self.hops_by_day} by day, {len(self.hops_in_dark)} in the dark)",
            f"ledger: harvest {self.harvest_wh:.2f} Wh = spilled {self.spilled_wh:.2f} + stored "
            f"{self.stored_wh:.2f} + load {self.load_wh:.2f} + heater {self.heater_wh:.2f} Wh; "
            f"error {self.ledger_error_wh:.3g} Wh ({self.ledger_error * 100:.2g} % of the harvest)",
        ]
        for n in self.nights:
            end = f"day {n.end_s / 86400.0:.2f}" if math.isfinite(n.end_s) else "after the run"
            out.append(f"night: day {n.start_s / 86400.0:.2f} to {end}")
        if self.resumed_by_light:
            out.append(f"hops resumed by light at day {self.first_hop_after_night_s / 86400.0:.2f}")
        else:
            out.append("no hop after a night")
        empty = (
            f"empty at day {self.soc_empty_s / 86400.0:.2f}"
            if math.isfinite(self.soc_empty_s)
            else "never empty"
        )
        out.append(
            f"pack: state of charge down to {self.min_soc * 100:.1f} % ({empty}); core "
            f"{self.min_core_c:.1f}..{self.max_core_c:.1f} degC"
        )
        return out


@dataclass(frozen=True)
class WorldLog:
    """A world log's contents: the world's parameters (its first row), its ledger rows in time
    order and its jumps' release times (sim s)."""

    world: dict[str, Any]
    rows: list[dict[str, float]]
    jumps: list[float]


def read_world_log(path: str | Path) -> WorldLog:
    """Read a world log (JSON lines): a ``{"world": {...}}`` row, ``{"jump": n, "t_s": t}``
    rows, and the ledger rows (every other row)."""
    world: dict[str, Any] = {}
    rows: list[dict[str, float]] = []
    jumps: list[float] = []
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            row = json.loads(line)
            if "world" in row:
                world = row["world"]
            elif "jump" in row:
                jumps.append(float(row["t_s"]))
            else:
                rows.append(row)
    return WorldLog(world, rows, jumps)


def nights(site: SiteParams, t_s: Sequence[float] | np.ndarray) -> tuple[Night, ...]:
    """The spans of ``t_s`` (sim s, increasing) with the sun below the site's horizon."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return ()
    down = sun_track(site.site, site.epoch_s + t).elevation_deg < 0.0
    out: list[Night] = []
    start: float | None = float(t[0]) if down[0] else None
    for k in range(1, t.size):
        if down[k] and not down[k - 1]:
            start = float(t[k])
        elif not down[k] and down[k - 1] and start is not None:
            out.append(Night(start, float(t[k])))
            start = None
    if start is not None:
        out.append(Night(start, math.inf))
    return tuple(out)


def judge(
    rows: Sequence[Mapping[str, float]],
    hop_times_s: Sequence[float],
    site: SiteParams,
    grid_s: float = 600.0,
) -> Lunation:
    """The lunation of ``rows`` (the world's ledger rows, in time order) and its hops (release
    times, sim s) at ``site``; the nights are found on a ``grid_s`` grid."""
    if not rows:
        raise ValueError("no ledger rows: the world wrote nothing")
    last = rows[-1]
    end = float(last["t_s"])
    grid = np.arange(0.0, end + grid_s, grid_s)
    found = nights(site, grid)
    hops = sorted(float(h) for h in hop_times_s)
    if hops:
        elevation = sun_track(site.site, site.epoch_s + np.asarray(hops)).elevation_deg
        dark = tuple(h for h, e in zip(hops, elevation, strict=True) if e < 0.0)
    else:
        dark = ()
    after = math.nan
    if found and math.isfinite(found[0].end_s):
        later = [h for h in hops if h >= found[0].end_s]
        after = later[0] if later else math.nan
    soc = np.array([float(r["soc"]) for r in rows])
    core = np.array([float(r["core_c"]) for r in rows])
    empty = [float(r["t_s"]) for r in rows if float(r["soc"]) <= 0.0]
    return Lunation(
        duration_s=end,
        harvest_wh=float(last["harvest_j"]) / _WH,
        spilled_wh=float(last["spilled_j"]) / _WH,
        stored_wh=float(last["stored_j"]) / _WH,
        load_wh=float(last["load_j"]) / _WH,
        heater_wh=float(last["heater_j"]) / _WH,
        hops=len(hops),
        hops_by_day=len(hops) - len(dark),
        hops_in_dark=dark,
        nights=found,
        first_hop_after_night_s=after,
        min_soc=float(soc.min()),
        min_core_c=float(core.min()),
        max_core_c=float(core.max()),
        soc_empty_s=empty[0] if empty else math.nan,
    )


__all__ = ["LEDGER_TERMS", "Lunation", "Night", "WorldLog", "judge", "nights", "read_world_log"]
