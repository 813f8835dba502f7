"""A closest-point field: for every voxel around a tool model, its closest model points.

ICP's correspondence search is a lookup in this field instead of a distance matrix per
iteration (DESIGN.md's performance budget). Each voxel keeps the `candidates` model points
closest to its centre; a query picks the nearest of its voxel's candidates, which is the
exact nearest model point unless the model is sparser than the voxel size. The field is
built once per tool geometry, by exact search, and cached on disk under a hash of the
geometry and the grid, so a tool's second use costs a file read.
"""

import hashlib
import os
from pathlib import Path

import numpy as np
import torch

FIELD_VERSION = 3
BUILD_CHUNK = 16384


def default_cache_dir():
    """Return the cache folder: $BUBBLE_CELL_CACHE, else $XDG_CACHE_HOME/bubble_cell."""
    if os.environ.get('BUBBLE_CELL_CACHE'):
        return Path(os.environ['BUBBLE_CELL_CACHE'])
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'bubble_cell'


def exact_closest(query, model):
    """Return the closest model point (..., 3) to each query point (..., 3), brute force.

    Args:
        query: (B, M, 3) points.
        model: (P, 3) model points, same frame.
    """
    index = torch.cdist(query, model[None].expand(query.shape[0], -1, -1)).argmin(dim=2)
    return model[index]


def exact_closest_columns(query, model):
    """`exact_closest` of query points (B, 3, M) in columns; returns (B, 3, M)."""
    return exact_closest(query.transpose(1, 2), model).transpose(1, 2)


class ClosestPointField:
    """The closest model point, per voxel of a grid around the model (tool frame, m).

    Args:
        model: (P, 3) model points.
        voxel: grid spacing (m).
        margin: how far beyond the model's bounding box the grid reaches (m); queries
            outside it are clamped to its boundary (they are outliers anyway).
        cache_dir: where fields are cached; None for `default_cache_dir()`, False for none.
        candidates: model points kept per voxel.
    """

    def __init__(self, model, voxel=0.001, margin=0.02, cache_dir=None, candidates=4):
        self.model = torch.as_tensor(np.asarray(model, dtype=np.float32))
        self.voxel, self.candidates = float(voxel), min(int(candidates), len(self.model))
        points = self.model.numpy()
        self.origin = points.min(axis=0) - margin
        self.shape = tuple(int(n) for n in
                           np.ceil((points.max(axis=0) + margin - self.origin) / voxel) + 1)
        grid = np.array([voxel, margin, self.candidates, FIELD_VERSION], np.float64)
        self.key = hashlib.sha256(points.tobytes() + grid.tobytes()).hexdigest()[:32]
        self.cache_path = None if cache_dir is False else (
            Path(cache_dir or default_cache_dir()) / f'closest_point_field_{self.key}.npy')
        # (V, K): the candidates of each voxel, as model indices (what the cache stores)
        self.index = self._load_or_build()
        self._pack()
        self._scale = 1.0 / self.voxel
        self._offset = torch.as_tensor(-self.origin / self.voxel, dtype=torch.float32)
        strides = [self.shape[1] * self.shape[2], self.shape[2], 1]
        self._stride_column = torch.tensor(strides, dtype=torch.float32)[:, None]
        self._low = torch.zeros(3, 1)
        self._coordinate_offsets = torch.arange(3) * self.candidates
        self._high = torch.tensor(self.shape, dtype=torch.float32)[:, None] - 1

    def _pack(self):
        # Each voxel's lookup reads one contiguous row instead of chasing indices: per
        # voxel [x_1..x_K, y_1..y_K, z_1..z_K, |c_1|^2..|c_K|^2] of its candidates (V, 4K),
        # one 64-byte cache line for K = 4; and its nearest point [x, y, z, 0] (V, 4).
        candidates = self.model[self.index].permute(0, 2, 1)  # (V, 3, K)
        squared = (candidates ** 2).sum(1, keepdim=True)
        self._rows = torch.cat([candidates, squared], 1).reshape(len(self.index), -1)
        self._nearest = torch.cat([candidates[:, :, 0], torch.zeros(len(self.index), 1)], 1)

    def _load_or_build(self):
        path = self.cache_path
        if path is not None and path.exists():
            try:
                index = np.load(path)
                if index.shape == (int(np.prod(self.shape)), self.candidates):
                    return torch.as_tensor(index.astype(np.int64))
            except (OSError, ValueError):
                pass  # a damaged cache file is rebuilt below
        index = self._build()
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_suffix('.tmp.npy')
            np.save(temporary, index.numpy().astype(np.int32))
            temporary.replace(path)
        return index

    def _build(self):
        axes = [self.origin[i] + self.voxel * np.arange(n) for i, n in enumerate(self.shape)]
        grid = np.stack(np.meshgrid(*axes, indexing='ij'), -1).reshape(-1, 3)
        grid = torch.as_tensor(grid, dtype=torch.float32)
        index = torch.empty(len(grid), self.candidates, dtype=torch.int64)
        for start in range(0, len(grid), BUILD_CHUNK):
            distance = torch.cdist(grid[start:start + BUILD_CHUNK], self.model)
            index[start:start + BUILD_CHUNK] = torch.topk(
                distance, self.candidates, dim=1, largest=False).indices
        return index

    def to(self, device):
        """Move the field to a torch device ('cpu', 'cuda'); return self."""
        for name in ('model', 'index', '_rows', '_nearest', '_offset', '_stride_column',
                     '_low', '_high', '_coordinate_offsets'):
            setattr(self, name, getattr(self, name).to(device))
        return self

    def closest(self, query):
        """Return the closest model point (..., 3) of each query point (..., 3), tool frame."""
        shape = query.shape
        columns = query.reshape(-1, 3).T[None]
        return self.closest_columns(columns)[0].T.reshape(shape)

    def _flat_index(self, cells):
        """Flat voxel index (B, M) of voxel coordinates (B, 3, M), rounded and clamped."""
        cells = cells.round_().clamp_(min=self._low, max=self._high)
        # in float: exact, as V < 2^24
        return (cells * self._stride_column).sum(1).long()

    def voxels(self, query):
        """Return the flat voxel index (B, M) of query points (B, 3, M), tool frame."""
        return self._flat_index(query * self._scale + self._offset[:, None])

    def voxels_of(self, motion, columns):
        """Return `voxels` of the points motion[:, :, :3] @ columns + motion[:, :, 3:].

        motion (B, 3, 4): a rigid motion into the tool frame; columns (B, 3, M). The
        grid's scale and offset are folded into the motion: one batched product.
        """
        scaled = motion * self._scale
        shift = scaled[:, :, 3:] + self._offset[:, None]
        return self._flat_index(torch.baddbmm(shift, scaled[:, :, :3], columns))

    def closest_columns(self, query, coarse=False, voxels=None):
        """Return the closest model points (B, 3, M) of query points (B, 3, M), tool frame.

        The layout ICP works in: each coordinate a contiguous row, so that the per-point
        arithmetic runs over whole rows instead of strided triples. `coarse`: the model
        point nearest the query's voxel centre, off by up to a voxel's half diagonal, at
        a quarter of the cost. `voxels`: the query's `voxels`, when already known.
        """
        voxel = (self.voxels(query) if voxels is None else voxels).reshape(-1)
        batch, _, count = query.shape
        if coarse:
            best = self._nearest.index_select(0, voxel)[:, :3]
            return best.T.reshape(3, batch, count).transpose(0, 1)
        k = self.candidates
        rows = self._rows.index_select(0, voxel).view(-1, 4, k)  # (B*M, 4, K)
        flat = query.transpose(0, 1).reshape(3, -1, 1)
        # |c - q|^2 up to the query's own |q|^2, which does not change the argmin
        score = torch.addcmul(rows[:, 3], rows[:, 0], flat[0], value=-2)
        score.addcmul_(rows[:, 1], flat[1], value=-2).addcmul_(rows[:, 2], flat[2], value=-2)
        best = score.min(1).indices  # faster than argmin on CPU
        # the winner's x, y, z sit at k apart in its row
        best = rows.view(len(rows), -1).gather(1, best[:, None] + self._coordinate_offsets)
        return best.T.reshape(3, batch, count).transpose(0, 1)
