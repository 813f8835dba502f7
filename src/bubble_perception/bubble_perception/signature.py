"""One bubble pair's membrane signature: reference, deformation, tactile map, points, imprint.

The per-frame pipeline of the `deformation` node (appendix A.7 and the imprint of A.3),
kept free of ROS: give it the two depth images and the grasp width, get everything the
node publishes. The reference is the mean of several frames of the undeformed membranes.

Our addition, where the paper is silent: a pixel joins the imprint only if at least
`min_support` of its 8 neighbours also pass the 3 mm threshold. With about 1 mm of
time-of-flight noise, a few dozen undeformed pixels per frame pass it alone, scattered over
the membrane, and would bend the imprint's main axis; real contact comes in patches.
"""

from dataclasses import dataclass

from bubble_msgs_py.contract import SIDES
from bubble_perception.depth_processing import (camera_rays, Crop, deformation_map,
                                                reference_from_frames, tactile_signature)
from bubble_perception.imprint import Imprint, ImprintParams, near_core, select_imprint
import numpy as np
import torch
import torch.nn.functional as F


@dataclass
class SignatureFrame:
    """What one synchronised depth pair gives (torch tensors, metres, grasp frame).

    deformation: (2, 140, 175), left then right; tactile: (2, 20, 25); imprint: `Imprint`
    of batch 1, its points back-projected (`depth_processing.membrane_points`' geometry);
    repaired: pixels repaired.
    """

    deformation: torch.Tensor
    tactile: torch.Tensor
    imprint: object
    repaired: int


class MembraneSignature:
    """Turns depth pairs into deformation maps, tactile signatures and imprints.

    Args:
        intrinsics: {side: PinholeIntrinsics} of the two cameras.
        calibration: {side: BubbleCalibration}.
        crop: the `Crop` applied to the depth images.
    """

    def __init__(self, intrinsics, calibration, crop=Crop(), imprint_params=ImprintParams(),
                 seed=0, min_support=3):
        self.crop, self.calibration, self.imprint_params = crop, calibration, imprint_params
        self.min_support = min_support
        self.rays = {side: camera_rays(intrinsics[side], crop) for side in SIDES}
        self._flat_rays = torch.stack([self.rays[s].reshape(-1, 3) for s in SIDES])  # (2, HW, 3)
        self.reference = None
        self._generator = torch.Generator().manual_seed(seed)

    @property
    def has_reference(self):
        return self.reference is not None

    def set_reference(self, frames):
        """Set the reference from undeformed frames {side: (N, 171, 224) depth}."""
        reference = {}
        for side in SIDES:
            depth, valid = reference_from_frames(np.asarray(frames[side]))
            if valid.mean() < 0.2:
                raise ValueError(f'the {side} reference frames are mostly invalid '
                                 f'({100 * valid.mean():.0f}% valid pixels)')
            reference[side] = (torch.as_tensor(self.crop.apply(depth)),
                               torch.as_tensor(self.crop.apply(valid)))
        self.reference = reference
        # (2, H W): both membranes' reference depths, for `_points`
        self._flat_reference = torch.stack([reference[s][0].reshape(-1) for s in SIDES])

    def process(self, depth, grasp_width):
        """Return the `SignatureFrame` of depth images {side: (171, 224)} at a width (m)."""
        return self.process_batch({side: np.asarray(depth[side])[None] for side in SIDES},
                                  [grasp_width])[0]

    def process_batch(self, depths, grasp_widths):
        """Return the `SignatureFrame`s of B depth pairs {side: (B, 171, 224)} at widths (B,) m.

        One pass of batched tensor work for all B (the replay's batches of depth pairs).
        """
        deformations, transforms, repaired = [], [], 0
        for side in SIDES:
            ref_depth, ref_valid = self.reference[side]
            deformation, fixed = deformation_map(self.crop.apply(np.asarray(depths[side])),
                                                 ref_depth, ref_valid)
            repaired = repaired + fixed.flatten(1).sum(1)
            deformations.append(deformation)
            transforms.append(np.stack([self.calibration[side].grasp_to_camera(width)
                                        for width in grasp_widths]))
        deformation = torch.stack(deformations, 1)  # (B, 2, H, W)
        batch = len(deformation)
        index, valid = select_imprint(deformation.reshape(batch, -1), self.imprint_params,
                                      self._generator,
                                      eligible=self._supported(deformation).reshape(batch, -1))
        points = self._points(deformation, index,
                              torch.as_tensor(np.stack(transforms, 1), dtype=torch.float32))
        imprint = Imprint(points, near_core(points, valid, self.imprint_params))
        tactile = tactile_signature(deformation)
        return [SignatureFrame(deformation[k], tactile[k],
                               Imprint(imprint.points[k:k + 1], imprint.mask[k:k + 1]),
                               int(repaired[k])) for k in range(batch)]

    def _points(self, deformation, index, grasp_to_camera):
        """Return the membrane points (B, M, 3), grasp frame, of the pixels `index` (B, M).

        `index`: flat over both membranes' pixels of deformation (B, 2, H, W); grasp_to_camera
        (B, 2, 4, 4) T_grasp_camera per sample and side. Only the imprint's pixels are
        back-projected: all the membranes' points were half the signature's time (32 pairs).
        """
        pixels = deformation[0, 0].numel()
        side, pixel = index // pixels, index % pixels
        depth = self._flat_reference[side, pixel] - torch.gather(deformation.flatten(1), 1,
                                                                 index)
        camera = depth[..., None] * self._flat_rays[side, pixel]  # (B, M, 3), optical frame
        transform = grasp_to_camera[torch.arange(len(index))[:, None], side]  # (B, M, 4, 4)
        return (transform[..., :3, :3] @ camera[..., None])[..., 0] + transform[..., :3, 3]

    def _supported(self, deformation):
        """Return (..., H, W) bool: pixels over the threshold with enough neighbours over it."""
        over = deformation >= self.imprint_params.min_deformation
        # the 3x3 box sums as two passes of three shifted rows, in bytes (counts up to 9):
        # exact, and an eighth of a one-channel convolution's time and a quarter of float
        # sums' fresh memory
        padded = F.pad(over.view(torch.uint8).reshape(-1, *deformation.shape[-2:]),
                       (1, 1, 1, 1))
        rows = padded[..., :-2] + padded[..., 1:-1]
        rows += padded[..., 2:]
        box = rows[..., :-2, :] + rows[..., 1:-1, :]
        box += rows[..., 2:, :]
        # the box counts the pixel itself where it is over
        return over & (box.reshape(deformation.shape) >= self.min_support + 1)
