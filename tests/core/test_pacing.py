"""The driver's rest pacing: full rate while anything moves or is unknown, slow at rest."""

from __future__ import annotations

import math

import pytest

from hopper_core.drivers.pacing import RestPacer, at_rest
from hopper_core.errors import CommandError
from hopper_core.robot.servo import ServoReading


def reading(**kw: object) -> ServoReading:
    base: dict[str, object] = dict(id=1, name="a", mode=0, online=True, velocity=0.0)
    base.update(kw)
    return ServoReading(**base)  # type: ignore[arg-type]


def test_rest_needs_every_servo_known_still() -> None:
    assert at_rest([reading(), reading(id=2, velocity=-0.01)])
    assert not at_rest([reading(), reading(id=2, velocity=0.3)])
    assert not at_rest([reading(moving=True)])
    assert not at_rest([reading(online=False)])
    assert not at_rest([reading(velocity=math.nan)])  # unknown is not rest


def test_polls_at_full_rate_until_rest_then_slow_and_fast_again_on_a_command() -> None:
    pacer = RestPacer(rest_period_s=0.1, rest_after_s=1.0)
    period = 0.02
    t = [i * period for i in range(200)]  # 4 s of a 50 Hz loop
    polls_moving = sum(pacer.due(x, still=False) for x in t[:50])
    assert polls_moving == 50 and not pacer.resting
    polls_rest = sum(pacer.due(x, still=True) for x in t[50:100])  # 1 s at rest
    assert pacer.resting and 9 <= polls_rest <= 11
    pacer.commanded(t[100])
    polls_after = sum(pacer.due(x, still=True) for x in t[100:150])  # still, but commanded
    assert polls_after == 50  # rest_after_s of full rate after a command
    assert 9 <= sum(pacer.due(x, still=True) for x in t[150:200]) <= 11


def test_bad_periods_are_refused() -> None:
    with pytest.raises(CommandError, match="rest period"):
        RestPacer(rest_period_s=0.0)
