"""StreamHealth: rate and staleness from caller-supplied times."""

from __future__ import annotations

import math

import pytest

from hopper_core.health import Level, StreamHealth


def test_no_message_is_stale() -> None:
    report = StreamHealth(50.0, 0.5).report(10.0)
    assert report.level is Level.STALE
    assert report.count == 0
    assert math.isinf(report.age_s)


def test_nominal_rate_is_ok_and_measured() -> None:
    health = StreamHealth(50.0, 0.5)
    for i in range(100):
        health.arrived(i * 0.02)
    report = health.report(99 * 0.02 + 0.01)
    assert report.level is Level.OK
    assert report.rate_hz == pytest.approx(50.0, rel=1e-9)
    assert report.count == 100


def test_slow_stream_warns() -> None:
    health = StreamHealth(50.0, 0.5)
    for i in range(20):
        health.arrived(i * 0.1)  # 10 Hz, below half of 50 Hz
    assert health.report(1.95).level is Level.WARN


def test_silence_longer_than_threshold_is_stale_and_recovers() -> None:
    health = StreamHealth(50.0, 0.5)
    for i in range(10):
        health.arrived(i * 0.02)
    assert health.report(0.18 + 0.49).level is not Level.STALE
    assert health.report(0.18 + 0.51).level is Level.STALE
    for i in range(60):
        health.arrived(1.0 + i * 0.02)
    assert health.report(2.2).level is Level.OK


@pytest.mark.parametrize("rate", [0.0, -1.0, math.nan, math.inf])
def test_bad_expected_rate_is_refused(rate: float) -> None:
    with pytest.raises(ValueError, match="expected_rate_hz"):
        StreamHealth(rate, 0.5)
