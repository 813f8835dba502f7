"""Shared helpers of the benchmark scripts: timing, the torch device check."""

import statistics
import sys
import time


def median_ms(function, rounds):
    """Return the median wall time of `rounds` calls of `function`, milliseconds."""
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def check_device(device):
    """Return the name of the torch device `device` resolves to; exit in one line if none.

    'auto': CUDA where torch has it, else 'cpu'; or 'cpu', 'cuda', 'cuda:1', ...
    """
    import torch
    from bubble_perception.device import resolve_device
    try:
        resolved = resolve_device(device)
        torch.empty(1, device=resolved)
    except (RuntimeError, ValueError) as err:
        sys.exit(f'error: --device {device}: {str(err).splitlines()[0]}')
    return str(resolved)
