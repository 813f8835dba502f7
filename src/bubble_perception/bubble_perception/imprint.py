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

    `max_points`: the imprint's random subsample. 256 fits as well as 512 (median angle
    error 1.1 against 0.9 degrees in benchmarks/perception.py, and within each other's
    spread in `perception_accuracy`) at 0.7 of the ICP time.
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


def _subsample(mask, count, generator, keys=None):
    """Return indices (B, count) of random members of `mask` (B, N); and their validity.

    `keys` (N,) in [0, 1): fixed random priorities to use instead of fresh ones.
    """
    if keys is None:
        keys = torch.rand(mask.shape, generator=generator, device=mask.device)
    keys = keys.expand(mask.shape)
    keys = torch.where(mask, keys, torch.full_like(keys, -1.0))
    values, index = torch.topk(keys, min(count, mask.shape[1]), dim=1)
    return index, values >= 0


def select_imprint(deformation, params=ImprintParams(), generator=None, eligible=None,
                   quantile_stride=1, keys=None):
    """Return (index (B, M), valid (B, M)): a random subsample of the imprint's pixels.

    The pixels whose deformation (B, N) (m) is in the top `top_fraction` and at least
    `min_deformation`, and `eligible` (B, N) if given; at most `max_points` per sample,
    the chosen first, in random order. `quantile_stride` > 1 takes the top fraction's
    threshold from every stride-th pixel only (for smooth maps); `keys` see `_subsample`.
    """
    # the (1 - top_fraction) quantile as an order statistic: selection, not a full sort
    sample = deformation[:, ::quantile_stride]
    rank = int(round((1.0 - params.top_fraction) * (sample.shape[1] - 1))) + 1
    threshold = torch.kthvalue(sample, rank, dim=1, keepdim=True).values
    threshold = torch.clamp(threshold, min=params.min_deformation)
    selected = deformation >= threshold
    if eligible is not None:
        selected = selected & eligible
    return _subsample(selected, params.max_points, generator, keys)


def near_core(chosen, valid, params=ImprintParams()):
    """Return the mask (B, M) of chosen points (B, M, 3) within the radius of the core.

    The core: the points with at least `core_fraction` of the largest number of imprint
    neighbours within `cluster_radius`, counted among a sample of the chosen points.
    """
    samples = min(params.density_samples, chosen.shape[1])
    sample_points, sample_valid = chosen[:, :samples], valid[:, :samples]
    # squared distances by one batched matmul; neighbours as 0/1 floats, so that counting
    # them and finding the core's are matmuls too
    squared = ((chosen ** 2).sum(-1)[:, :, None] + (sample_points ** 2).sum(-1)[:, None, :]
               - 2 * chosen @ sample_points.transpose(1, 2))
    near = (squared <= params.cluster_radius ** 2).float() * sample_valid[:, None, :]
    density = near.sum(dim=2) * valid
    core_sample = density[:, :samples] >= params.core_fraction * density.max(
        dim=1, keepdim=True).values
    touches_core = (near @ core_sample.float()[..., None])[..., 0] > 0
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
