"""What the benchmarks share: the median of timed calls after warm-up."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_ms(fn: Callable[[], object], repeats: int, warm_up: int = 3) -> float:
    """Median milliseconds of `repeats` calls of `fn`, after `warm_up` untimed ones."""
    for _ in range(warm_up):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(1000 * (time.perf_counter() - start))
    return statistics.median(times)
