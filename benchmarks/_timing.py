"""Timing helper shared by the benchmark scripts (run them as ``python benchmarks/<script>.py``)."""

from __future__ import annotations

import statistics
import time


def median_time(fn, repeat: int, clock=time.perf_counter) -> float:
    """Median time of ``fn()`` over ``repeat`` calls, after one warm-up call (seconds): wall time, or
    CPU time with ``clock=time.process_time``."""
    fn()
    ts = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return statistics.median(ts)
