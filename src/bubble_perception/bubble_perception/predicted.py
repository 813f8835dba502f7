"""The observation model on predicted tactile maps: imprints of many states at once (A.3).

The controller predicts tactile maps (B, 2, 20, 25) for every sample and step; the paper
upsamples them bilinearly to 175x140 and runs the imprint and ICP on them (appendix A.7,
fig. A.5 F). Back-projecting all 2 x 175 x 140 points of a few hundred states costs more
than the whole control budget, so this module evaluates the bilinear upsampling only on
every `stride`-th pixel of the 175x140 grid (the same values the full map has there) and
back-projects only the points the imprint keeps. The imprint rules are those of
`imprint.py` and the membrane geometry that of the live signature (its reference and
calibration).
"""

from bubble_msgs_py.calibration import SIDE_SIGN
from bubble_msgs_py.contract import DEFORMATION_SIZE, SIDES
from bubble_perception.imprint import Imprint, ImprintParams, near_core, select_imprint
import torch
import torch.nn.functional as F

# the controller's imprints: 128 points each, enough for a planar fit (benchmarks/perception)
PREDICTED_IMPRINT = ImprintParams(max_points=128)
# the top-10 % threshold of a smooth upsampled map, from every 4th of the pixels evaluated
QUANTILE_STRIDE = 4


class PredictedObservation:
    """Imprints of predicted tactile maps, in the grasp frame of each state's grasp width.

    Args:
        signature: the live `MembraneSignature`, with its reference captured.
        params: imprint rules and size (`PREDICTED_IMPRINT` by default).
        stride: evaluate every stride-th pixel of the 175x140 map in each direction.
    """

    def __init__(self, signature, params=PREDICTED_IMPRINT, stride=2, seed=0, device='cpu'):
        if not signature.has_reference:
            raise ValueError('the membrane signature has no reference yet')
        self.params, self.device = params, torch.device(device)
        height, width = DEFORMATION_SIZE[1], DEFORMATION_SIZE[0]
        rows, cols = torch.arange(0, height, stride), torch.arange(0, width, stride)
        # grid_sample at these pixels' centres gives what F.interpolate to 140x175 gives
        y = (rows.float() + 0.5) / height * 2 - 1
        x = (cols.float() + 0.5) / width * 2 - 1
        grid_y, grid_x = torch.meshgrid(y, x, indexing='ij')
        self.grid = torch.stack([grid_x, grid_y], -1)[None].to(self.device)
        references, valid, rays, rotation, offset = [], [], [], [], []
        for side in SIDES:
            depth, ok = signature.reference[side]
            references.append(depth[rows][:, cols].reshape(-1))
            valid.append(ok[rows][:, cols].reshape(-1))
            rays.append(signature.rays[side][rows][:, cols].reshape(-1, 3))
            transform = torch.as_tensor(signature.calibration[side].grasp_to_camera(0.0),
                                        dtype=torch.float32)
            count = len(references[-1])
            rotation.append(transform[:3, :3].expand(count, 3, 3))
            offset.append(transform[:3, 3].expand(count, 3))
        self.sign = torch.cat([torch.full((len(r),), SIDE_SIGN[s] / 2)
                               for s, r in zip(SIDES, references)]).to(self.device)
        to = lambda values: torch.cat(values).to(self.device)  # noqa: E731
        self.reference, self.valid, self.rays = to(references), to(valid), to(rays)
        self.rotation, self.offset = to(rotation), to(offset)
        generator = torch.Generator(device=self.device).manual_seed(seed)
        # fixed random priorities for the subsample: the same draw for every state, so
        # none is spent per call (the states differ in which pixels are selected)
        self.keys = torch.rand(len(self.reference), generator=generator, device=self.device)

    def deformation(self, tactile):
        """Return the strided upsampled deformations (B, N) of tactile maps (B, 2, 20, 25)."""
        batch = len(tactile)
        maps = tactile.reshape(batch * 2, 1, *tactile.shape[-2:]).float()
        up = F.grid_sample(maps, self.grid.expand(batch * 2, -1, -1, -1), mode='bilinear',
                           padding_mode='border', align_corners=False)
        return torch.where(self.valid, up.reshape(batch, -1), torch.zeros(()))

    def imprint(self, tactile, widths):
        """Return the `Imprint` of tactile maps (B, 2, 20, 25) m, grasp frame.

        `widths` (B,) m: each state's grasp width, which places the membranes.
        """
        deformation = self.deformation(tactile.to(self.device))
        index, valid = select_imprint(deformation, self.params, quantile_stride=QUANTILE_STRIDE,
                                      keys=self.keys)
        depth = self.reference[index] - torch.gather(deformation, 1, index)
        in_camera = depth[..., None] * self.rays[index]
        points = (self.rotation[index] @ in_camera[..., None])[..., 0] + self.offset[index]
        points[..., 0] += self.sign[index] * widths.to(self.device)[:, None]
        return Imprint(points, near_core(points, valid, self.params))
