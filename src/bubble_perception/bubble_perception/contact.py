"""Contact detection from the wrench, and projection of the pose onto the contact (A.3).

Contact: the force component along the environment surface normal (the force
perpendicular to the surface) exceeds a threshold, 1.5 N in the paper.

Projection: the estimate is translated until the tool's lowest point touches the surface,
without penetrating it. The paper asks that this not compromise the ICP fit; we translate
along the tool's major axis, the direction an imprint leaves unconstrained, so the fit is
kept exactly for tools of uniform section; when the axis lies nearly parallel to the
surface, along the surface normal instead. Everything is in the grasp frame, batched.
"""

import torch

# Below this |cos| between tool axis and surface normal, slide along the normal instead.
MIN_AXIS_COS = 0.2


def in_contact(wrench, normal, threshold=1.5):
    """Return (B,) bool: |force of the (B, 6) wrench along the unit normal (B, 3)| > threshold."""
    return (wrench[:, :3] * normal).sum(-1).abs() > threshold


def surface_distance(transform, model, point, normal):
    """Return (B,) the smallest signed distance of the posed model to the plane (m).

    transform: (B, 4, 4) T_grasp_tool; model (P, 3); plane through `point` (B, 3) with unit
    `normal` (B, 3), all in the grasp frame; negative means penetration.
    """
    posed = model @ transform[:, :3, :3].transpose(1, 2) + transform[:, None, :3, 3]
    return ((posed - point[:, None]) * normal[:, None]).sum(-1).min(dim=1).values


def project_to_surface(transform, model, point, normal, contact):
    """Return T_grasp_tool (B, 4, 4) touching the plane where in contact, never inside it.

    Where `contact` (B,) holds, the tool is moved to touch the plane; elsewhere only a
    penetrating estimate is moved, out to the surface.
    """
    distance = surface_distance(transform, model, point, normal)
    move = contact | (distance < 0)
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
