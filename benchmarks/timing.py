"""Shared timing helper of the benchmark scripts."""

import statistics
import time


def median_ms(function, rounds):
    """Return the median wall time of `rounds` calls of `function`, milliseconds."""
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3
