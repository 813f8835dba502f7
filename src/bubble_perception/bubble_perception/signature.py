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
                                                membrane_points, reference_from_frames,
                                                tactile_signature)
from bubble_perception.imprint import extract_imprint, ImprintParams
import numpy as np
import torch
import torch.nn.functional as F


@dataclass
class SignatureFrame:
    """What one synchronised depth pair gives (torch tensors, metres, grasp frame).

    deformation: (2, 140, 175), left then right; tactile: (2, 20, 25);
    points: (2, 140, 175, 3); imprint: `Imprint` of batch 1; repaired: pixels repaired.
    """

    deformation: torch.Tensor
    tactile: torch.Tensor
    points: torch.Tensor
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

    def process(self, depth, grasp_width):
        """Return the `SignatureFrame` of depth images {side: (171, 224)} at a width (m)."""
        deformations, points, repaired = [], [], 0
        for side in SIDES:
            ref_depth, ref_valid = self.reference[side]
            deformation, fixed = deformation_map(self.crop.apply(np.asarray(depth[side])),
                                                 ref_depth, ref_valid)
            repaired += int(fixed.sum())
            grasp_to_camera = torch.as_tensor(
                self.calibration[side].grasp_to_camera(grasp_width), dtype=torch.float32)
            deformations.append(deformation)
            points.append(membrane_points(deformation, ref_depth, self.rays[side],
                                          grasp_to_camera))
        deformation = torch.stack(deformations)
        points = torch.stack(points)
        imprint = extract_imprint(deformation.reshape(1, -1), points.reshape(1, -1, 3),
                                  self.imprint_params, self._generator,
                                  eligible=self._supported(deformation).reshape(1, -1))
        return SignatureFrame(deformation, tactile_signature(deformation), points, imprint,
                              repaired)

    def _supported(self, deformation):
        """Return (2, H, W) bool: pixels over the threshold with enough neighbours over it."""
        over = (deformation >= self.imprint_params.min_deformation).float()[:, None]
        neighbours = F.conv2d(over, torch.ones(1, 1, 3, 3), padding=1)[:, 0] - over[:, 0]
        return (over[:, 0] > 0) & (neighbours >= self.min_support)
