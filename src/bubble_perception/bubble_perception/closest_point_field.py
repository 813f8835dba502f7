"""Closest points on a tool model: brute force, and a field cached per voxel.

ICP pairs each imprint point with its closest point on the model (Besl and McKay's
closest point on the shape). The model comes as a point cloud, so we take the surface
near a model point as its tangent plane: the closest surface point of a query is its
projection onto the tangent plane of its nearest model point. Against the bare points
(about 2 mm apart on a 2048-point marker) the pairs are off by up to half that spacing
along the surface, which biased the fitted angle by 1-2 degrees. The normals come from the
model's own points (the least-variance direction of each one's neighbours), so any point
cloud on `/tool/model` works. The nearest model point itself is kept as the other lookup:
ICP's first iterations use it, since it also pulls along the surface.

`exact` mode finds the nearest model point by brute force. The closest-point field
(`fast` mode, for the controller's time budget; docs/design.md) keeps, per voxel of a grid
around the model, the index of the model point nearest the voxel centre, and per model
point the point and its tangent plane, each one 16-byte row: a query reads its voxel's
index, then that row. The plane lookup moves the query along the normal only, so it is
off the surface by the curvature within half a voxel (0.05 mm on a 7.5 mm radius), not
by the voxel size; the point lookup is off by up to half a voxel's diagonal. The field is
built once per tool geometry, by brute force, and cached on disk under a hash of the
geometry and the grid, so a tool's second use costs a file read, and a process's second
(`ClosestPointField.shared`) nothing.
"""

from collections import OrderedDict
import hashlib
import os
from pathlib import Path

from bubble_perception.device import resolve_device
import numpy as np
import torch

FIELD_VERSION = 4
CHUNK_DISTANCES = 32_000_000  # distances per brute-force block: 128 MB, whatever the model
NORMAL_NEIGHBOURS = 12
VOXEL, MARGIN = 0.001, 0.02  # the field's default grid spacing and reach beyond the model (m)
SHARED_FIELDS = 4  # fields kept per process by `ClosestPointField.shared`: the latest tools
_SHARED = OrderedDict()  # (geometry key, cache folder, device) -> ClosestPointField


def default_cache_dir():
    """Return the cache folder: $BUBBLE_CELL_CACHE, else $XDG_CACHE_HOME/bubble_cell."""
    if os.environ.get('BUBBLE_CELL_CACHE'):
        return Path(os.environ['BUBBLE_CELL_CACHE'])
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'bubble_cell'


def _chunk(model):
    """Query rows per brute-force block against a model of P points."""
    return max(1, CHUNK_DISTANCES // max(len(model), 1))


def nearest_index(query, model):
    """Return the index (N,) of the nearest model point (P, 3) of each query point (N, 3)."""
    index = torch.empty(len(query), dtype=torch.int64, device=query.device)
    chunk = _chunk(model)
    for start in range(0, len(query), chunk):
        index[start:start + chunk] = torch.cdist(query[start:start + chunk], model).argmin(dim=1)
    return index


def model_normals(model, neighbours=NORMAL_NEIGHBOURS):
    """Return unit surface normals (P, 3) of model points (P, 3), sign arbitrary.

    Each is the least-variance direction of the point's `neighbours` nearest model points.
    """
    model = torch.as_tensor(model, dtype=torch.float32)
    count = min(neighbours, len(model))
    normals = torch.empty_like(model)
    chunk = _chunk(model)
    for start in range(0, len(model), chunk):
        near = torch.topk(torch.cdist(model[start:start + chunk], model), count,
                          dim=1, largest=False).indices
        patch = model[near] - model[near].mean(dim=1, keepdim=True)  # (n, k, 3)
        _, vectors = torch.linalg.eigh(patch.transpose(1, 2) @ patch)
        normals[start:start + chunk] = vectors[..., 0]
    return normals


def onto_plane(query, foot, normal):
    """Return query points (..., 3) projected onto the planes through `foot` with `normal`."""
    return query - ((query - foot) * normal).sum(-1, keepdim=True) * normal


def exact_closest(query, model, normals=None, surface=True):
    """Return the closest surface point (B, M, 3) of each query point (B, M, 3), brute force.

    Args:
        query: (B, M, 3) points.
        model: (P, 3) model points, same frame.
        normals: (P, 3) `model_normals` of the model; None computes them.
        surface: False returns the nearest model point itself.
    """
    index = nearest_index(query.reshape(-1, 3), model).view(query.shape[:-1])
    if not surface:
        return model[index]
    if normals is None:
        normals = model_normals(model)
    return onto_plane(query, model[index], normals[index])


def exact_closest_columns(query, model, normals=None, surface=True):
    """`exact_closest` of query points (B, 3, M) in columns; returns (B, 3, M)."""
    return exact_closest(query.transpose(1, 2), model, normals, surface).transpose(1, 2)


def _geometry_key(points, voxel, margin):
    """Return the cache key of a model's field: a hash of its points (P, 3) and its grid."""
    grid = np.array([voxel, margin, NORMAL_NEIGHBOURS, FIELD_VERSION], np.float64)
    return hashlib.sha256(points.tobytes() + grid.tobytes()).hexdigest()[:32]


class ClosestPointField:
    """The closest surface point, per voxel of a grid around the model (tool frame, m).

    Args:
        model: (P, 3) model points.
        voxel: grid spacing (m).
        margin: how far beyond the model's bounding box the grid reaches (m); queries
            outside it are clamped to its boundary (they are outliers anyway).
        cache_dir: where fields are cached; None for `default_cache_dir()`, False for none.
    """

    def __init__(self, model, voxel=VOXEL, margin=MARGIN, cache_dir=None):
        self.model = torch.as_tensor(np.asarray(model, dtype=np.float32))
        self.voxel = float(voxel)
        points = self.model.numpy()
        self.origin = points.min(axis=0) - margin
        self.shape = tuple(int(n) for n in
                           np.ceil((points.max(axis=0) + margin - self.origin) / voxel) + 1)
        self.key = _geometry_key(points, self.voxel, margin)
        self.cache_path = None if cache_dir is False else (
            Path(cache_dir or default_cache_dir()) / f'closest_point_field_{self.key}.npy')
        self.normals = model_normals(self.model)
        # (V,) int32: each voxel centre's nearest model point (what the cache stores)
        self.index = self._load_or_build()
        # (4, P) each: per model point c, [c_x, c_y, c_z, 0] and its tangent plane as
        # [n_x, n_y, n_z, n . c]. A lookup reads its voxel's point index, then that
        # point's column: two gathers, the second from a table that stays in cache, cost
        # less than one from (4, V) tables (and the field holds a ninth of the memory),
        # and the four rows make a lookup's coordinates come out contiguous (element-wise
        # work on strided ones costs several times as much on the CPU)
        model, normals = self.model.T, self.normals.T
        self._nearest = torch.cat([model, torch.zeros(1, model.shape[1])])
        self._planes = torch.cat([normals, (normals * model).sum(0, keepdim=True)])
        self._scale = 1.0 / self.voxel
        self._offset = torch.as_tensor(-self.origin / self.voxel, dtype=torch.float32)
        strides = [self.shape[1] * self.shape[2], self.shape[2], 1]
        self._stride_column = torch.tensor(strides, dtype=torch.float32)[:, None]
        self._low = torch.zeros(3, 1)
        self._grid = (self._offset.tolist(), [float(n) for n in strides])  # offset, strides
        self._high = torch.tensor(self.shape, dtype=torch.float32)[:, None] - 1

    @classmethod
    def shared(cls, model, cache_dir=None, device='cpu'):
        """Return the field of `model` (P, 3) on `device`, built once per process.

        For the latest `SHARED_FIELDS` geometries: the replay's perception and its
        controller, and an experiment's controllers, fit the same tool, and loading a
        field (its index file and the model's normals) is not free. The field is
        read-only to ICP.
        """
        points = np.asarray(model, dtype=np.float32)
        device = resolve_device(device)
        key = (_geometry_key(points, VOXEL, MARGIN), str(cache_dir), str(device))
        field = _SHARED.pop(key, None)
        if field is None:
            field = cls(points, cache_dir=cache_dir).to(device)
        _SHARED[key] = field
        while len(_SHARED) > SHARED_FIELDS:
            _SHARED.popitem(last=False)
        return field

    def _centres(self):
        """Return the voxel centres (V, 3), in the flat index's order."""
        axes = [self.origin[i] + self.voxel * np.arange(n) for i, n in enumerate(self.shape)]
        grid = np.stack(np.meshgrid(*axes, indexing='ij'), -1).reshape(-1, 3)
        return torch.as_tensor(grid, dtype=torch.float32)

    def _load_or_build(self):
        path = self.cache_path
        if path is not None and path.exists():
            try:
                index = np.load(path)
                if index.shape == (int(np.prod(self.shape)),) and index.dtype == np.int32:
                    return torch.from_numpy(index)
            except (OSError, ValueError):
                pass  # a damaged cache file is rebuilt below
        index = nearest_index(self._centres(), self.model).int()
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_suffix('.tmp.npy')
            np.save(temporary, index.numpy())
            temporary.replace(path)
        return index

    def to(self, device):
        """Move the field to a torch device ('cpu', 'cuda'); return self."""
        for name in ('model', 'normals', 'index', '_nearest', '_planes', '_offset',
                     '_stride_column',
                     '_low', '_high'):
            setattr(self, name, getattr(self, name).to(device))
        return self

    def closest(self, query):
        """Return the closest surface point (..., 3) of each query point (..., 3), tool frame."""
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

    def closest_columns(self, query, voxels=None, surface=True):
        """Return the closest surface points (B, 3, M) of query points (B, 3, M), tool frame.

        The layout ICP works in: each coordinate a contiguous row, so that the per-point
        arithmetic runs over whole rows. `voxels`: the query's `voxels`, when known.
        `surface` False: the model point nearest the voxel centre instead, off by up to
        a voxel's half diagonal from the query's nearest.
        """
        voxel = (self.voxels(query) if voxels is None else voxels).reshape(-1)
        batch, _, count = query.shape
        if not surface:
            nearest = self._rows(self._nearest, voxel)
            return nearest.view(4, batch, count)[:3].transpose(0, 1)
        plane = self._rows(self._planes, voxel).view(4, batch, count)
        normal = plane[:3].transpose(0, 1)
        along = (query * normal).sum(1, keepdim=True) - plane[3, :, None]
        return query - along * normal

    def _rows(self, table, voxel):
        """Return the (4, N) columns of `table` (4, P) for flat voxel indices (N,)."""
        return table.index_select(1, self.index.index_select(0, voxel))

    def plane_voxels(self, x):
        """Return the x part (B, M) of the flat voxel index of tool-frame x coordinates (B, M).

        For queries that move in the y-z plane only (planar ICP): computed once.
        """
        cells = (x * self._scale).add_(self._grid[0][0]).round_().clamp_(0, self.shape[0] - 1)
        return cells.mul_(self._grid[1][0])

    def closest_in_plane(self, x_voxels, x, y, z, surface=True):
        """Return the closest surface points' y, z (B, M) each, and squared distances (B, M).

        Queries in the tool frame as coordinate planes x, y, z (B, M), with
        `plane_voxels(x)`: the planar ICP's lookup, in about half the operations of
        `closest_columns`, on contiguous planes only.
        """
        voxel = x_voxels
        for axis, values in ((1, y), (2, z)):  # (Python scalars: no broadcast tensors)
            cells = (values * self._scale).add_(self._grid[0][axis]).round_().clamp_(
                0, self.shape[axis] - 1)
            voxel = cells.mul_(self._grid[1][axis]).add_(voxel)
        rows = self._rows(self._planes if surface else self._nearest,
                          voxel.int().view(-1)).view(4, *x.shape)
        if not surface:  # the nearest model point
            dx, dy, dz = x - rows[0], y - rows[1], z - rows[2]
            return rows[1], rows[2], (dx * dx).addcmul_(dy, dy).addcmul_(dz, dz)
        # the query is `along` off its tangent plane, along the plane's normal
        along = (rows[0] * x).addcmul_(rows[1], y).addcmul_(rows[2], z).sub_(rows[3])
        return (torch.addcmul(y, along, rows[1], value=-1),
                torch.addcmul(z, along, rows[2], value=-1), along * along)
