"""The armed charge's takeoff computed before the release, keyed by its model inputs."""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from hopper_core.world.ahead import TakeoffAhead, result_or_none


@dataclass
class Request:
    charge: float

    @property
    def model_inputs(self) -> tuple[float, float, float, float]:
        return (self.charge, 9.81, 1.1, 0.7)


@dataclass
class FakeWorld:
    """What TakeoffAhead reads of a HopperWorld: armed or not, the screw, the model."""

    armed: float | None = None
    screw_still: bool = True
    computed: list[float] = field(default_factory=list)

    def armed_request(self) -> Request | None:
        return None if self.armed is None else Request(self.armed)

    def compute_jump(self, request: Request) -> Any:
        self.computed.append(request.charge)
        return f"takeoff at {request.charge}"


def test_computed_once_while_armed_and_still_and_taken_by_its_inputs() -> None:
    world = FakeWorld()
    with ThreadPoolExecutor(1) as pool:
        ahead = TakeoffAhead(world, lambda r: pool.submit(world.compute_jump, r))  # type: ignore[arg-type]
        ahead.update()  # not armed: nothing
        world.armed, world.screw_still = 0.6, False
        ahead.update()  # still charging: nothing
        world.screw_still = True
        ahead.update()
        ahead.update()  # the same inputs: not computed again
        future = ahead.take((0.6, 9.81, 1.1, 0.7))
        assert result_or_none(future) == "takeoff at 0.6"
        assert world.computed == [0.6] and ahead.hits == 1
        assert ahead.take((0.6, 9.81, 1.1, 0.7)) is None  # taken once


def test_a_changed_charge_drops_the_old_takeoff() -> None:
    world = FakeWorld(armed=0.5)
    with ThreadPoolExecutor(1) as pool:
        ahead = TakeoffAhead(world, lambda r: pool.submit(world.compute_jump, r))  # type: ignore[arg-type]
        ahead.update()
        world.armed = 0.7  # charged on
        ahead.update()
        assert ahead.take((0.5, 9.81, 1.1, 0.7)) is None  # another release: not this one
        assert ahead.hits == 0
    world.armed = 0.001  # crouched, not charged: no hop releases there
    ahead = TakeoffAhead(world, lambda r: Future())  # type: ignore[arg-type]
    ahead.update()
    assert ahead.take((0.001, 9.81, 1.1, 0.7)) is None


def test_a_failed_or_cancelled_takeoff_reads_as_none() -> None:
    failed: Future[int] = Future()
    failed.set_exception(RuntimeError("model failed"))
    cancelled: Future[int] = Future()
    cancelled.cancel()
    assert result_or_none(failed) is None and result_or_none(cancelled) is None
    assert result_or_none(None) is None
