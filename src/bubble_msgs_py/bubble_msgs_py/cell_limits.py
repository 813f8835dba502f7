"""The cell's limits and loads, from the calibration YAML: surface, arm limits, payload, gripper.

The arm bridge and the gripper bridge hold the cell inside these; they are the cell's own
geometry in the base frame, so they live beside the mounting in the calibration file
(`bubble_msgs_py.calibration`), never in a node's parameters. The surface is also the plane
of the pose estimator's contact projection and of the controller's costs (lift-off, the
drawing board); where none is given, `shipped_surface` (the simulated cell's). No rclpy.

File format (lengths in metres, angles in degrees, quaternions x, y, z, w):

    surface:                   # the table or board top, in the base frame
      point: [x, y, z]
      normal: [nx, ny, nz]     # up, away from the table
    arm:
      payload:                 # what hangs below the force sensor: gripper, bubbles, tool
        mass: 0.0              # kg; its weight is taken out of the measured wrench
        centre_of_mass: [x, y, z]   # in the force sensor's frame
      limits:                  # absolute, in the base frame: never re-centred at activation
        flange_box: {min: [x, y, z], max: [x, y, z]}
        grasp_box: {min: [x, y, z], max: [x, y, z]}
        nominal_rotation: [qx, qy, qz, qw]   # the grasp frame's nominal orientation
        max_tilt_deg: 80.0     # grasp z from the nominal grasp z
        max_rotation_deg: 100.0  # the grasp's whole rotation from the nominal
        gripper_points: [[x, y, z], ...]   # the gripper's outside, in the grasp frame
        surface_margin: 0.005  # m: no gripper point comes closer to the surface
    gripper:
      min_width: 0.005         # m, the narrowest grasp width commanded
      max_width: 0.08          # m, the widest
      max_effort: 20.0         # the most a gripper goal may squeeze (N)
"""

from dataclasses import dataclass
import functools
import math

from bubble_msgs_py.calibration import calibration_path, CalibrationError, read_document
from bubble_msgs_py.se3 import is_rotation, quaternion_to_matrix
import numpy as np


@dataclass(frozen=True)
class Surface:
    """The table or board top: a `point` (3,) on it, its unit upward `normal` (3,); base frame."""

    point: np.ndarray
    normal: np.ndarray

    def moved(self, transform):
        """Return this surface in another frame: `transform` (4, 4) is T_other_base."""
        return Surface(transform[:3, :3] @ self.point + transform[:3, 3],
                       transform[:3, :3] @ self.normal)

    def as_tuples(self):
        """Return (point, normal) as tuples of 3 Python floats."""
        return tuple(map(float, self.point)), tuple(map(float, self.normal))

    def height(self, points):
        """Return the heights (...,) m of base-frame points (..., 3) above the surface."""
        return (np.asarray(points, dtype=np.float64) - self.point) @ self.normal


@dataclass(frozen=True)
class Payload:
    """What hangs below the force sensor: `mass` (kg), `centre_of_mass` (3,) in its frame."""

    mass: float
    centre_of_mass: np.ndarray


@dataclass(frozen=True)
class ArmLimits:
    """The arm bridge's absolute limits, base frame; see the module docstring.

    flange_box, grasp_box: (low (3,), high (3,)) m; nominal_rotation: R_base_grasp (3, 3) of
    the nominal grasp; max_tilt, max_rotation: rad; gripper_points: (K, 3) m in the grasp
    frame; surface_margin: m.
    """

    flange_box: tuple
    grasp_box: tuple
    nominal_rotation: np.ndarray
    max_tilt: float
    max_rotation: float
    gripper_points: np.ndarray
    surface_margin: float


@dataclass(frozen=True)
class GripperLimits:
    """The gripper's: `min_width`, `max_width` (m) of the grasp, `max_effort` (N) of a goal."""

    min_width: float
    max_width: float
    max_effort: float


def _vector(value, where, size=3):
    vector = np.asarray(value, dtype=np.float64)
    if vector.shape != (size,) or not np.all(np.isfinite(vector)):
        raise ValueError(f'{where} needs {size} finite numbers, got {value!r}')
    return vector


def _number(value, where, low=0.0, high=math.inf):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where} needs a number, got {value!r}')
    if not low <= value <= high:
        raise ValueError(f'{where} is {value}, outside [{low}, {high}]')
    return float(value)


def _box(entry, where):
    if not isinstance(entry, dict) or set(entry) != {'min', 'max'}:
        raise ValueError(f'{where} needs exactly min and max')
    low, high = _vector(entry['min'], f'{where}.min'), _vector(entry['max'], f'{where}.max')
    if np.any(low >= high):
        raise ValueError(f'{where}.min {low.tolist()} is not below max {high.tolist()}')
    return low, high


def _section(path, read):
    """Run `read(document)`; turn a missing or bad entry into one CalibrationError line."""
    document = read_document(path)
    try:
        return read(document)
    except (KeyError, TypeError) as err:
        raise CalibrationError(f'{path}: missing or malformed entry {err}') from None
    except ValueError as err:
        raise CalibrationError(f'{path}: {err}') from None


def _surface(document):
    entry = document['surface']
    normal = _vector(entry['normal'], 'surface.normal')
    if np.linalg.norm(normal) < 1e-6:
        raise ValueError('surface.normal is zero')
    return Surface(_vector(entry['point'], 'surface.point'), normal / np.linalg.norm(normal))


def load_surface(path):
    """Return the `Surface` of a calibration YAML's `surface` section.

    Raises:
        CalibrationError: unreadable file, or a missing or invalid entry; one line.
    """
    return _section(path, _surface)


@functools.lru_cache(maxsize=None)
def shipped_surface():
    """Return the `Surface` of the shipped calibration.yaml: the simulated cell's table."""
    return load_surface(calibration_path())


def load_payload(path):
    """Return the `Payload` of a calibration YAML's `arm.payload` section."""
    def read(document):
        entry = document['arm']['payload']
        return Payload(_number(entry['mass'], 'arm.payload.mass', 0.0, 100.0),
                       _vector(entry['centre_of_mass'], 'arm.payload.centre_of_mass'))
    return _section(path, read)


def load_arm_limits(path):
    """Return (`ArmLimits`, `Surface`) of a calibration YAML's `arm.limits` and `surface`."""
    def read(document):
        entry, where = document['arm']['limits'], 'arm.limits'
        quaternion = _vector(entry['nominal_rotation'], f'{where}.nominal_rotation', 4)
        if abs(np.linalg.norm(quaternion) - 1.0) > 1e-3:
            raise ValueError(f'{where}.nominal_rotation has norm {np.linalg.norm(quaternion):.4g}')
        rotation = quaternion_to_matrix(quaternion)
        if not is_rotation(rotation):
            raise ValueError(f'{where}.nominal_rotation is not a proper rotation')
        points = np.asarray(entry['gripper_points'], dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0 or not np.all(
                np.isfinite(points)):
            raise ValueError(f'{where}.gripper_points needs a list of [x, y, z] points')
        limits = ArmLimits(
            _box(entry['flange_box'], f'{where}.flange_box'),
            _box(entry['grasp_box'], f'{where}.grasp_box'), rotation,
            math.radians(_number(entry['max_tilt_deg'], f'{where}.max_tilt_deg', 0.0, 180.0)),
            math.radians(_number(entry['max_rotation_deg'], f'{where}.max_rotation_deg', 0.0,
                                 180.0)),
            points, _number(entry['surface_margin'], f'{where}.surface_margin', 0.0, 1.0))
        return limits, _surface(document)
    return _section(path, read)


def task_frame(surface, nominal_rotation):
    """Return T_base_task (4, 4): the surface's frame, in which the learned models see grasps.

    Its origin is the surface's point and its z the surface's normal; its x is the nominal
    grasp's x (the grasp axis, `ArmLimits.nominal_rotation` (3, 3)) laid into the surface.
    The simulated cell trains the shipped models where base_link is this frame, so that a
    grasp is the same input to them on any cell whose calibration says where its table is.
    """
    z = np.asarray(surface.normal, dtype=np.float64)
    x = nominal_rotation[:, 0] - (nominal_rotation[:, 0] @ z) * z
    if np.linalg.norm(x) < 1e-6:  # a nominal grasp axis along the normal: the base's x
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x = x / np.linalg.norm(x)
    frame = np.eye(4)
    frame[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    frame[:3, 3] = surface.point
    return frame


def load_task_frame(path):
    """Return the `task_frame` (4, 4) of a calibration YAML's `surface` and `arm.limits`."""
    limits, surface = load_arm_limits(path)
    return task_frame(surface, limits.nominal_rotation)


def load_gripper_limits(path):
    """Return the `GripperLimits` of a calibration YAML's `gripper` section."""
    def read(document):
        entry = document['gripper']
        low = _number(entry['min_width'], 'gripper.min_width', 0.0, 1.0)
        high = _number(entry['max_width'], 'gripper.max_width', 0.0, 1.0)
        if low <= 0.0:
            raise ValueError('gripper.min_width must be above 0: at 0 the fingers squeeze the '
                             'membranes against each other')
        if low >= high:
            raise ValueError(f'gripper.min_width {low} is not below max_width {high}')
        return GripperLimits(low, high,
                             _number(entry['max_effort'], 'gripper.max_effort', 0.0, 10000.0))
    return _section(path, read)
