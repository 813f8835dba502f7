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
        # (V, K): the candidates of each voxel, together in memory; the model in columns
        # (3, P), so that the per-candidate arithmetic runs over whole rows
        self.index = self._load_or_build()
        self._columns = self.model.T.contiguous()
        # (3, V): each voxel's nearest model point, for the coarse lookup
        self._nearest = self._columns.index_select(1, self.index[:, 0].contiguous()).contiguous()
        self._squared = (self.model ** 2).sum(-1)
        self._scale = 1.0 / self.voxel
        self._offset = torch.as_tensor(-self.origin / self.voxel, dtype=torch.float32)
        self._strides = [self.shape[1] * self.shape[2], self.shape[2], 1]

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
        for name in ('model', 'index', '_columns', '_nearest', '_squared', '_offset'):
            setattr(self, name, getattr(self, name).to(device))
        return self

    def closest(self, query):
        """Return the closest model point (..., 3) of each query point (..., 3), tool frame."""
        shape = query.shape
        columns = query.reshape(-1, 3).T[None]
        return self.closest_columns(columns)[0].T.reshape(shape)

    def closest_columns(self, query, coarse=False):
        """Return the closest model points (B, 3, M) of query points (B, 3, M), tool frame.

        The layout ICP works in: each coordinate a contiguous row, so that the per-point
        arithmetic runs over whole rows instead of strided triples. `coarse`: the model
        point nearest the query's voxel centre, off by up to a voxel's half diagonal, at
        half the cost.
        """
        voxel = None
        for axis in range(3):
            cell = torch.round(query[:, axis] * self._scale + self._offset[axis]).long()
            cell = cell.clamp_(min=0, max=self.shape[axis] - 1) * self._strides[axis]
            voxel = cell if voxel is None else voxel.add_(cell)
        if coarse:
            return self._nearest.index_select(1, voxel.view(-1)).view(
                3, *query.shape[::2]).transpose(0, 1)
        index = self.index.index_select(0, voxel.view(-1)).T.contiguous()  # (K, B*M)
        candidates = self._columns.index_select(1, index.view(-1)).view(3, *index.shape)
        flat = query.transpose(0, 1).reshape(3, 1, -1)
        # |c - q|^2 up to the query's own |q|^2, which does not change the argmin
        score = self._squared[index] - 2 * (candidates * flat).sum(0)  # (K, B*M)
        best, nearest = score[0], index[0]
        for rank in range(1, len(index)):  # K rows: cheaper than a strided argmin
            better = score[rank] < best
            best = torch.where(better, score[rank], best)
            nearest = torch.where(better, index[rank], nearest)
        return self._columns.index_select(1, nearest).view(
            3, *query.shape[::2]).transpose(0, 1)
