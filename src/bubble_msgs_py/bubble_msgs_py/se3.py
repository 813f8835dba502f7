"""Rigid-body rotations and poses in numpy, batched over any leading dimensions.

Quaternions are (..., 4) in ROS order (x, y, z, w). Axis-angle vectors are (..., 3) in
radians (the paper's orientation part of the 6-d pose). A 6-d pose is (..., 6): position in
metres, then axis-angle. Homogeneous transforms are (..., 4, 4).
"""

import math

import numpy as np

_EPS = 1e-12


def rotation_x(angle):
    """Return the rotation (3, 3) about x by `angle` (rad): the paper's phi and theta."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def quaternion_to_matrix(quaternion):
    """Return rotation matrices (..., 3, 3) from unit quaternions (..., 4), (x, y, z, w)."""
    q = np.asarray(quaternion, dtype=np.float64)
    if q.shape == (4,):  # one: plain floats, a tenth of the batched path's time
        return _one_quaternion_to_matrix(*q.tolist())
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _one_quaternion_to_matrix(x, y, z, w):
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_to_quaternion(matrix):
    """Return unit quaternions (..., 4), (x, y, z, w) with w >= 0, from rotations (..., 3, 3).

    Shepperd's method: of the four algebraically equal formulas, each element uses the one
    with the largest divisor, which keeps it accurate near 180 degrees.
    """
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape == (3, 3):
        return _one_matrix_to_quaternion(m.tolist())
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = np.stack([
        np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                  m[..., 1, 0] - m[..., 0, 1], 1 + trace], -1),
        np.stack([1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1),
        np.stack([m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22,
                  m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 - m00 - m11 + m22, m[..., 1, 0] - m[..., 0, 1]], -1),
    ], -2)
    divisors = np.stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                         1 - m00 - m11 + m22], -1)
    best = np.argmax(divisors, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def _one_matrix_to_quaternion(m):
    """Shepperd's method on one rotation given as nested lists (3, 3): plain floats."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    trace = m00 + m11 + m22
    divisors = (1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22)
    best = max(range(4), key=divisors.__getitem__)
    q = ((m21 - m12, m02 - m20, m10 - m01, 1 + trace),
         (1 + m00 - m11 - m22, m01 + m10, m02 + m20, m21 - m12),
         (m01 + m10, 1 - m00 + m11 - m22, m12 + m21, m02 - m20),
         (m02 + m20, m12 + m21, 1 - m00 - m11 + m22, m10 - m01))[best]
    norm = math.sqrt(sum(v * v for v in q))
    sign = -1.0 if q[3] < 0 else 1.0
    return np.array([sign * v / norm for v in q])


def axis_angle_to_matrix(axis_angle):
    """Return rotation matrices (..., 3, 3) from axis-angle vectors (..., 3) (Rodrigues)."""
    v = np.asarray(axis_angle, dtype=np.float64)
    angle = np.linalg.norm(v, axis=-1)
    half = angle / 2
    # sin(half) / angle, with its limit 1/2 at zero.
    scale = np.where(angle > _EPS, np.sin(half) / np.maximum(angle, _EPS), 0.5 - angle ** 2 / 48)
    q = np.concatenate([v * scale[..., None], np.cos(half)[..., None]], -1)
    return quaternion_to_matrix(q)


def quaternion_to_axis_angle(quaternion):
    """Return axis-angle vectors (..., 3), angle in [0, pi], from quaternions (..., 4)."""
    q = np.asarray(quaternion, dtype=np.float64)
    if q.shape == (4,):
        return _one_quaternion_to_axis_angle(*q.tolist())
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., 3:4] < 0, -q, q)
    xyz, w = q[..., :3], q[..., 3]
    n = np.linalg.norm(xyz, axis=-1)
    angle = 2 * np.arctan2(n, w)
    # angle / sin(angle / 2), with its limit 2 at zero.
    scale = np.where(n > _EPS, angle / np.maximum(n, _EPS), 2.0 / np.maximum(w, _EPS))
    return xyz * scale[..., None]


def _one_quaternion_to_axis_angle(x, y, z, w):
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    sign = -1.0 if w < 0 else 1.0
    x, y, z, w = (sign * v / norm for v in (x, y, z, w))
    n = math.sqrt(x * x + y * y + z * z)
    angle = 2 * math.atan2(n, w)
    scale = angle / n if n > _EPS else 2.0 / max(w, _EPS)
    return np.array([x * scale, y * scale, z * scale])


def matrix_to_axis_angle(matrix):
    """Return axis-angle vectors (..., 3), angle in [0, pi], from rotations (..., 3, 3)."""
    return quaternion_to_axis_angle(matrix_to_quaternion(matrix))


def pose6_to_matrix(pose6):
    """Return homogeneous transforms (..., 4, 4) from 6-d poses (..., 6)."""
    p = np.asarray(pose6, dtype=np.float64)
    transform = np.zeros(p.shape[:-1] + (4, 4))
    transform[..., :3, :3] = axis_angle_to_matrix(p[..., 3:])
    transform[..., :3, 3] = p[..., :3]
    transform[..., 3, 3] = 1.0
    return transform


def matrix_to_pose6(transform):
    """Return 6-d poses (..., 6) from homogeneous transforms (..., 4, 4)."""
    t = np.asarray(transform, dtype=np.float64)
    return np.concatenate([t[..., :3, 3], matrix_to_axis_angle(t[..., :3, :3])], -1)


def make_transform(rotation=None, translation=None):
    """Return a 4x4 homogeneous transform from a 3x3 rotation and a 3-vector (metres)."""
    transform = np.eye(4)
    if rotation is not None:
        transform[:3, :3] = rotation
    if translation is not None:
        transform[:3, 3] = translation
    return transform


def is_rotation(matrix, tol=1e-6):
    """Return True where (..., 3, 3) matrices are proper rotations within `tol`."""
    m = np.asarray(matrix, dtype=np.float64)
    identity = np.broadcast_to(np.eye(3), m.shape)
    orthogonal = np.all(np.abs(m @ np.swapaxes(m, -1, -2) - identity) < tol, axis=(-2, -1))
    return orthogonal & (np.linalg.det(m) > 0)


def transform_wrench(wrench, target_to_source):
    """Re-express a wrench in another frame, about that frame's origin.

    Args:
        wrench: (..., 6) force (N) then torque (N m) in the source frame, about its origin.
        target_to_source: T_target_source (4, 4): the source frame in the target frame.

    Returns:
        (..., 6): f_t = R f_s, and tau_t = R tau_s + p x f_t, where R and p are the
        rotation and origin of the source frame in the target frame.
    """
    wrench = np.asarray(wrench, dtype=np.float64)
    rotation, origin = target_to_source[:3, :3], target_to_source[:3, 3]
    force = wrench[..., :3] @ rotation.T
    torque = wrench[..., 3:] @ rotation.T + np.cross(origin, force)
    return np.concatenate([force, torque], axis=-1)


def invert_transform(transform):
    """Return the inverse of rigid transforms (..., 4, 4)."""
    transform = np.asarray(transform, dtype=np.float64)
    inverse = np.zeros_like(transform)
    rotation_t = np.swapaxes(transform[..., :3, :3], -1, -2)
    inverse[..., :3, :3] = rotation_t
    inverse[..., :3, 3] = -(rotation_t @ transform[..., :3, 3:4])[..., 0]
    inverse[..., 3, 3] = 1.0
    return inverse
