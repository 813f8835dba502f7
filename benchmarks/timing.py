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
    """Exit with one line unless torch can use `device` ('cpu', 'cuda', 'cuda:1', ...)."""
    import torch
    if device.startswith('cuda') and not torch.cuda.is_available():
        sys.exit(f'error: --device {device}: CUDA is not available on this machine '
                 f'(torch {torch.__version__})')
    try:
        torch.empty(1, device=device)
    except (RuntimeError, ValueError) as err:
        sys.exit(f'error: --device {device}: {str(err).splitlines()[0]}')
