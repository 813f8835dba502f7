"""The paper's action (grasp width, dy, dz, dphi) <-> the two command messages.

The action is a 4-vector in SI units: grasp width (m), translation of the grasp frame
along its own y and z (m), and rotation dphi about its x axis, the grasp axis (rad).
It goes out as `/gripper/width_cmd` (std_msgs/Float64, metres) and
`/arm/cartesian_delta_cmd` (geometry_msgs/TransformStamped: the relative motion of the
grasp frame, expressed in it).
"""

from bubble_msgs_py.contract import ContractError, GRASP_FRAME
from bubble_msgs_py.pose import matrix_to_transform_stamped, transform_stamped_to_matrix
from bubble_msgs_py.se3 import make_transform, rotation_x
import numpy as np
from std_msgs.msg import Float64

ACTION_NAMES = ('grasp_width', 'dy', 'dz', 'dphi')
ACTION_UNITS = ('m', 'm', 'm', 'rad')
# How far a received delta may stray out of the grasp plane (x translation in m, rotation
# about y or z in rad) before it is rejected as not an action of this cell.
PLANAR_TOLERANCE = 1e-6
DELTA_CHILD_FRAME = GRASP_FRAME + '_next'


def action_to_delta_matrix(action):
    """Return the 4x4 relative motion of the grasp frame for an action (4,)."""
    _, dy, dz, dphi = _checked(action)
    return make_transform(rotation_x(dphi), [0.0, dy, dz])


def _checked(action):
    action = np.asarray(action, dtype=np.float64)
    if action.shape != (4,):
        raise ContractError(f'an action is (grasp_width, dy, dz, dphi), got shape {action.shape}')
    if not np.all(np.isfinite(action)):
        raise ContractError(f'action holds NaN or infinite values: {action.tolist()}')
    if action[0] < 0:
        raise ContractError(f'grasp width cannot be negative, got {action[0]} m')
    return action


def action_to_commands(action, stamp_ns=0, frame_id=GRASP_FRAME):
    """Return (Float64 width command, TransformStamped delta command) for an action (4,)."""
    action = _checked(action)
    delta = matrix_to_transform_stamped(action_to_delta_matrix(action), stamp_ns, frame_id,
                                        DELTA_CHILD_FRAME)
    return Float64(data=float(action[0])), delta


def delta_to_motion(delta_msg, frame_id=GRASP_FRAME):
    """Return the planar motion (dy, dz, dphi) (3,) of a Cartesian delta command.

    Raises:
        ContractError: non-finite values, a delta in another frame, or a delta that leaves
            the grasp plane (x translation or rotation about y or z).
    """
    transform = transform_stamped_to_matrix(delta_msg, expect_frame=frame_id)
    rotation = transform[:3, :3]
    dphi = float(np.arctan2(rotation[2, 1], rotation[1, 1]))
    off_plane = np.abs(rotation - rotation_x(dphi)).max()
    if abs(transform[0, 3]) > PLANAR_TOLERANCE or off_plane > PLANAR_TOLERANCE:
        raise ContractError(
            'cartesian delta leaves the grasp plane: x translation '
            f'{transform[0, 3]:.3g} m, off-axis rotation {off_plane:.3g}')
    return np.array([transform[1, 3], transform[2, 3], dphi])


def width_to_grasp_width(width_msg):
    """Return the grasp width (m) of a width command; raise ContractError if not valid."""
    width = float(width_msg.data)
    if not np.isfinite(width) or width < 0:
        raise ContractError(f'grasp width must be finite and >= 0, got {width}')
    return width


def commands_to_action(width_msg, delta_msg, frame_id=GRASP_FRAME):
    """Return the action (4,) that a width command and a delta command express.

    Raises:
        ContractError: see `delta_to_motion` and `width_to_grasp_width`.
    """
    return _checked([width_to_grasp_width(width_msg), *delta_to_motion(delta_msg, frame_id)])
