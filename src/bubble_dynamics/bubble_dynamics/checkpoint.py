"""Model checkpoints: one file per model, loadable with torch.load(weights_only=True).

A checkpoint holds only tensors and plain values: the format name and version, the package
version, the model kind and task, whether its grasp-pose correction was trained and what
its pose readout reads (absent or False: neither was trained), the training configuration,
the validation metrics and the state dict (weights, normalisation buffers, the frozen
autoencoder). Loading checks each of them and fails with one line that names the file and
the mismatch.
"""

from pathlib import Path

from bubble_dynamics.models import make_model, MODEL_KINDS, TactileAutoencoder
from bubble_msgs_py.resources import config_file
from bubble_perception.device import resolve_device
import torch

FORMAT = 'bubble_dynamics/checkpoint'
CHECKPOINT_VERSION = 1
PACKAGE_VERSION = '0.1.0'
# what a checkpoint's pose readout reads (models.PoseReadout); False: it has none
READOUT_TARGET = 'axis'


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and the reason."""


def save_checkpoint(path, model, task, config=None, metrics=None):
    """Write a model's checkpoint to `path` (atomically); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    content = {'format': FORMAT, 'version': CHECKPOINT_VERSION,
               'package_version': PACKAGE_VERSION, 'kind': model.kind, 'task': task,
               'has_autoencoder': model.autoencoder is not None,
               'grasp_correction': bool(model.grasp_correction),
               'pose_readout': READOUT_TARGET if model.readout is not None else False,
               'config': dict(config or {}), 'metrics': dict(metrics or {}),
               'state_dict': {k: v.detach().cpu().clone() for k, v in
                              model.state_dict().items()}}
    temporary = path.with_suffix('.tmp')
    torch.save(content, temporary)
    temporary.replace(path)
    return path


def read_checkpoint(path):
    """Return a checkpoint's content dict, checked for format and version."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: no such checkpoint file')
    try:
        content = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as err:  # noqa: B902 - torch raises many kinds on a damaged file
        raise CheckpointError(f'{path}: not a loadable checkpoint ({type(err).__name__}: '
                              f'{str(err).splitlines()[0][:120]})') from None
    if not isinstance(content, dict) or content.get('format') != FORMAT:
        raise CheckpointError(f'{path}: not a bubble_dynamics checkpoint')
    if content.get('version') != CHECKPOINT_VERSION:
        raise CheckpointError(f'{path}: checkpoint version {content.get("version")}, this '
                              f'software reads version {CHECKPOINT_VERSION}; retrain or '
                              'use a matching release')
    if content.get('kind') not in MODEL_KINDS:
        raise CheckpointError(f'{path}: unknown model kind {content.get("kind")!r}')
    return content


def load_checkpoint(path, kind=None, task=None, device='cpu', readout=True):
    """Return (model in eval mode, content) of a checkpoint; check kind and task if given.

    `readout` False: the model without its pose readout, if it has one (its dynamics, for
    a readout to be fitted again).
    """
    path = Path(path)
    content = read_checkpoint(path)
    for name, expected in (('kind', kind), ('task', task)):
        if expected is not None and content[name] != expected:
            raise CheckpointError(f'{path}: a {content[name]!r} checkpoint, expected '
                                  f'{name} {expected!r}')
    state_dict = content['state_dict']
    if not readout:
        state_dict = {k: v for k, v in state_dict.items() if not k.startswith('readout.')}
    target = content.get('pose_readout', False) if readout else False
    if target not in (False, READOUT_TARGET):
        raise CheckpointError(f'{path}: its pose readout reads the tool angle, this software '
                              "reads the tool's axis; refit it: train --dynamics-from "
                              f'{path.parent} --autoencoder {path} --models {content["kind"]} '
                              '--bags ...')
    autoencoder = TactileAutoencoder() if content['has_autoencoder'] else None
    model = make_model(content['kind'], autoencoder,
                       grasp_correction=bool(content.get('grasp_correction', False)),
                       pose_readout=target == READOUT_TARGET)
    try:
        model.load_state_dict(state_dict)
    except RuntimeError as err:
        first = str(err).splitlines()[1:2] or [str(err)]
        raise CheckpointError(f'{path}: weights do not fit the {content["kind"]} model '
                              f'({first[0].strip()[:120]})') from None
    return model.to(resolve_device(device)).eval(), content


def shipped_checkpoint(task, kind):
    """Return the path of the checkpoint shipped for a task and a model kind.

    `config/checkpoints/<task>_<kind>.pt` of bubble_dynamics, as `make dynamics` writes them.

    Raises:
        FileNotFoundError: none is shipped; the text lists where it looked.
    """
    return config_file('bubble_dynamics', f'checkpoints/{task}_{kind}.pt')
