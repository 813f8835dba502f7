"""Pose, transform and wrench messages <-> numpy.

PoseStamped and TransformStamped <-> 4x4 homogeneous transforms and <-> the paper's 6-d
pose (position in metres + axis-angle in radians); WrenchStamped <-> a 6-vector
(fx, fy, fz in N, tx, ty, tz in N m).
"""

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.se3 import (is_rotation, make_transform, matrix_to_pose6,
                                matrix_to_quaternion, pose6_to_matrix, quaternion_to_matrix)
from bubble_msgs_py.stamp import make_header
from geometry_msgs.msg import (Point, Pose, PoseStamped, Quaternion, Transform, TransformStamped,
                               Vector3, Wrench, WrenchStamped)
import numpy as np

# A quaternion this far from unit norm is renormalised (a documented repair: senders round);
# farther than this, it is rejected as corrupt.
QUATERNION_NORM_TOLERANCE = 1e-2


def _finite(values, what):
    values = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise ContractError(f'{what} holds NaN or infinite values: {values.tolist()}')
    return values


def _quaternion(msg_q, what):
    q = _finite([msg_q.x, msg_q.y, msg_q.z, msg_q.w], f'{what} orientation')
    norm = np.linalg.norm(q)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ContractError(f'{what} orientation quaternion has norm {norm:.4g}, expected 1')
    return q / norm


def _rotation_parts(transform):
    transform = _finite(transform, 'transform')
    if transform.shape != (4, 4) or not is_rotation(transform[:3, :3], tol=1e-5):
        raise ContractError('expected a 4x4 homogeneous transform with a proper rotation')
    return transform[:3, 3], matrix_to_quaternion(transform[:3, :3])


def pose_to_matrix(pose):
    """Return a geometry_msgs/Pose as a 4x4 homogeneous transform."""
    position = _finite([pose.position.x, pose.position.y, pose.position.z], 'pose position')
    return make_transform(quaternion_to_matrix(_quaternion(pose.orientation, 'pose')), position)


def matrix_to_pose(transform):
    """Return a 4x4 homogeneous transform as a geometry_msgs/Pose."""
    t, q = _rotation_parts(transform)
    return Pose(position=Point(x=t[0], y=t[1], z=t[2]),
                orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))


def pose_stamped_to_matrix(msg, expect_frame=None):
    """Return a PoseStamped's pose as a 4x4 transform; check its frame if asked."""
    if expect_frame is not None and msg.header.frame_id != expect_frame:
        raise ContractError(
            f'pose is in frame {msg.header.frame_id!r}, expected {expect_frame!r}')
    return pose_to_matrix(msg.pose)


def matrix_to_pose_stamped(transform, stamp_ns=0, frame_id=''):
    """Return a 4x4 transform as a PoseStamped."""
    return PoseStamped(header=make_header(stamp_ns, frame_id), pose=matrix_to_pose(transform))


def pose_stamped_to_pose6(msg, expect_frame=None):
    """Return a PoseStamped as the paper's 6-d pose (6,): position (m), axis-angle (rad)."""
    return matrix_to_pose6(pose_stamped_to_matrix(msg, expect_frame))


def pose6_to_pose_stamped(pose6, stamp_ns=0, frame_id=''):
    """Return a 6-d pose (6,) as a PoseStamped."""
    return matrix_to_pose_stamped(pose6_to_matrix(_finite(pose6, '6-d pose')), stamp_ns,
                                  frame_id)


def transform_stamped_to_matrix(msg, expect_frame=None):
    """Return a TransformStamped as a 4x4 homogeneous transform; check its frame if asked."""
    if expect_frame is not None and msg.header.frame_id != expect_frame:
        raise ContractError(
            f'transform is in frame {msg.header.frame_id!r}, expected {expect_frame!r}')
    t = msg.transform.translation
    translation = _finite([t.x, t.y, t.z], 'transform translation')
    return make_transform(quaternion_to_matrix(
        _quaternion(msg.transform.rotation, 'transform')), translation)


def matrix_to_transform_stamped(transform, stamp_ns=0, frame_id='', child_frame_id=''):
    """Return a 4x4 homogeneous transform as a TransformStamped."""
    t, q = _rotation_parts(transform)
    return TransformStamped(
        header=make_header(stamp_ns, frame_id), child_frame_id=child_frame_id,
        transform=Transform(translation=Vector3(x=t[0], y=t[1], z=t[2]),
                            rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))


def wrench_stamped_to_vector(msg, expect_frame=None):
    """Return a WrenchStamped as (6,) float64: force (N) then torque (N m).

    Raises:
        ContractError: NaN or infinite components, or the wrong frame.
    """
    if expect_frame is not None and msg.header.frame_id != expect_frame:
        raise ContractError(
            f'wrench is in frame {msg.header.frame_id!r}, expected {expect_frame!r}')
    f, t = msg.wrench.force, msg.wrench.torque
    return _finite([f.x, f.y, f.z, t.x, t.y, t.z], 'wrench')


def vector_to_wrench_stamped(wrench, stamp_ns=0, frame_id=''):
    """Return a (6,) force/torque vector as a WrenchStamped."""
    w = _finite(wrench, 'wrench')
    if w.shape != (6,):
        raise ContractError(f'a wrench is a 6-vector, got shape {w.shape}')
    return WrenchStamped(
        header=make_header(stamp_ns, frame_id),
        wrench=Wrench(force=Vector3(x=w[0], y=w[1], z=w[2]),
                      torque=Vector3(x=w[3], y=w[4], z=w[5])))


def tool_angle(grasp_to_tool):
    """Return the tool's angle in hand (rad, in (-pi, pi]) from T_grasp_tool (..., 4, 4).

    The paper's pivoting angle: the rotation about the grasp axis (x) that takes straight
    down (the grasp frame's -z) to the tool's major axis (the tool frame's z, pointing to
    its working tip). Positive tilts the tip toward +y.
    """
    axis = np.asarray(grasp_to_tool)[..., :3, 2]
    return np.arctan2(axis[..., 1], -axis[..., 2])
