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
from bubble_msgs_py.contract import DEFORMATION_SIZE, SIDES, TACTILE_SIZE
from bubble_perception.device import resolve_device
from bubble_perception.imprint import (first_members, Imprint, imprint_threshold, ImprintParams,
                                       near_core)
import torch
import torch.nn.functional as F

# the controller's imprints: 128 points each, enough for a planar fit (benchmarks/perception);
# their floor half the live one's, since the maps are average-pooled (see the controller's
# `ControllerParams.map_imprint_floor`)
PREDICTED_IMPRINT = ImprintParams(max_points=128, min_deformation=0.0015)
# the top-10 % threshold of a smooth upsampled map, from every 4th of the pixels evaluated
QUANTILE_STRIDE = 4
TACTILE_WIDTH = TACTILE_SIZE[0]
SIDE_BY_SIDE_WIDTH = 2 * TACTILE_WIDTH + 2  # see PredictedObservation.__init__


class PredictedObservation:
    """Imprints of predicted tactile maps, in the grasp frame of each state's grasp width.

    The pixels are kept in a fixed random order (`pixels`: their flat index, left
    membrane then right, stride-th rows and columns), so that an imprint's random
    subsample is its first pixels in that order: no random draw or top-k per state.

    Args:
        signature: the live `MembraneSignature`, with its reference captured.
        params: imprint rules and size (`PREDICTED_IMPRINT` by default).
        stride: evaluate every stride-th pixel of the 175x140 map in each direction.
    """

    def __init__(self, signature, params=PREDICTED_IMPRINT, stride=2, seed=0, device='cpu'):
        if not signature.has_reference:
            raise ValueError('the membrane signature has no reference yet')
        self.params, self.device = params, resolve_device(device)
        height, width = DEFORMATION_SIZE[1], DEFORMATION_SIZE[0]
        rows, cols = torch.arange(0, height, stride), torch.arange(0, width, stride)
        # grid_sample at these pixels' centres gives what F.interpolate to 140x175 gives;
        # both maps are sampled side by side, [left, its last column, right's first,
        # right], so that the repeated columns stand in for each map's border padding
        columns = (cols.float() + 0.5) / width * TACTILE_WIDTH - 0.5  # in map pixels
        grid_y, grid_x = torch.meshgrid((rows.float() + 0.5) / height * 2 - 1, columns,
                                        indexing='ij')
        valid, geometry, grid = [], [], []
        for k, side in enumerate(SIDES):
            depth, ok = signature.reference[side]
            valid.append(ok[rows][:, cols].reshape(-1))
            rays = signature.rays[side][rows][:, cols].reshape(-1, 3)
            transform = torch.as_tensor(signature.calibration[side].grasp_to_camera(0.0),
                                        dtype=torch.float32)
            # a pixel's point at depth d is d (R ray) + t, its x moved by sign / 2 of the
            # width: rows [R ray, t, sign / 2, reference depth] let one gather place them
            geometry.append(torch.cat([rays @ transform[:3, :3].T,
                                       transform[:3, 3].expand(len(rays), 3),
                                       torch.full((len(rays), 1), SIDE_SIGN[side] / 2),
                                       depth[rows][:, cols].reshape(-1, 1)], 1))
            x = grid_x + k * (TACTILE_WIDTH + 2)
            grid.append(torch.stack([(2 * x + 1) / SIDE_BY_SIDE_WIDTH - 1, grid_y], -1)
                        .reshape(-1, 2))
        generator = torch.Generator().manual_seed(seed)
        self.pixels = torch.argsort(torch.rand(len(torch.cat(valid)), generator=generator),
                                    descending=True)
        order = lambda values: torch.cat(values)[self.pixels].to(self.device)  # noqa: E731
        # (N,) 1 where the reference is valid, else 0: a product zeroes the invalid
        # pixels of every state in a tenth of a masked fill's time
        self.valid = order(valid).float()
        if bool(self.valid.all()):
            self.valid = None  # a reference valid everywhere: nothing to zero
        self.geometry = order(geometry)  # (N, 8): ray (3), offset (3), sign / 2, depth
        self.grid = order(grid)[None, None]  # (1, 1, N, 2)
        # where the every-QUANTILE_STRIDE-th pixels of the flat layout now are
        rank = torch.argsort(self.pixels)
        self.quantile_index = rank[::QUANTILE_STRIDE].sort().values.to(self.device)

    def deformation(self, tactile):
        """Return the upsampled deformations (B, N) of tactile maps (B, 2, 20, 25) m.

        At the pixels of `pixels`, in that order; 0 where the reference is invalid.
        """
        maps = tactile.float()
        side_by_side = torch.cat([maps[:, 0], maps[:, 0, :, -1:], maps[:, 1, :, :1],
                                  maps[:, 1]], -1)[:, None]
        up = F.grid_sample(side_by_side, self.grid.expand(len(maps), -1, -1, -1),
                           mode='bilinear', padding_mode='border', align_corners=False)
        up = up.reshape(len(maps), -1)
        return up if self.valid is None else up.mul_(self.valid)

    def imprint(self, tactile, widths):
        """Return the `Imprint` of tactile maps (B, 2, 20, 25) m, grasp frame.

        `widths` (B,) m: each state's grasp width, which places the membranes.
        """
        deformation = self.deformation(tactile.to(self.device))
        threshold = imprint_threshold(deformation.index_select(1, self.quantile_index),
                                      self.params)
        index, valid = first_members(deformation >= threshold, self.params.max_points)
        rows = self.geometry.index_select(0, index.reshape(-1)).view(*index.shape, 8)
        depth = rows[..., 7] - torch.gather(deformation, 1, index)
        points = torch.addcmul(rows[..., 3:6], depth[..., None], rows[..., :3])
        points[..., 0] += rows[..., 6] * widths.to(self.device)[:, None]
        return Imprint(points, near_core(points, valid, self.params))
