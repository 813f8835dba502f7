"""The robot action model and equation 1 in torch, batched, on the models' 6-d poses.

The grasp pose r and the tool pose q of the paper's states are 6-d vectors, position (m)
then axis-angle (rad) (SE(3) math: bubble_perception.se3_torch); the robot action model
moves the grasp frame by an action's delta, expressed in the grasp frame itself.
"""

from bubble_perception.se3_torch import matrix_to_pose6, pose6_to_matrix
import torch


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

    With D, d the differences' rotation and translation parts, the mean over the points p
    of |D p + d|^2 is tr(D S D^T) + 2 d.(D mean p) + |d|^2, S the points' second moment:
    computed so from the points' moments, not point by point, since the controller asks
    it of N x T poses against a model of thousands of points at every step.
    """
    difference = transform_a - transform_b
    rotation, shift = difference[..., :3, :3], difference[..., :3, 3]
    mean = points.mean(-2)
    second = points.transpose(-1, -2) @ points / points.shape[-2]
    spread = ((rotation @ second) * rotation).sum((-1, -2))
    cross = (shift * (rotation @ mean[..., None])[..., 0]).sum(-1)
    return spread + 2 * cross + shift.square().sum(-1)


def tool_angles(transform):
    """Return tool angles in hand (rad) of T_grasp_tool tensors (..., 4, 4).

    bubble_msgs_py.pose.tool_angle's convention, on the tensors' device.
    """
    return torch.atan2(transform[..., 1, 2], -transform[..., 2, 2])
