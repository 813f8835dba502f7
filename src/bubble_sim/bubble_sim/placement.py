"""Where the simulated cell's world lies in the arm's base frame, and its calibration there.

The simulated cell computes in its own world (the grasp plane x = 0, the table z = 0). A
cell's `base_link` is seldom that: its table top is at some height and the base is turned
against the grasp plane. `placement` is T_base_world of `table_height` (m) and
`base_yaw_deg`; `placed_calibration` writes the calibration YAML whose base-frame entries
(the surface, the arm limits' boxes and nominal rotation) follow the world there, which
every node of the suite then takes as `calibration_file` (`placed_calibration_file`, as
sim.launch.py and the closed loop write it); `placed_surface` gives an
in-process user the surface and task frame that file holds. `EXPERIMENT_PLACEMENT` is
where the experiments stand the cell unless told otherwise: not at the origin, so that a
frame error in anything that says "up" or "surface" shows in their results. No ROS.
"""

import math
from pathlib import Path
import tempfile

from bubble_msgs_py.calibration import calibration_path, read_document
from bubble_msgs_py.cell_limits import load_arm_limits, Surface, task_frame
from bubble_msgs_py.se3 import (axis_angle_to_matrix, make_transform, matrix_to_quaternion,
                                quaternion_to_matrix)
import numpy as np
import yaml


# (table_height m, base_yaw_deg deg): the table top 5 cm above base_link, the base turned
# 30 degrees against the grasp plane
EXPERIMENT_PLACEMENT = (0.05, 30.0)


def placement(table_height=0.0, base_yaw_deg=0.0):
    """Return T_base_world (4, 4): the world turned `base_yaw_deg` about z, its table raised."""
    return make_transform(axis_angle_to_matrix([0.0, 0.0, math.radians(base_yaw_deg)]),
                          [0.0, 0.0, table_height])


def is_identity(transform):
    """Return whether a placement (4, 4) leaves the world where base_link is."""
    return bool(np.allclose(transform, np.eye(4), atol=1e-12))


def _placed_box(box, transform):
    """Return the axis-aligned {min, max} around a {min, max} box moved by `transform`."""
    low, high = np.asarray(box['min'], float), np.asarray(box['max'], float)
    corners = np.array([[(low, high)[(k >> axis) & 1][axis] for axis in range(3)]
                        for k in range(8)])
    moved = corners @ transform[:3, :3].T + transform[:3, 3]
    return {'min': _floats(moved.min(0)), 'max': _floats(moved.max(0))}


def _floats(values):
    return [round(float(v), 9) for v in values]


def placed_calibration(transform, path, source=None):
    """Write the calibration YAML of a world placed at `transform` (T_base_world) to `path`.

    `source`: the calibration of the world at the origin (None: the shipped one). Its
    `surface` and the `arm.limits` boxes and nominal rotation are moved into base_link;
    everything else (cameras, mounting, gripper, the grasp-frame gripper points) is in
    frames that move with the gripper and is copied. Returns `path`.

    Raises:
        CalibrationError: `source` cannot be read.
    """
    document = read_document(calibration_path(source))
    surface = Surface(*(np.asarray(document['surface'][key], float)
                        for key in ('point', 'normal'))).moved(transform)
    document['surface'] = {'point': _floats(surface.point), 'normal': _floats(surface.normal)}
    limits = document['arm']['limits']
    for name in ('flange_box', 'grasp_box'):
        limits[name] = _placed_box(limits[name], transform)
    nominal = quaternion_to_matrix(limits['nominal_rotation'])
    limits['nominal_rotation'] = _floats(matrix_to_quaternion(transform[:3, :3] @ nominal))
    with open(path, 'w') as stream:
        stream.write('# The simulated cell placed in base_link (bubble_sim.placement).\n')
        yaml.safe_dump(document, stream, sort_keys=False)
    return path


def placed_calibration_file(table_height, base_yaw_deg, folder=None):
    """Return the calibration file the nodes take for a cell placed so, or None at the origin.

    `table_height` (m), `base_yaw_deg` (deg) as `placement`'s; the file is written as
    `calibration.yaml` in `folder` (a pathlib.Path or str; None: a new temporary folder)
    only where the placement is not the identity, since at the origin the shipped
    calibration is the cell's.
    """
    transform = placement(table_height, base_yaw_deg)
    if is_identity(transform):
        return None
    folder = Path(folder or tempfile.mkdtemp(prefix='bubble_sim_placed_'))
    return placed_calibration(transform, folder / 'calibration.yaml')


def placed_surface(transform, source=None):
    """Return (`Surface`, T_base_task (4, 4)) of a world placed at `transform` (T_base_world).

    What `placed_calibration`'s file says (`load_surface`, `load_task_frame`), without the
    file. `source` as there.

    Raises:
        CalibrationError: `source` cannot be read.
    """
    limits, surface = load_arm_limits(calibration_path(source))
    surface = surface.moved(transform)
    return surface, task_frame(surface, transform[:3, :3] @ limits.nominal_rotation)
