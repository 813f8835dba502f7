"""The observation model: tool pose from imprints by ICP, then contact projection (A.3).

Batched: the live node estimates one pose per frame, the controller estimates every
predicted state of every sample at once. All in the grasp frame; the environment plane is
given in the arm's base frame and moved into each sample's grasp frame.
"""

from dataclasses import dataclass, field

from bubble_perception.closest_point_field import ClosestPointField, model_normals
from bubble_perception.contact import in_contact, project_to_surface
from bubble_perception.icp import icp, IcpParams
import numpy as np
import torch

MODES = ('fast', 'exact')


@dataclass(frozen=True)
class PoseEstimatorParams:
    """Observation-model settings (SI units)."""

    mode: str = 'fast'
    icp: IcpParams = field(default_factory=IcpParams)
    contact_threshold: float = 1.5
    plane_point: tuple = (0.0, 0.0, 0.0)     # the table / board surface, base frame
    plane_normal: tuple = (0.0, 0.0, 1.0)
    min_imprint_points: int = 20


@dataclass
class PoseEstimate:
    """transform (B, 4, 4) T_grasp_tool; in_contact, valid (B,) bool; rmse (B,) m."""

    transform: torch.Tensor
    in_contact: torch.Tensor
    rmse: torch.Tensor
    valid: torch.Tensor


class PoseEstimator:
    """Estimates tool poses from imprints for one tool model.

    Args:
        model: (P, 3) tool model points, tool frame (m).
        params: `PoseEstimatorParams`; mode 'fast' builds (or loads) the closest-point field.
        cache_dir: closest-point field cache (None: the default, False: no cache).
        device: torch device for the batched work.
    """

    def __init__(self, model, params=PoseEstimatorParams(), cache_dir=None, device='cpu',
                 seed=0):
        if params.mode not in MODES:
            raise ValueError(f'ICP mode {params.mode!r}; modes: {MODES}')
        self.params, self.device = params, torch.device(device)
        self.model = torch.as_tensor(np.asarray(model, dtype=np.float32), device=self.device)
        self.field = (ClosestPointField.shared(model, cache_dir, self.device)
                      if params.mode == 'fast' else None)
        # exact mode's surface normals, once per model rather than per estimate
        self.normals = None if self.field is not None else model_normals(self.model)
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self._plane_point = torch.tensor(params.plane_point, device=self.device)
        self._plane_normal = torch.tensor(params.plane_normal, device=self.device)

    def estimate(self, points, mask, wrench, grasp_pose, prior_axis=None):
        """Return the `PoseEstimate` of imprints.

        Args:
            points: (B, M, 3) imprint points, grasp frame; mask (B, M).
            wrench: (B, 6) external wrench at the grasp frame, in it.
            grasp_pose: (B, 4, 4) T_base_grasp.
            prior_axis: (B, 3) or (3,) expected tool axis in the grasp frame (see icp).
        """
        device = self.device
        points, mask = points.to(device), mask.to(device)
        wrench, grasp_pose = wrench.to(device).float(), grasp_pose.to(device).float()
        result = icp(points, mask, self.model, self.params.icp, self.field,
                     generator=self.generator, prior_axis=prior_axis, normals=self.normals)
        rotation_t = grasp_pose[:, :3, :3].transpose(1, 2)
        normal = (rotation_t @ self._plane_normal)
        point = (rotation_t @ (self._plane_point - grasp_pose[:, :3, 3])[..., None])[..., 0]
        contact = in_contact(wrench, normal, self.params.contact_threshold)
        weights = mask.float()[..., None]
        pivot = (points * weights).sum(1) / weights.sum(1).clamp(min=1)
        transform = project_to_surface(result.transform, self.model, point, normal, contact,
                                       pivot)
        valid = mask.sum(1) >= self.params.min_imprint_points
        return PoseEstimate(transform, contact, result.rmse, valid)
