"""Depth images -> deformation maps -> tactile signature, and back-projection (appendix A.7).

Shapes follow numpy/torch: a depth image is (171, 224) (the PicoFlexx's 224 x 171), a
deformation map (140, 175), a tactile signature (20, 25) per membrane; leading batch and
membrane dimensions are allowed everywhere. Units: metres.

Deformation = reference depth - current depth: positive toward the camera, where the tool
pushes the membrane in. Invalid pixels (0 or NaN) are repaired as undeformed: their
deformation is 0 and the reference depth stands in for their depth (a documented repair,
docs/design.md); the mask of repaired pixels is returned for diagnostics.
"""

from dataclasses import dataclass

from bubble_msgs_py.contract import DEFORMATION_SIZE, DEPTH_SIZE, TACTILE_POOLING
import numpy as np
import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Crop:
    """The region of the depth image kept (pixels): top row, left column, height, width.

    The paper crops 224x171 to 175x140 to drop the noisy border; the default is centred.
    """

    top: int = (DEPTH_SIZE[1] - DEFORMATION_SIZE[1]) // 2
    left: int = (DEPTH_SIZE[0] - DEFORMATION_SIZE[0]) // 2
    height: int = DEFORMATION_SIZE[1]
    width: int = DEFORMATION_SIZE[0]

    def apply(self, image):
        """Return image[..., rows, cols] of the crop; works for numpy and torch."""
        return image[..., self.top:self.top + self.height, self.left:self.left + self.width]


def valid_mask(depth):
    """Return the mask of valid depth pixels: finite and positive."""
    if isinstance(depth, torch.Tensor):
        return torch.isfinite(depth) & (depth > 0)
    return np.isfinite(depth) & (depth > 0)


def reference_from_frames(frames, min_valid_fraction=0.5):
    """Return (reference (H, W) float32, valid (H, W) bool) from undeformed frames (N, H, W).

    Each pixel is the mean of its valid samples; a pixel valid in fewer than
    `min_valid_fraction` of the frames is invalid in the reference.
    """
    frames = np.asarray(frames, dtype=np.float64)
    valid = valid_mask(frames)
    count = valid.sum(axis=0)
    total = np.where(valid, frames, 0.0).sum(axis=0)
    reference = np.where(count > 0, total / np.maximum(count, 1), 0.0)
    ok = count >= max(1, min_valid_fraction * len(frames))
    return np.where(ok, reference, 0.0).astype(np.float32), ok


def deformation_map(depth, reference, reference_valid):
    """Return (deformation, repaired) for depth (..., H, W) against a reference (H, W).

    deformation: reference - depth, float32, 0 where either is invalid.
    repaired: the mask of pixels that were invalid in the frame but not in the reference.
    """
    depth = torch.as_tensor(depth, dtype=torch.float32)
    reference = torch.as_tensor(reference, dtype=torch.float32)
    reference_valid = torch.as_tensor(reference_valid, dtype=torch.bool)
    ok = valid_mask(depth) & reference_valid
    deformation = torch.where(ok, reference - torch.nan_to_num(depth), torch.zeros(()))
    return deformation, reference_valid & ~ok


def tactile_signature(deformation):
    """Return the tactile signature (..., 20, 25): 7x7 average pooling of (..., 140, 175)."""
    deformation = torch.as_tensor(deformation, dtype=torch.float32)
    shape = deformation.shape
    pooled = F.avg_pool2d(deformation.reshape(-1, 1, *shape[-2:]), TACTILE_POOLING)
    return pooled.reshape(*shape[:-2], *pooled.shape[-2:])


def upsample(tactile, size=(DEFORMATION_SIZE[1], DEFORMATION_SIZE[0])):
    """Return deformation maps (..., 140, 175) from tactile maps (..., 20, 25), bilinear."""
    tactile = torch.as_tensor(tactile, dtype=torch.float32)
    shape = tactile.shape
    up = F.interpolate(tactile.reshape(-1, 1, *shape[-2:]), size=size, mode='bilinear',
                       align_corners=False)
    return up.reshape(*shape[:-2], *size)


def camera_rays(intrinsics, crop=Crop()):
    """Return the rays (H, W, 3) of the cropped pixels, optical frame, unit z.

    A pixel of depth d lies at d * ray (m) in the camera's optical frame.
    """
    v, u = np.mgrid[crop.top:crop.top + crop.height, crop.left:crop.left + crop.width]
    rays = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                     np.ones(u.shape)], -1)
    return torch.as_tensor(rays, dtype=torch.float32)


def membrane_points(deformation, reference, rays, grasp_to_camera):
    """Return the deformed membrane points (..., H, W, 3) in the grasp frame (m).

    Args:
        deformation: (..., H, W) deformation maps (m), measured or predicted.
        reference: (H, W) cropped reference depth (m) of the same camera.
        rays: (H, W, 3) from `camera_rays`.
        grasp_to_camera: (..., 4, 4) T_grasp_camera, broadcast against the maps' batch.
    """
    depth = torch.as_tensor(reference, dtype=torch.float32) - deformation
    points = depth[..., None] * rays
    transform = torch.as_tensor(grasp_to_camera, dtype=torch.float32)
    rotation, translation = transform[..., :3, :3], transform[..., :3, 3]
    flat = points.reshape(*points.shape[:-3], -1, 3)
    moved = flat @ rotation.transpose(-1, -2) + translation[..., None, :]
    return moved.reshape(points.shape)
