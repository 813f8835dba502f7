"""6-d poses in torch, batched: position (m) then axis-angle (rad), as the models see them.

The grasp pose r and the tool pose q of the paper's states are 6-d vectors; the robot action
model moves the grasp frame by an action's delta, expressed in the grasp frame itself.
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


def action_delta(action):
    """Return the grasp frame's relative motions (..., 4, 4) of actions (..., 4).

    An action is (grasp width, dy, dz, dphi): translation along the grasp frame's own y and
    z, rotation about its x axis (the grasp axis), as in bubble_msgs_py.action.
    """
    _, dy, dz, dphi = action.unbind(-1)
    c, s = torch.cos(dphi), torch.sin(dphi)
    one, zero = torch.ones_like(dphi), torch.zeros_like(dphi)
    return torch.stack([torch.stack([one, zero, zero, zero], -1),
                        torch.stack([zero, c, -s, dy], -1),
                        torch.stack([zero, s, c, dz], -1),
                        torch.stack([zero, zero, zero, one], -1)], -2)


def robot_action(grasp_pose6, action):
    """Return the grasp pose (..., 6) after actions (..., 4): the robot action model.

    The arm is stiff, so the grasp frame moves by the commanded delta (appendix A.2).
    """
    return matrix_to_pose6(pose6_to_matrix(grasp_pose6) @ action_delta(action))


def pose_error(pose_a, pose_b, points):
    """Equation 1 of 6-d tool poses (..., 6): see `transform_error`."""
    return transform_error(pose6_to_matrix(pose_a), pose6_to_matrix(pose_b), points)


def transform_error(transform_a, transform_b, points):
    """Equation 1: mean squared distance of the model points moved by two transforms.

    Args:
        transform_a, transform_b: (..., 4, 4) tool poses.
        points: (..., P, 3) or (P, 3) tool model points, tool frame (m).
    Returns (...,) in m^2. (The paper's "- 1" cancels the homogeneous coordinate's
    1 - 1 = 0 and is left out.)
    """
    difference = transform_a - transform_b
    moved = points @ difference[..., :3, :3].transpose(-1, -2) + difference[..., None, :3, 3]
    return (moved ** 2).sum(-1).mean(-1)
