"""Figures of the paper, drawn from our model (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hopper_core.dynamics.hop import HopResult
from hopper_core.mechanism.linkage import Linkage
from hopper_core.params import HopperParams

__all__ = [
    "plot_charge_range",
    "plot_forces",
    "plot_s0",
    "plot_s1_q1",
    "plot_slide_map",
    "plot_stance",
    "plot_trunk",
    "write_all",
]


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_stance(res: HopResult, params: HopperParams, path: Path, frames: int = 7) -> Path:
    """Fig. 4: the linkage at evenly spaced instants of the takeoff, with the COM path."""
    link = Linkage(params, params.l5_for_charge(res.charge))
    poses = res.series.poses
    fig, (ax, sub) = plt.subplots(1, 2, figsize=(10, 4.5), gridspec_kw={"width_ratios": [3, 1]})
    idx = np.linspace(0, len(poses) - 1, frames).astype(int)
    for n, i in enumerate(idx):
        p = link.points(poses[i])
        shade = str(0.75 - 0.75 * n / max(frames - 1, 1))
        chains = [
            ("H", "A", "toe"),
            ("A", "B", "C"),
            ("C", "D", "tip"),
            ("D", "E"),
            ("G", "E", "P"),
        ]
        for chain in chains:
            xy = np.array([p[c] for c in chain])
            ax.plot(xy[:, 0], xy[:, 1], "-", color=shade, lw=1.5)
        ax.plot(*np.array([p["B"], p["P"]]).T, ":", color="tab:red", lw=1)
    com = np.array([link.com(q) for q in poses])
    ax.plot(com[:, 0], com[:, 1], "-", color="tab:blue", lw=1, label="robot COM")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title("Takeoff stance (Fig. 4); dotted: springs")
    ax.legend(loc="upper left")
    t = res.series.t * 1e3
    sub.plot(t, res.series.s0 * 1e3, label="s0 (mm)")
    sub.plot(t, np.degrees(res.series.q1), label="q1 (deg)")
    sub.set_xlabel("t (ms)")
    sub.set_title("joint H")
    sub.legend()
    return _save(fig, path)


def plot_forces(res: HopResult, path: Path) -> Path:
    """Fig. 5: ground reaction Fn, Ft and the spring force during takeoff."""
    s = res.series
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(s.t * 1e3, s.normal_force, label="Fn")
    ax.plot(s.t * 1e3, s.tangential_force, label="Ft")
    ax.plot(s.t * 1e3, s.spring_force, label="spring force")
    for e in res.events:
        ax.axvline(e.t * 1e3, color="0.7", lw=0.8, ls="--")
        ax.text(e.t * 1e3, ax.get_ylim()[1] * 0.95, e.kind, rotation=90, va="top", fontsize=7)
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("force (N)")
    ax.set_title("Ground reaction and spring force (Fig. 5)")
    ax.legend()
    return _save(fig, path)


def plot_s1_q1(res: HopResult, path: Path) -> Path:
    """Fig. 6: centre of pressure s1 and foot tilt q1."""
    s = res.series
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(s.t * 1e3, s.s1, label="s1 (m)")
    ax2 = ax.twinx()
    ax2.plot(s.t * 1e3, s.q1, color="tab:orange", label="q1 (rad)")
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("s1 (m)")
    ax2.set_ylabel("q1 (rad)")
    ax.set_title("s1 and q1 during takeoff (Fig. 6)")
    fig.legend(loc="upper center")
    return _save(fig, path)


def plot_s0(res: HopResult, path: Path) -> Path:
    """Fig. 7: s0, the position of joint H (sliding)."""
    s = res.series
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(s.t * 1e3, (s.s0 - s.s0[0]) * 1e3)
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("s0 − s0(0) (mm)")
    ax.set_title("Slide of joint H (Fig. 7)")
    return _save(fig, path)


def plot_slide_map(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Fig. 8: maximum |Δs0| versus μd, one curve per μs."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for mu_s in sorted({float(r["mu_s"]) for r in rows}):
        pts = sorted((float(r["mu_d"]), float(r["slide_m"])) for r in rows if r["mu_s"] == mu_s)
        xs = [p[0] for p in pts]
        ys = [p[1] * 1e3 for p in pts]
        ax.plot(xs, ys, "o-", ms=3, label=f"μs = {mu_s:g}")
    ax.axhline(4.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("μd")
    ax.set_ylabel("max Δs0 (mm)")
    ax.set_yscale("log")
    ax.set_title("Effect of μs and μd on sliding (Fig. 8)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_trunk(res: HopResult, path_v: Path, path_a: Path) -> tuple[Path, Path]:
    """Figs. 11-12: velocity and acceleration of the trunk COM."""
    s = res.series
    t = s.t * 1e3
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, np.hypot(s.trunk_velocity[:, 0], s.trunk_velocity[:, 1]), label="|v|")
    ax.plot(t, s.trunk_velocity[:, 0], "--", label="vx")
    ax.plot(t, s.trunk_velocity[:, 1], ":", label="vz")
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("m/s")
    ax.set_title("Trunk COM velocity (Fig. 11)")
    ax.legend()
    _save(fig, path_v)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, np.hypot(s.trunk_acceleration[:, 0], s.trunk_acceleration[:, 1]), label="|a|")
    ax.plot(t, s.trunk_acceleration[:, 0], "--", label="ax")
    ax.plot(t, s.trunk_acceleration[:, 1], ":", label="az")
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("m/s²")
    ax.set_title("Trunk COM acceleration (Fig. 12)")
    ax.legend()
    return path_v, _save(fig, path_a)


def plot_charge_range(charges: Sequence[float], ranges: Sequence[float], path: Path) -> Path:
    """Hop range versus charge level."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(charges, ranges, "o-")
    ax.set_xlabel("charge level")
    ax.set_ylabel("range (m)")
    ax.set_title("Range versus charge")
    return _save(fig, path)


def write_all(  # noqa: PLR0917
    res: HopResult,
    params: HopperParams,
    slide_rows: Sequence[dict[str, Any]],
    charges: Sequence[float],
    ranges: Sequence[float],
    out: Path,
) -> list[Path]:
    """Write every figure into ``out`` and return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_stance(res, params, out / "fig04_stance.png"),
        plot_forces(res, out / "fig05_forces.png"),
        plot_s1_q1(res, out / "fig06_s1_q1.png"),
        plot_s0(res, out / "fig07_s0.png"),
        plot_slide_map(slide_rows, out / "fig08_slide_map.png"),
        *plot_trunk(res, out / "fig11_trunk_velocity.png", out / "fig12_trunk_acceleration.png"),
        plot_charge_range(
            [c for c, r in zip(charges, ranges, strict=True) if math.isfinite(r)],
            [r for r in ranges if math.isfinite(r)],
            out / "range_vs_charge.png",
        ),
    ]
    return paths
