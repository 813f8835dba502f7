"""Contact detection from the wrench, and projection of the pose onto the contact (A.3).

Contact: the force component along the environment surface normal (the force
perpendicular to the surface) exceeds a threshold, 1.5 N in the paper.

Projection: the estimate is moved until the tool's lowest point touches the surface,
without penetrating it. The paper asks that this not compromise the ICP fit. An imprint
pins the tool's section down but leaves two directions weak: the slide along the tool's
major axis (unconstrained for a tool of uniform section) and the rotation about the grasp
axis through the imprint's centre (a degree or so of ICP error). Given that centre
(`pivot`), the move is the smallest one in those two directions, weighed by
`angle_sigma` and `slide_sigma`, that makes the tool touch; linearised, so it is repeated
`rounds` times (a round that would turn it past `MAX_TURN` is skipped), and a final
slide (along the axis, or along the surface normal when the axis lies nearly parallel
to the surface) makes the contact exact. Without a pivot only the slide is made.
Everything is in the grasp frame, batched.
"""

import math

from bubble_perception.se3_torch import rotation_x
import torch

# Below this |cos| between tool axis and surface normal, slide along the normal instead.
MIN_AXIS_COS = 0.2
# How far an ICP estimate is trusted in its weak directions (rad, m): the split of the move.
ANGLE_SIGMA = math.radians(1.0)
SLIDE_SIGMA = 0.001
# The most the contact may turn an estimate (rad): past it the fit is wrong somewhere else.
MAX_TURN = math.radians(15.0)


def in_contact(wrench, normal, threshold=1.5):
    """Return (B,) bool: |force of the (B, 6) wrench along the unit normal (B, 3)| > threshold."""
    return (wrench[:, :3] * normal).sum(-1).abs() > threshold


def lowest_point(transform, model, point, normal):
    """Return the posed model's point nearest the plane, (B, 3), and its signed distance (B,).

    transform: (B, 4, 4) T_grasp_tool; model (P, 3); plane through `point` (B, 3) with unit
    `normal` (B, 3), all in the grasp frame; negative means penetration.
    """
    rotation, translation = transform[:, :3, :3], transform[:, :3, 3]
    # (R m + t - point) . n = m . (R^T n) + (t - point) . n: one product with the model
    # instead of posing all of it
    direction = (rotation.transpose(1, 2) @ normal[..., None])[..., 0]  # (B, 3), tool frame
    # (B, P) rather than (P, B): the row-wise min costs half the column-wise one
    height, index = (direction @ model.T).min(dim=1)  # (B,)
    distance = height + ((translation - point) * normal).sum(-1)
    lowest = (rotation @ model[index][..., None])[..., 0] + translation
    return lowest, distance


def surface_distance(transform, model, point, normal):
    """Return (B,) the smallest signed distance of the posed model to the plane (m)."""
    return lowest_point(transform, model, point, normal)[1]


def _rotate_about_x(transform, angle, pivot):
    """Turn T_grasp_tool (B, 4, 4) by `angle` (B,) about the grasp x axis through `pivot`."""
    rotation = rotation_x(angle)
    turned = transform.clone()
    turned[:, :3, :3] = rotation @ transform[:, :3, :3]
    turned[:, :3, 3] = (rotation @ (transform[:, :3, 3] - pivot)[..., None])[..., 0] + pivot
    return turned


def _turn_and_slide(transform, model, point, normal, pivot, angle_sigma, slide_sigma):
    """One linearised least-norm move to touch: (turned T (B, 4, 4), turn (B,) rad).

    The move: a turn about the grasp x axis through the pivot, and a slide along the
    tool's axis, weighed by the sigmas.
    """
    lowest, distance = lowest_point(transform, model, point, normal)
    axis = transform[:, :3, 2]
    x_axis = torch.zeros_like(axis)
    x_axis[:, 0] = 1.0
    # d(distance)/d(angle): the lowest point turns about x through the pivot
    by_angle = (torch.linalg.cross(x_axis, lowest - pivot, dim=1) * normal).sum(-1)
    by_slide = (axis * normal).sum(-1)
    weight = (by_angle * angle_sigma) ** 2 + (by_slide * slide_sigma) ** 2
    scale = -distance / weight.clamp(min=1e-12)
    turn = scale * by_angle * angle_sigma ** 2
    turned = _rotate_about_x(transform, turn, pivot)
    turned[:, :3, 3] += (scale * by_slide * slide_sigma ** 2)[:, None] * turned[:, :3, 2]
    return turned, turn


def project_to_surface(transform, model, point, normal, contact, pivot=None, rounds=3,
                       angle_sigma=ANGLE_SIGMA, slide_sigma=SLIDE_SIGMA):
    """Return T_grasp_tool (B, 4, 4) touching the plane where in contact, never inside it.

    Where `contact` (B,) holds, the tool is moved to touch the plane; elsewhere only a
    penetrating estimate is moved, out to the surface. `pivot` (B, 3): the imprint
    centres, grasp frame; None slides only.
    """
    distance = surface_distance(transform, model, point, normal)
    move = contact | (distance < 0)
    if pivot is not None:
        turned, total = transform, torch.zeros(len(transform), device=transform.device)
        for _ in range(rounds):
            candidate, turn = _turn_and_slide(turned, model, point, normal, pivot,
                                              angle_sigma, slide_sigma)
            allowed = (total + turn).abs() <= MAX_TURN
            turned = torch.where(allowed[:, None, None], candidate, turned)
            total = torch.where(allowed, total + turn, total)
        transform = torch.where(move[:, None, None], turned, transform)
    return _slide_to_surface(transform, model, point, normal, move)


def _slide_to_surface(transform, model, point, normal, move):
    """Slide T_grasp_tool (B, 4, 4) where `move` (B,) so the tool touches the plane."""
    distance = surface_distance(transform, model, point, normal)
    axis = transform[:, :3, 2]
    cos = (axis * normal).sum(-1)
    along_axis = cos.abs() >= MIN_AXIS_COS
    # moving s along the axis changes the distance by s * cos
    safe_cos = torch.where(along_axis, cos, torch.ones_like(cos))
    direction = torch.where(along_axis[:, None], axis / safe_cos[:, None], normal)
    shift = -distance[:, None] * direction
    projected = transform.clone()
    projected[:, :3, 3] = transform[:, :3, 3] + torch.where(move[:, None], shift,
                                                            torch.zeros_like(shift))
    return projected
