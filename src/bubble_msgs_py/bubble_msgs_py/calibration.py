"""The cell's fixed transforms, from a calibration YAML: bubble cameras, gripper mounting.

There is no tf2 off the cell, so the extrinsics are read once from a YAML file, validated
and logged. Each bubble is described in its *apex frame*: origin at the apex of its
undeformed membrane, axes parallel to the grasp frame. The apex frames sit at
x = -w/2 (left) and x = +w/2 (right) for grasp width w, the gap between the undeformed
membranes, so

    T_grasp_camera(w) = Translation(sign * w / 2, 0, 0) @ T_apex_camera,  sign = -1 left, +1 right.

File format (lengths in metres, quaternions x, y, z, w):

    bubbles:
      left:
        camera_frame: bubble_left_camera_optical_frame
        apex_to_camera: {translation: [x, y, z], rotation: [qx, qy, qz, qw]}
      right: ...
    arm:                       # the gripper's mounting, for the arm bridge
      flange_to_grasp: {translation: [...], rotation: [...]}   # T_flange_grasp
      sensor_to_grasp: {translation: [...], rotation: [...]}   # T_sensor_grasp

The file's other sections, the cell's limits and loads (`surface`, `arm.payload`,
`arm.limits`, `gripper`), are read by `bubble_msgs_py.cell_limits`.
"""

from dataclasses import dataclass
from pathlib import Path

from bubble_msgs_py.contract import SIDES
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.se3 import (invert_transform, is_rotation, make_transform,
                                quaternion_to_matrix, transform_wrench)
import numpy as np
import yaml

# libyaml's parser where PyYAML was built with it: the calibration is read by every node at
# start-up and by each offline tool, and the pure-Python parser takes tens of milliseconds
SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)

SIDE_SIGN = {'left': -1.0, 'right': 1.0}


class CalibrationError(ValueError):
    """A calibration file that cannot be used; the text names the file and the fault."""


@dataclass(frozen=True)
class BubbleCalibration:
    """One bubble's camera extrinsics: `apex_to_camera` is T_apex_camera (4, 4), metres."""

    side: str
    camera_frame: str
    apex_to_camera: np.ndarray

    def grasp_to_camera(self, grasp_width):
        """Return T_grasp_camera (4, 4) for a grasp width (m)."""
        shift = make_transform(translation=[SIDE_SIGN[self.side] * grasp_width / 2, 0.0, 0.0])
        return shift @ self.apex_to_camera


def _transform(entry, where):
    if not isinstance(entry, dict) or set(entry) != {'translation', 'rotation'}:
        raise ValueError(f'{where} needs exactly translation and rotation')
    t = np.asarray(entry['translation'], dtype=np.float64)
    q = np.asarray(entry['rotation'], dtype=np.float64)
    if t.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(np.r_[t, q])):
        raise ValueError(f'{where} needs 3 finite translation and 4 finite rotation values')
    if abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise ValueError(f'{where} rotation quaternion has norm {np.linalg.norm(q):.4g}')
    rotation = quaternion_to_matrix(q)
    if not is_rotation(rotation):
        raise ValueError(f'{where} rotation is not a proper rotation')
    return make_transform(rotation, t)


def calibration_path(path=None):
    """Return `path`, or where it is empty or None the shipped calibration.yaml."""
    return path or config_file('bubble_msgs_py', 'calibration.yaml')


def load_calibration(path):
    """Return {side: BubbleCalibration} from a calibration YAML.

    Raises:
        CalibrationError: unreadable file, bad YAML, or a missing or invalid entry; one
            line that names the file.
    """
    document = read_document(path)
    try:
        bubbles = document['bubbles']
        calibration = {}
        for side in SIDES:
            entry = bubbles[side]
            frame = entry['camera_frame']
            if not isinstance(frame, str) or not frame:
                raise ValueError(f'bubbles.{side}.camera_frame must be a frame id')
            calibration[side] = BubbleCalibration(
                side, frame, _transform(entry['apex_to_camera'], f'bubbles.{side}.apex_to_camera'))
    except (KeyError, TypeError) as err:
        raise CalibrationError(f'{path}: missing or malformed entry {err}') from None
    except ValueError as err:
        raise CalibrationError(f'{path}: {err}') from None
    return calibration


@dataclass(frozen=True)
class ArmMounting:
    """The gripper's fixed mounting: T_flange_grasp and T_sensor_grasp, (4, 4) each, metres.

    The arm bridge converts the driver's live messages with it, and the readers of bags
    recorded on a cell the recorded ones, so both give the same grasp pose and wrench.
    """

    flange_to_grasp: np.ndarray
    sensor_to_grasp: np.ndarray

    def __post_init__(self):
        # the inverses, once: the arm bridge converts every message of a 1 kHz driver
        object.__setattr__(self, '_grasp_to_flange', invert_transform(self.flange_to_grasp))
        object.__setattr__(self, '_grasp_to_sensor', invert_transform(self.sensor_to_grasp))

    def grasp_pose(self, flange_pose):
        """Return T_base_grasp (4, 4) of a measured T_base_flange (4, 4)."""
        return np.asarray(flange_pose, dtype=np.float64) @ self.flange_to_grasp

    def flange_pose(self, grasp_pose):
        """Return T_base_flange (4, 4) of a T_base_grasp (4, 4): the flange target of a grasp."""
        return np.asarray(grasp_pose, dtype=np.float64) @ self._grasp_to_flange

    def grasp_wrench(self, sensor_wrench):
        """Return the wrench (6,) at the grasp frame of one (6,) in the force sensor's frame.

        Force (N) then torque (N m), each about its frame's origin.
        """
        return transform_wrench(sensor_wrench, self._grasp_to_sensor)


def load_arm_mounting(path):
    """Return the `ArmMounting` of a calibration YAML's `arm` section.

    Raises:
        CalibrationError: as `load_calibration`, and when the file has no `arm` section.
    """
    document = read_document(path)
    try:
        arm = document['arm']
        return ArmMounting(*(_transform(arm[key], f'arm.{key}')
                             for key in ('flange_to_grasp', 'sensor_to_grasp')))
    except (KeyError, TypeError) as err:
        raise CalibrationError(f'{path}: missing or malformed entry {err}') from None
    except ValueError as err:
        raise CalibrationError(f'{path}: {err}') from None


def read_document(path):
    """Return a calibration YAML's document; CalibrationError names the file and the fault."""
    path = Path(path)
    try:
        return yaml.load(path.read_text(), Loader=SAFE_LOADER)
    except OSError as err:
        raise CalibrationError(f'{path}: cannot read calibration: {err.strerror}') from None
    except yaml.YAMLError as err:
        raise CalibrationError(f'{path}: not valid YAML: {str(err).splitlines()[0]}') from None


def describe(calibration):
    """Return a multi-line text of the extrinsics, for the log at start-up."""
    lines = []
    for side, cal in calibration.items():
        t = cal.apex_to_camera[:3, 3]
        lines.append(f'{side}: {cal.camera_frame} at {np.round(t, 4).tolist()} m from the apex')
    return '\n'.join(lines)
