"""An independent integrator for validation: SciPy ``solve_ivp`` on the same index-1 ODE.

The contact-mode logic (events, transitions) is shared with the Newmark driver; the time
stepping is SciPy's (Radau, DOP853, ...), restarted at every located event after projecting
onto the new mode's constraints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from hopper_core.dynamics.model import ContactMode, HopperDynamics, index1_rhs
from hopper_core.dynamics.newmark import StepRecord, _transition, event_values
from hopper_core.errors import DynamicsError
from hopper_core.mechanism.linkage import NQ

__all__ = ["ReferenceResult", "reference_takeoff"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceResult:
    """Liftoff record, the event sequence and SciPy's count of right-hand-side calls."""

    liftoff: StepRecord
    events: tuple[tuple[float, str], ...]
    rhs_evaluations: int


def _record(dyn: HopperDynamics, t: float, x: FloatArray, mode: ContactMode) -> StepRecord:
    q = np.array(x[:NQ])
    v = np.array(x[NQ:])
    a, f = dyn.solve(q, v, mode)
    return StepRecord(t, q, v, a, f, mode)


def reference_takeoff(  # noqa: PLR0917
    dyn: HopperDynamics,
    start: StepRecord,
    method: str = "Radau",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_max_s: float = 2.0,
) -> ReferenceResult:
    """Integrate release → liftoff with ``solve_ivp`` and terminal events for mode changes."""
    rec = start
    events: list[tuple[float, str]] = []
    nfev = 0
    for _ in range(50):
        mode = rec.mode
        kinds = list(event_values(dyn, rec))

        def make(kind: str, mode: ContactMode = mode) -> Callable[[float, FloatArray], float]:
            def g(t: float, x: FloatArray, *_: object) -> float:
                return event_values(dyn, _record(dyn, t, x, mode))[kind]

            g.terminal = True  # type: ignore[attr-defined]
            g.direction = -1.0  # type: ignore[attr-defined]
            return g

        sol = solve_ivp(
            index1_rhs,
            (rec.t, t_max_s),
            np.concatenate([rec.q, rec.v]),
            method=method,
            rtol=rtol,
            atol=atol,
            args=(mode, dyn),
            events=[make(k) for k in kinds],
        )
        nfev += int(sol.nfev)
        if sol.status != 1:
            raise DynamicsError(f"reference integration ended without an event: {sol.message}")
        fired = [(float(te[0]), kinds[i]) for i, te in enumerate(sol.t_events) if len(te)]
        t_ev, kind = min(fired)
        x_ev = next(ye[0] for ye in sol.y_events if len(ye))
        for i, te in enumerate(sol.t_events):
            if len(te) and float(te[0]) == t_ev:
                x_ev = sol.y_events[i][0]
        at = _record(dyn, t_ev, x_ev, mode)
        events.append((t_ev, kind))
        if kind == "liftoff":
            return ReferenceResult(at, tuple(events), nfev)
        new_mode, v_plus = _transition(dyn, at, kind)
        q_p, v_p = dyn.project(at.q, v_plus, new_mode)
        rec = _record(dyn, t_ev, np.concatenate([q_p, v_p]), new_mode)
        if new_mode.airborne:
            return ReferenceResult(rec, tuple(events), nfev)
    raise DynamicsError("too many mode changes in the reference integration")
