"""The imprint: the membrane points that touch the tool (appendix A.3), batched.

Of each sample's membrane points (both membranes together), keep those whose deformation is
in the top 10% and at least 3 mm; then drop the points farther than 15 mm from the imprint
cluster. The paper does not define the cluster; we take its dense core, the points with
at least half the largest number of imprint neighbours within 15 mm, and measure each
point's distance to the nearest core point, so that an elongated imprint keeps its ends
while stray pixels, however deep, are dropped. Imprints differ in size: they come out
padded to `max_points` with a mask.
"""

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class ImprintParams:
    """The paper's thresholds (m, fractions) and our padding and sampling sizes.

    `max_points`: the imprint's random subsample. 256 points fit about as well as 512
    (benchmarks/perception.py and `perception_accuracy` compare them) in less ICP time.
    """

    top_fraction: float = 0.10
    min_deformation: float = 0.003
    cluster_radius: float = 0.015
    core_fraction: float = 0.5
    max_points: int = 256
    density_samples: int = 128


@dataclass
class Imprint:
    """Padded imprints: points (B, M, 3) in the grasp frame, mask (B, M), counts (B,).

    Each imprint's chosen points come first, in random order, then the padding.
    """

    points: torch.Tensor
    mask: torch.Tensor

    @property
    def counts(self):
        return self.mask.sum(dim=1)


def _subsample(mask, count, generator):
    """Return indices (B, count) of random members of `mask` (B, N); and their validity."""
    keys = torch.rand(mask.shape, generator=generator, device=mask.device)
    keys = torch.where(mask, keys, torch.full_like(keys, -1.0))
    values, index = torch.topk(keys, min(count, mask.shape[1]), dim=1)
    return index, values >= 0


def first_members(mask, count):
    """Return indices (B, count) of the first `count` members of `mask` (B, N); validity.

    For pixels that come in a fixed random order: the same subsample as random
    priorities would give, found by binary search in the running count of members
    instead of a top-k over all N.
    """
    # the running count in place, in the narrowest integers that hold it: the (B, N)
    # pass's memory is most of the cost
    dtype = torch.int16 if mask.shape[1] < 2 ** 15 else torch.int32
    running = mask.to(dtype).cumsum_(1)
    wanted = torch.arange(1, count + 1, dtype=dtype, device=mask.device)
    index = torch.searchsorted(running, wanted.expand(len(mask), count).contiguous())
    valid = index < mask.shape[1]
    return index.clamp_(max=mask.shape[1] - 1), valid


def imprint_threshold(deformation, params=ImprintParams()):
    """Return each sample's imprint threshold (B, 1) (m) from deformations (B, N).

    The (1 - top_fraction) quantile, taken as an order statistic (selection, not a full
    sort), and at least `min_deformation`. The selection runs only on the samples whose
    quantile may pass that floor: where `rank` or more values lie below it, the floor is
    the threshold (for the controller's predicted maps, nearly every one).
    """
    rank = int(round((1.0 - params.top_fraction) * (deformation.shape[1] - 1))) + 1
    if deformation.device.type != 'cpu':
        return _threshold_every_row(deformation, rank, params.min_deformation)
    return _threshold_selected_rows(deformation, rank, params.min_deformation)


def _threshold_selected_rows(deformation, rank, floor):
    """`imprint_threshold` on the CPU: the selection on the rows that need it only.

    Which rows do is a count read back to the host (`nonzero`), free on the CPU.
    """
    threshold = torch.full((len(deformation), 1), floor, dtype=deformation.dtype,
                           device=deformation.device)
    below = _count(deformation < floor)
    rows = torch.nonzero(below < rank)[:, 0]
    if len(rows):
        selected = torch.kthvalue(deformation.index_select(0, rows), rank, dim=1,
                                  keepdim=True).values
        threshold[rows] = torch.clamp(selected, min=floor)
    return threshold


def _threshold_every_row(deformation, rank, floor):
    """`imprint_threshold` on a GPU: the selection on every row, nothing read back.

    The same values: where `rank` or more values lie below the floor, the rank-th is
    below it too, and the clamp makes it the floor.
    """
    selected = torch.kthvalue(deformation, rank, dim=1, keepdim=True).values
    return torch.clamp(selected, min=floor)


def select_imprint(deformation, params=ImprintParams(), generator=None, eligible=None):
    """Return (index (B, M), valid (B, M)): a random subsample of the imprint's pixels.

    The pixels whose deformation (B, N) (m) is in the top `top_fraction` and at least
    `min_deformation`, and `eligible` (B, N) if given; at most `max_points` per sample,
    the chosen first, in random order.
    """
    selected = deformation >= imprint_threshold(deformation, params)
    if eligible is not None:
        selected = selected & eligible
    return _subsample(selected, params.max_points, generator)


def _count(flags):
    """Return the number of true flags (...) along the last axis of bools (..., S)."""
    return flags.view(torch.uint8).sum(dim=-1, dtype=torch.int32)


def near_core(chosen, valid, params=ImprintParams()):
    """Return the mask (B, M) of chosen points (B, M, 3) within the radius of the core.

    The core: the points with at least `core_fraction` of the largest number of imprint
    neighbours within `cluster_radius`, counted among a sample of the chosen points.
    """
    samples = min(params.density_samples, chosen.shape[1])
    # an invalid sample is moved 1 km away, so that it neighbours nothing
    far = torch.where(valid[:, :samples, None], 0.0, 1e3)
    sample_points = chosen[:, :samples] + far
    # squared distances (B, M, S) as one batched product, [p, |p|^2, 1] . [-2 q, 1, |q|^2],
    # then tested in place: 1.0 for a neighbour. The counts are float sums and a batched
    # product (exact: integers far below 2^24); at B = 201 states these (B, M, S) passes are
    # most of the imprint's cost, and a bool relation's comparison and byte counts cost
    # twice as much
    ones = torch.ones_like(chosen[..., :1])
    near = torch.cat([chosen, (chosen * chosen).sum(-1, keepdim=True), ones], -1) @ \
        torch.cat([-2 * sample_points, ones[:, :samples],
                   (sample_points * sample_points).sum(-1, keepdim=True)], -1).transpose(1, 2)
    near.le_(params.cluster_radius ** 2)
    density = near.sum(-1).masked_fill_(~valid, 0)
    core_sample = density[:, :samples] >= params.core_fraction * density.max(
        dim=1, keepdim=True).values
    touches_core = torch.bmm(near, core_sample.to(near.dtype)[..., None])[..., 0] > 0
    return valid & touches_core


def extract_imprint(deformation, points, params=ImprintParams(), generator=None,
                    eligible=None):
    """Return the `Imprint` of deformation maps and their membrane points.

    Args:
        deformation: (B, N) deformations (m) of every membrane pixel of a sample (both
            membranes flattened together), 0 where invalid.
        points: (B, N, 3) the same pixels' membrane points, grasp frame (m).
        generator: torch.Generator for the random subsampling (seeded: reproducible).
        eligible: optional (B, N) bool; only these pixels may join the imprint.
    """
    index, valid = select_imprint(deformation, params, generator, eligible)
    chosen = torch.gather(points, 1, index[..., None].expand(-1, -1, 3))
    return Imprint(chosen, near_core(chosen, valid, params))
