"""What the simulator says of its world, and the answers it gives as the board would.

The sim node publishes and logs; what goes into its lines, its diagnostics, its world log and
its answers is decided here, on a :class:`~hopper_core.world.pacing.PacedSim` and plain inputs
(sim time in seconds, the steady clock passed in), so it is tested without rclpy
(tests/core/test_world_reporting.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

from hopper_core.closing import Closing
from hopper_core.config import param
from hopper_core.drivers.board_link import hibernate_answer
from hopper_core.errors import HopperError
from hopper_core.robot.board import WakeSettings
from hopper_core.world.hopper import WorldParams
from hopper_core.world.pacing import PacedSim

_DAY_S = 86400.0
_WH = 1.0 / 3600.0


@dataclass(frozen=True)
class SimLogConfig:
    """What the node writes beside its topics."""

    world_log: str = param(
        "", "", "JSON-lines file of the world's ledger rows (sample_period_s); empty = none"
    )


def budget_hold(hop_allowed: bool, stamp_s: float, wait_s: float) -> float | None:
    """The sim time a power/budget holds the robot at rest until (stamp + wait), or None when
    a hop is allowed or no finite, positive wait is foreseen (no leap)."""
    if hop_allowed or not (math.isfinite(wait_s) and wait_s > 0.0):
        return None
    return stamp_s + wait_s


@dataclass(frozen=True)
class HibernateAnswer:
    """``board/hibernate``'s answer, and the line the node logs with it."""

    code: int
    message: str
    level: str  # the log line's level: "warning" (refused) or "info"
    line: str


def hibernate(sim: PacedSim, request: Callable[[], WakeSettings]) -> HibernateAnswer:
    """The board's HIBERNATE on the simulated board, answered as the board link answers it.
    ``request`` gives the request's wake settings (or raises the HopperError that refuses them:
    the same answer as the board's own refusal)."""
    failure: HopperError | None = None
    try:
        settings = request()
        sim.hibernate(settings)
    except HopperError as e:
        failure = e
    code, message = hibernate_answer(failure)
    if failure is not None:
        return HibernateAnswer(int(code), message, "warning", f"hibernate refused: {message}")
    cut = f"board acknowledged HIBERNATE: cut in {settings.shutdown_s:.1f} s"
    return HibernateAnswer(int(code), message, "info", cut)


def summary(sim: PacedSim, now: float) -> str:
    """The line printed when the node stops: where the robot went, the leaps, the sleeps and
    the energy ledger (``now``: the steady clock, s)."""
    w, p = sim.world, sim.pacer
    return (
        f"{sim.summary(now)}; leaps: {p.leaps} over {p.leapt_s / _DAY_S:.2f} d; hibernations "
        f"{sim.sleep.hibernations}, wakes {sim.sleep.wakes}; ledger: harvest "
        f"{w.harvest_j * _WH:.2f} Wh = spilled {w.spilled_j * _WH:.2f} + stored "
        f"{w.stored_j * _WH:.2f} + load {w.load_j * _WH:.2f} + heater {w.heater_j * _WH:.2f} Wh "
        f"(error {w.ledger_error_j:.3g} J)"
    )


@dataclass
class DayProgress:
    """A line per simulated day (a lunation is long): where the robot and its pack are."""

    day: int = 0  # the last simulated day a line was given for

    def line(self, sim: PacedSim) -> str | None:
        w = sim.world
        day = int(w.time_s // _DAY_S)
        if day <= self.day:
            return None
        self.day = day
        return (
            f"day {day}: battery {w.soc * 100:.0f} %, core {w.thermal.state.core_c:.0f} degC, "
            f"panel {w.solar_power_w:.2f} W, {w.jump_count} jump(s), board "
            f"{sim.sleep.state.value}, {sim.pacer.leaps} leaps"
        )


@dataclass
class Refusals:
    """What the simulated hardware refused (commands, the world's own refusals): the count
    and the last words, for the diagnostics."""

    count: int = 0
    last: str = ""

    def add(self, text: str) -> None:
        self.count += 1
        self.last = text


@dataclass(frozen=True)
class WorldStatus:
    """The world's diagnostic status: WARN once anything was refused."""

    ok: bool
    message: str
    values: list[tuple[str, str]] = field(default_factory=list)


def world_status(sim: PacedSim, refusals: Refusals, extra: dict[str, str]) -> WorldStatus:
    """The diagnostics of the world now (``extra``: the node's own values, e.g. its auth
    counts, placed before the board's)."""
    w = sim.world
    values = [
        ("sim_time_s", f"{w.time_s:.3f}"),
        ("refused_commands", str(refusals.count)),
        ("jumps", str(w.jump_count)),
        ("position_m", f"{w.x_m:.3f},{w.y_m:.3f}"),
        ("battery_soc", f"{w.soc:.4f}"),
        ("time_scale", str(sim.pacer.time_scale)),
        *extra.items(),
        ("board", sim.sleep.state.value),
        ("leaps", str(sim.pacer.leaps)),
        ("ledger_error_j", f"{w.ledger_error_j:.3g}"),
    ]
    return WorldStatus(refusals.count == 0, refusals.last or "running", values)


class WorldLog(Closing):
    """The world's ledger rows as JSON lines; the first row says what world they are of (the
    lunar report reads the site there), the last is the world at the close."""

    def __init__(self, path: str, world: WorldParams, sim: PacedSim) -> None:
        self._sim = sim
        self._file: IO[str] | None = None
        if path:
            full = os.path.expanduser(path)
            os.makedirs(os.path.dirname(full) or ".", exist_ok=True)
            self._file = open(full, "w", encoding="utf-8")  # noqa: SIM115 - closed in close()
            self.write([{"world": dataclasses.asdict(world)}])

    def write(self, rows: list[dict[str, Any]]) -> None:
        if self._file is None or not rows:
            return
        for row in rows:
            self._file.write(json.dumps(row) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self.write([self._sim.sample()])
            self._file.close()
            self._file = None


__all__ = [
    "DayProgress",
    "HibernateAnswer",
    "Refusals",
    "SimLogConfig",
    "WorldLog",
    "WorldStatus",
    "budget_hold",
    "hibernate",
    "summary",
    "world_status",
]
