"""The armed charge's takeoff, computed before the release.

A jump is a pure function of :attr:`~hopper_core.world.hopper.JumpRequest.model_inputs`
(charge, gravity, friction). While the robot is locked with the screw at rest those inputs
are fixed, so a simulator can compute the takeoff ahead on a worker and have it ready when the
pawl trips: the released robot then leaves the ground on time, however long the model takes
on a loaded machine. Both simulator faces (the ROS sim node and the wire face) use this one.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from hopper_core.dynamics.result import HopResult
from hopper_core.world.hopper import END_STOP_TOLERANCE, HopperWorld, JumpRequest

Inputs = tuple[float, float, float, float]


class TakeoffAhead:
    """At most one takeoff computed ahead, keyed by its model inputs."""

    def __init__(
        self, world: HopperWorld, start: Callable[[JumpRequest], Future[HopResult]]
    ) -> None:
        self._world = world
        self._start = start  # runs the takeoff of a request off this thread (thread or process)
        self._ahead: tuple[Inputs, Future[HopResult]] | None = None
        self.hits = 0  # releases that found their takeoff computed ahead

    def update(self) -> None:
        """Armed, screw at rest, charged: start the takeoff this charge would make (once)."""
        world = self._world
        if not world.screw_still:
            return
        request = world.armed_request()
        if request is None or request.charge <= END_STOP_TOLERANCE:
            return  # not armed, or crouched before charging: no hop releases there
        if self._ahead is not None and self._ahead[0] == request.model_inputs:
            return
        self.cancel()
        self._ahead = (request.model_inputs, self._start(request))

    def take(self, inputs: Inputs) -> Future[HopResult] | None:
        """The takeoff computed for ``inputs`` (counted), or None; any other one is dropped."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None and ahead[0] == inputs:
            self.hits += 1
            return ahead[1]
        if ahead is not None:
            ahead[1].cancel()
        return None

    def cancel(self) -> None:
        if self._ahead is not None:
            self._ahead[1].cancel()
            self._ahead = None


def result_or_none(future: Future[Any] | None) -> Any:
    """A finished-or-running future's result; None if there is none or it failed/was cancelled."""
    if future is None:
        return None
    try:
        return future.result()
    except Exception:  # the caller computes the takeoff itself (and reports its error)
        return None
