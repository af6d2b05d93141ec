"""Wall-time measurement shared by the benchmarks (each a script run from this folder)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def timed(n: int, fn: Callable[[], object]) -> tuple[float, float]:
    """(best, median) wall time in s of ``n`` calls."""
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def row(name: str, best_median: tuple[float, float], digits: int = 2) -> None:
    """One benchmark line: best and median in ms."""
    best, median = best_median
    w = 6 + digits
    print(
        f"  {name:<44s} best {best * 1e3:{w}.{digits}f} ms   median {median * 1e3:{w}.{digits}f} ms"
    )
