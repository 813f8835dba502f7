"""Transition datasets (s_t, z, a_t, s_t+1) built from the collector's bags (appendix A.2).

A bag from `collector` holds, per settled state, the depth images of both bubbles, wrench,
grasp pose, width and tool pose, followed by a marker; the empty-membrane reference frames
come first; the action of each step is in its 'action' marker. This module replays the
markers, runs the perception's membrane signature on every observation (the reference
from the bag's own frames; depth undistorted by its camera_info, as the deformation node
does) and pairs consecutive observations of each kept sequence. A bag recorded on a cell
with the drivers' topics is read through `CellBag` (topic map, grasp pose from /tf, the
wrench at the grasp frame).

Per transition: tactile maps (2, 20, 25) m, wrench (6,), grasp pose (6,) (position +
axis-angle), tool pose (6,) (NaN where the bag has none), action (4,), the same state one
step later, and the index of its tool model in `models` (T, P, 3); `tool_names` (T) names
each model, from the bag's 'sequence' markers (the collector's `tool`; '' where none is
recorded; a bag holds one model, so its most common name). Built datasets are cached
(torch.save: tensors and the names) under the perception cache folder, keyed by the bags'
sizes and modification times and DATASET_VERSION.
"""

from dataclasses import dataclass, fields
import hashlib
from pathlib import Path

from bubble_msgs_py import contract
from bubble_msgs_py.bag import CellBag, CellBagSettings
from bubble_msgs_py.calibration import calibration_path, load_calibration
from bubble_msgs_py.camera_info import camera_info_to_intrinsics
from bubble_msgs_py.cell_limits import load_task_frame
from bubble_msgs_py.image import depth_image_to_metres
from bubble_msgs_py.markers import parse_marker
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, wrench_stamped_to_vector
from bubble_msgs_py.se3 import invert_transform, matrix_to_pose6
from bubble_perception.closest_point_field import default_cache_dir
from bubble_perception.signature import MembraneSignature
from bubble_perception.undistortion import Undistorter
import numpy as np
import torch

DATASET_VERSION = 3
MODEL_POINTS = 512  # tool model points per object for the PointNet embedding
MARKER_TOPIC = contract.COLLECTOR_MARKER.name
TOOL_POSE_TOPICS = (contract.SIM_TOOL_POSE.name, contract.TOOL_POSE.name)


PER_MODEL = ('models', 'tool_names')


class DatasetError(ValueError):
    """A bag that cannot give transitions; the message names it and says why."""


@dataclass
class Transitions:
    """N transitions; see the module docstring for the fields' shapes and units."""

    tactile: torch.Tensor
    wrench: torch.Tensor
    grasp_pose: torch.Tensor
    tool_pose: torch.Tensor
    action: torch.Tensor
    next_tactile: torch.Tensor
    next_wrench: torch.Tensor
    next_grasp_pose: torch.Tensor
    next_tool_pose: torch.Tensor
    tool: torch.Tensor
    models: torch.Tensor
    tool_names: list

    def __len__(self):
        return len(self.action)

    def subset(self, index):
        """Return the transitions at `index` (a tensor of indices), sharing `models`."""
        values = {f.name: getattr(self, f.name)[index] for f in fields(self)
                  if f.name not in PER_MODEL}
        return Transitions(**values, models=self.models, tool_names=self.tool_names)

    def split(self, validation=0.2, seed=0):
        """Return (train, validation): the paper's 80/20 split, shuffled with a seed."""
        order = torch.randperm(len(self), generator=torch.Generator().manual_seed(seed))
        count = int(round(len(self) * validation))
        return self.subset(order[count:]), self.subset(order[:count])

    @staticmethod
    def concatenate(parts):
        """Return one dataset of several (tool models merged, indices renumbered)."""
        models, names = [], []
        values = {f.name: [] for f in fields(Transitions) if f.name not in PER_MODEL}
        for part in parts:
            for name in values:
                value = getattr(part, name)
                values[name].append(value + len(models) if name == 'tool' else value)
            models.extend(part.models)
            names.extend(part.tool_names)
        return Transitions(**{k: torch.cat(v) for k, v in values.items()},
                           models=torch.stack(models), tool_names=names)


def _bag_key(paths, settings=CellBagSettings()):
    digest = hashlib.sha256(str(DATASET_VERSION).encode())
    digest.update(repr(settings).encode())
    for path in paths:
        # the bag's own files: a later run's bag inside its folder (run_NNN) is not its part
        for file in sorted(p for p in Path(path).iterdir() if p.is_file()):
            stat = file.stat()
            digest.update(f'{file.name}:{stat.st_size}:{stat.st_mtime_ns}'.encode())
    return digest.hexdigest()[:24]


def load_transitions(paths, cache_dir=None, calibration_file=None, settings=CellBagSettings()):
    """Return the `Transitions` of collector bags (folders), built or from the cache.

    `settings`: how to read bags recorded on a cell (`CellBagSettings`: topic map, the
    arm's calibration); the default reads the contract's topics.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise DatasetError('no bags given')
    parts = []
    for path in paths:
        cache = None if cache_dir is False else (
            Path(cache_dir or default_cache_dir())
            / f'transitions_{_bag_key([path], settings)}.pt')
        if cache is not None and cache.exists():
            try:
                parts.append(Transitions(**torch.load(cache, weights_only=True)))
                continue
            except (OSError, RuntimeError, TypeError, EOFError):
                pass  # a damaged cache file is rebuilt
        part = transitions_from_bag(path, calibration_file, settings)
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            temporary = cache.with_suffix('.tmp')
            torch.save({f.name: getattr(part, f.name) for f in fields(part)}, temporary)
            temporary.replace(cache)
        parts.append(part)
    return Transitions.concatenate(parts)


class _Replay:
    """Walks a collector bag's messages and markers; keeps observations and actions."""

    def __init__(self, path):
        self.path = path
        self.latest, self.intrinsics = {}, {}
        self.reference = {'left': [], 'right': []}
        self.observations, self.actions, self.discarded = {}, {}, set()
        self.tools = {}  # sequence: the tool its marker names
        self.model = None

    def handle(self, topic, msg):
        if topic == MARKER_TOPIC:
            self._on_marker(parse_marker(msg.data))
        elif topic == contract.TOOL_MODEL.name:
            if self.model is None:
                self.model = point_cloud_to_xyz(msg)
        elif topic in (contract.CAMERA_INFO['left'].name, contract.CAMERA_INFO['right'].name):
            self.intrinsics['left' if 'left' in topic else 'right'] = \
                camera_info_to_intrinsics(msg)
        elif topic in (contract.DEPTH_IMAGE['left'].name, contract.DEPTH_IMAGE['right'].name):
            self.latest['left' if 'left' in topic else 'right'] = depth_image_to_metres(msg)
        elif topic == contract.WRENCH.name:
            self.latest['wrench'] = wrench_stamped_to_vector(msg)
        elif topic == contract.GRASP_POSE.name:
            self.latest['grasp_pose'] = pose_stamped_to_matrix(msg)
        elif topic == contract.GRIPPER_WIDTH.name:
            self.latest['width'] = float(msg.data)
        elif topic in TOOL_POSE_TOPICS:
            self.latest['tool_pose'] = pose_stamped_to_matrix(msg)

    def _on_marker(self, mark):
        event = mark['event']
        if event == 'reference':
            for side in contract.SIDES:
                self.reference[side].append(np.array(self.latest[side]))
        elif event == 'observation':
            self.observations[(mark['sequence'], mark['step'])] = dict(self.latest)
        elif event == 'action':
            self.actions[(mark['sequence'], mark['step'])] = np.asarray(mark['action'])
        elif event == 'discard':
            self.discarded.add(mark['sequence'])
        elif event == 'sequence':
            self.tools[mark['sequence']] = mark.get('tool', '')


def transitions_from_bag(path, calibration_file=None, settings=CellBagSettings()):
    """Return the `Transitions` of one collector bag (see the module docstring).

    `calibration_file`: the cameras' extrinsics; `settings`: as `load_transitions`', its
    calibration file's surface also the task frame the grasp poses are taken into
    (`bubble_msgs_py.cell_limits.task_frame`), where the models see them.
    """
    path = Path(path)
    replay = _Replay(path)
    with CellBag(path, settings) as reader:
        if MARKER_TOPIC not in reader.topics:
            raise DatasetError(f'{path}: no {MARKER_TOPIC} topic: not a collector bag')
        for message in reader.messages():
            try:
                replay.handle(message.topic, message.data)
            except (KeyError, ValueError) as err:
                raise DatasetError(f'{path}: bad {message.topic} message: {err}') from None
    if replay.model is None:
        raise DatasetError(f'{path}: no tool model ({contract.TOOL_MODEL.name})')
    if len(replay.reference['left']) == 0 or len(replay.intrinsics) < 2:
        raise DatasetError(f'{path}: no reference frames or camera_info: the membranes '
                           'cannot be processed')
    calibration = load_calibration(calibration_path(calibration_file))
    task_from_base = invert_transform(load_task_frame(calibration_path(
        settings.calibration_file)))
    # the camera_info of the images, as the deformation node undistorts them
    undistort = _undistorted_by(replay.intrinsics)
    signature = MembraneSignature(replay.intrinsics, calibration)
    signature.set_reference({side: [undistort(side, depth) for depth in frames]
                             for side, frames in replay.reference.items()})
    pairs = [(key, (key[0], key[1] + 1)) for key in sorted(replay.actions)
             if key[0] not in replay.discarded and key in replay.observations
             and (key[0], key[1] + 1) in replay.observations]
    if not pairs:
        raise DatasetError(f'{path}: no complete transition (observation, action, '
                           'observation) in a kept sequence')
    states = {}
    for key in {k for pair in pairs for k in pair}:
        observation = dict(replay.observations[key])
        for side in contract.SIDES:
            observation[side] = undistort(side, observation[side])
        observation['grasp_pose'] = task_from_base @ observation['grasp_pose']
        states[key] = _state(signature, observation)
    columns = {name: [] for name in ('tactile', 'wrench', 'grasp_pose', 'tool_pose')}
    nexts = {name: [] for name in columns}
    for before, after in pairs:
        for name in columns:
            columns[name].append(states[before][name])
            nexts[name].append(states[after][name])
    rng = np.random.default_rng(0)
    model = replay.model[rng.choice(len(replay.model), MODEL_POINTS,
                                    replace=len(replay.model) < MODEL_POINTS)]
    as_tensor = lambda values: torch.as_tensor(np.stack(values), dtype=torch.float32)  # noqa
    return Transitions(
        **{name: as_tensor(values) for name, values in columns.items()},
        action=as_tensor([replay.actions[before] for before, _ in pairs]),
        **{f'next_{name}': as_tensor(values) for name, values in nexts.items()},
        tool=torch.zeros(len(pairs), dtype=torch.long),
        models=torch.as_tensor(model, dtype=torch.float32)[None],
        tool_names=[_tool_name([replay.tools.get(before[0], '') for before, _ in pairs])])


def _undistorted_by(intrinsics):
    """Return undistort(side, depth (H, W) m) by each side's camera_info (`Undistorter`)."""
    undistorter = Undistorter()
    return lambda side, depth: undistorter.undistort(depth, intrinsics[side])


def _tool_name(names):
    """Return the most common of the kept transitions' tool names (the first on a tie)."""
    return max(dict.fromkeys(names), key=names.count)


def _state(signature, observation):
    frame = signature.process({s: observation[s] for s in contract.SIDES},
                              observation['width'])
    tool = observation.get('tool_pose')
    return {'tactile': frame.tactile.numpy(), 'wrench': observation['wrench'],
            'grasp_pose': matrix_to_pose6(observation['grasp_pose']),
            'tool_pose': matrix_to_pose6(tool) if tool is not None else np.full(6, np.nan)}
