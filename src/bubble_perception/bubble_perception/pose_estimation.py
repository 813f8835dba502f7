"""The observation model: tool pose from imprints by ICP, then contact projection (A.3).

Batched: the live node estimates one pose per frame, the controller estimates every
predicted state of every sample at once. All in the grasp frame; the environment plane is
given in the arm's base frame and moved into each sample's grasp frame.
"""

from dataclasses import dataclass, field

from bubble_msgs_py.cell_limits import shipped_surface
from bubble_perception.closest_point_field import ClosestPointField, model_normals
from bubble_perception.contact import in_contact, project_to_surface
from bubble_perception.device import resolve_device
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
    # the table or board surface, base frame: a point on it and its upward normal
    plane_point: tuple = field(default_factory=lambda: shipped_surface().as_tuples()[0])
    plane_normal: tuple = field(default_factory=lambda: shipped_surface().as_tuples()[1])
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
        self.params, self.device = params, resolve_device(device)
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
        return PoseEstimate(transform, contact, result.rmse, self.enough_imprint(mask))

    def enough_imprint(self, mask):
        """Return (B,) bool: the imprints of masks (B, M) have enough points for a pose."""
        return mask.sum(1) >= self.params.min_imprint_points


class AxisPrior:
    """The prior tool axis (3,) of the next estimate: the latest valid estimate's axis.

    A middle imprint cannot tell the tool's two ends apart, so the ICP takes the sign of
    its main axis from a prior direction of the tool's z axis in the grasp frame (see
    icp.initial_pose); `axis` None, before any valid estimate, is straight down. An
    estimate of an empty imprint says nothing of the axis and leaves the prior as it is.
    """

    def __init__(self, axis=None):
        self.axis = axis

    def update(self, estimate, index=0):
        """Take row `index` of a `PoseEstimate` as the prior where it is valid; return it."""
        if bool(estimate.valid[index]):
            self.axis = estimate.transform[index, :3, 2].cpu()
        return self.axis

    def estimate(self, estimator, points, mask, wrench, grasp_pose):
        """Return the `PoseEstimator`'s estimate of one imprint with this prior; update it.

        points (1, M, 3), mask (1, M), wrench (1, 6), grasp_pose (1, 4, 4), as
        `PoseEstimator.estimate`.
        """
        estimate = estimator.estimate(points, mask, wrench, grasp_pose, prior_axis=self.axis)
        self.update(estimate)
        return estimate


class LatestEstimate:
    """The estimate a controller acts on: the latest valid estimate's T_grasp_tool (4, 4).

    The `pose_estimator` node publishes no estimate for an imprint too small for a pose
    (its ICP answer then is that of an empty imprint, as much as 180 degrees off), and the
    controller keeps the last estimate it received; the experiments' perception and the
    replay follow the same rule. `pose` None before any estimate; until one is valid, the
    first estimate stands, the only one there is. `current`: whether the latest update was
    valid, so that `pose` is that observation's.
    """

    def __init__(self):
        self.pose = None
        self.current = False

    def update(self, estimate, index=0):
        """Take row `index` of a `PoseEstimate` where it is valid; return `pose` (4, 4)."""
        self.current = bool(estimate.valid[index])
        if self.pose is None or self.current:
            self.pose = estimate.transform[index].cpu().numpy()
        return self.pose
