"""The torch device of the batched work: 'auto' picks CUDA where torch can use it.

The lowest package of the cell that imports torch: the perception, the dynamics models,
the controller and the benchmarks all resolve a device name here, so that 'auto' means
the same everywhere. bubble_msgs_py keeps the name's syntax (`DEVICE_PATTERN`) without
torch, for the nodes' parameter check.
"""

import re

from bubble_msgs_py.parameters import DEVICE_PATTERN
import torch


def resolve_device(name='auto'):
    """Return the torch.device of 'auto', 'cpu', 'cuda' or 'cuda:N'.

    'auto' is CUDA when `torch.cuda.is_available()`, else the CPU. A torch.device passes
    through as it is.

    Raises:
        ValueError: one line: a name not of that form, or a CUDA device that this
            machine's torch cannot use (no CUDA, or no device N).
    """
    if isinstance(name, torch.device):
        return name
    text = str(name).strip()
    if re.fullmatch(DEVICE_PATTERN, text) is None:
        raise ValueError(f"device {name!r}: not one of 'auto', 'cpu', 'cuda', 'cuda:N'")
    if text == 'auto':
        return torch.device('cuda' if torch.cuda.is_available() else 'cpu')
    device = torch.device(text)
    if device.type == 'cuda':
        if not torch.cuda.is_available():
            raise ValueError(f'device {text!r}: CUDA is not available on this machine '
                             f'(torch {torch.__version__})')
        count = torch.cuda.device_count()
        if device.index is not None and device.index >= count:
            raise ValueError(f'device {text!r}: this machine has {count} CUDA device(s)')
    return device


def describe_device(device):
    """Return a one-line description of a torch.device for a log: 'cuda:0 (NVIDIA ...)'."""
    device = resolve_device(device)
    if device.type != 'cuda':
        return str(device)
    index = device.index if device.index is not None else torch.cuda.current_device()
    return f'cuda:{index} ({torch.cuda.get_device_name(index)})'
