"""Rigid-body rotations and poses in torch, batched over any leading dimensions.

The torch twin of bubble_msgs_py.se3 (numpy), for what runs batched on the model's device:
rotations are (..., 3, 3), axis-angle vectors (..., 3) in radians, 6-d poses (..., 6)
position in metres then axis-angle (the paper's grasp pose r and tool pose q),
homogeneous transforms (..., 4, 4).
"""

import torch

_EPS = 1e-9


def _skew(v):
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([torch.stack([zero, -z, y], -1), torch.stack([z, zero, -x], -1),
                        torch.stack([-y, x, zero], -1)], -2)


def axis_angle_to_rotation(v):
    """Return rotations (..., 3, 3) of axis-angle vectors (..., 3) (Rodrigues)."""
    angle = v.norm(dim=-1, keepdim=True)[..., None]
    k = _skew(v)
    # sin(t)/t and (1 - cos t)/t^2 with their limits at 0
    small = angle < 1e-4
    a = torch.where(small, 1 - angle ** 2 / 6, torch.sin(angle) / angle.clamp(min=_EPS))
    b = torch.where(small, 0.5 - angle ** 2 / 24,
                    (1 - torch.cos(angle)) / (angle ** 2).clamp(min=_EPS))
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand(k.shape)
    return eye + a * k + b * (k @ k)


def rotation_to_axis_angle(rotation):
    """Return axis-angle vectors (..., 3) of rotations (..., 3, 3), angle in [0, pi)."""
    trace = rotation[..., 0, 0] + rotation[..., 1, 1] + rotation[..., 2, 2]
    angle = torch.acos(((trace - 1) / 2).clamp(-1 + 1e-7, 1 - 1e-7))
    vee = torch.stack([rotation[..., 2, 1] - rotation[..., 1, 2],
                       rotation[..., 0, 2] - rotation[..., 2, 0],
                       rotation[..., 1, 0] - rotation[..., 0, 1]], -1)
    scale = torch.where(angle < 1e-4, 0.5 + angle ** 2 / 12,
                        angle / (2 * torch.sin(angle)).clamp(min=_EPS))
    return vee * scale[..., None]


def rotation_x(angle):
    """Return rotations (..., 3, 3) about x by angles (...,) (rad)."""
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(angle), torch.zeros_like(angle)
    return torch.stack([torch.stack([one, zero, zero], -1), torch.stack([zero, c, -s], -1),
                        torch.stack([zero, s, c], -1)], -2)


def pose6_to_matrix(pose6):
    """Return homogeneous transforms (..., 4, 4) of 6-d poses (..., 6)."""
    matrix = torch.zeros(*pose6.shape[:-1], 4, 4, dtype=pose6.dtype, device=pose6.device)
    matrix[..., :3, :3] = axis_angle_to_rotation(pose6[..., 3:])
    matrix[..., :3, 3] = pose6[..., :3]
    matrix[..., 3, 3] = 1
    return matrix


def matrix_to_pose6(matrix):
    """Return 6-d poses (..., 6) of homogeneous transforms (..., 4, 4)."""
    return torch.cat([matrix[..., :3, 3], rotation_to_axis_angle(matrix[..., :3, :3])], -1)
