"""Batched point-to-point ICP of a tool model onto B imprints (appendix A.3).

Per the paper: 20 iterations; translation initialised at the imprint mean; orientation
random within 20 degrees of the imprint's main axis (seeded). Each iteration moves every
imprint point into the tool frame, finds its closest model point (`exact`: brute force,
the reference; `fast`: the cached closest-point field), rejects outlying pairs and solves
the weighted Procrustes problem, all B at once, without leaving the device.

Choices where the paper is silent, each a parameter:
- `planar` (default True): the pose is kept in the grasp plane (rotation about the grasp
  axis x, translation in y-z), the only motion the grasp allows; False solves full SE(3).
- the main axis is taken in the grasp plane, and its sign from a prior direction of the
  tool axis (the previous estimate; straight down by default), since a middle imprint
  cannot tell the tool's two ends apart.
- an imprint with no main axis, the larger of its two variances in the grasp plane
  under `min_axis_ratio` times the smaller (the flat faces of a box pressed square into
  the membranes), says nothing of the tool's axis; its fit starts at the prior axis
  instead (0: every fit starts at the main axis, the paper's).
- outliers: pairs farther than `max_correspondence`, or than `outlier_factor` times the
  median pair distance, are dropped.
- in planar mode, an angle step that keeps the previous step's direction is lengthened
  (`extrapolation`, after Besl and McKay's accelerated ICP): the plain iteration creeps
  along the imprint's weak rotation and stops short of the fit in 20 iterations.
- correspondences: the nearest model point for the first iterations, which pulls the
  fit in from afar; for the last `surface_iterations`, the closest point on the model's
  surface, taken as the tangent plane of the nearest model point (closest_point_field),
  which removes the model's sampling (the spacing of its points) from the fit. `exact`
  finds the nearest by brute force, `fast` in the cached field.
"""

from dataclasses import dataclass
import math

from bubble_perception.closest_point_field import exact_closest_columns, model_normals
from bubble_perception.se3_torch import axis_angle_to_rotation, rotation_x
import numpy as np
import torch


# A radian of the fit's angle weighs as much as this shift (m), about an imprint's half-length.
ANGLE_LENGTH = 0.03
DOWN = (0.0, 0.0, -1.0)  # the default prior tool axis, grasp frame: straight down


@dataclass(frozen=True)
class IcpParams:
    """ICP settings (m, rad).

    `surface_iterations`: the last iterations pair points with the model's surface rather
    than its points. `extrapolation`: an angle step that keeps the last step's direction
    is extended by this many times its own length (planar mode; 0: plain ICP); see
    `_PlanarFit._extrapolate`.
    `max_points`: fit only the first this many points of each imprint (0: all). Imprints
    come randomly ordered with their real points first, so this is a random subsample: a
    speed/accuracy trade for the controller's large batches.
    `min_axis_ratio`: an imprint whose larger variance in the grasp plane is less than this
    many times its smaller has no main axis, and its fit starts at the prior axis
    (`start_axis`; 0: none does, the paper's A.3).
    """

    iterations: int = 20
    init_max_angle: float = math.radians(20.0)
    max_correspondence: float = 0.01
    outlier_factor: float = 3.0
    min_outlier_distance: float = 0.001
    median_sample: int = 64
    max_points: int = 0
    planar: bool = True
    surface_iterations: int = 5
    extrapolation: float = 3.0
    extrapolation_max_angle: float = math.radians(10.0)
    min_axis_ratio: float = 3.0


@dataclass
class IcpResult:
    """Estimated T_grasp_tool (B, 4, 4), RMS pair distance (B,) m, inlier fraction (B,)."""

    transform: torch.Tensor
    rmse: torch.Tensor
    inlier_fraction: torch.Tensor


def principal_axes(points, mask):
    """Return imprints' (B, M, 3) variances (B, 2), axes (B, 2, 2) and means (B, 3).

    The variances (m^2) of the valid points (mask (B, M)) in the grasp plane, ascending,
    and their directions (y, z) as columns in the same order.
    """
    weights = mask.float()
    count = weights.sum(1).clamp(min=1)
    mean = (points * weights[..., None]).sum(1) / count[:, None]
    centred = (points - mean[:, None]) * weights[..., None]
    yz = centred[..., 1:]
    covariance = yz.transpose(1, 2) @ yz / count[:, None, None]
    variances, vectors = torch.linalg.eigh(covariance)
    return variances, vectors, mean


def _expanded(prior_axis, batch, like):
    """Return prior tool axes (B, 3) or (3,) as (B, 3) of `like`'s dtype and device."""
    return torch.as_tensor(prior_axis, dtype=like.dtype, device=like.device).expand(batch, 3)


def signed_axis(axis, prior_axis):
    """Return main axes (B, 2) turned to point along the prior tool axes (B, 3) or (3,)."""
    prior = _expanded(prior_axis, len(axis), axis)[:, 1:]
    return torch.where(((axis * prior).sum(-1) < 0)[:, None], -axis, axis)


def start_axis(points, mask, prior_axis, min_axis_ratio):
    """Return the directions (B, 2) (y, z) the fit of imprints starts the tool axis along.

    The main axis signed by the prior tool axis (B, 3) or (3,) where the imprint (B, M, 3)
    with mask (B, M) has one, its larger variance at least `min_axis_ratio` times its
    smaller; the prior axis where it has none. Also returns the imprints' means (B, 3).
    """
    variances, vectors, mean = principal_axes(points, mask)
    return start_of_axes(variances, vectors, prior_axis, min_axis_ratio), mean


def start_of_axes(variances, vectors, prior_axis, min_axis_ratio):
    """Return `start_axis`'s directions (B, 2) from imprints' `principal_axes`.

    variances (B, 2) and directions (B, 2, 2) as `principal_axes` returns them.
    """
    prior = _expanded(prior_axis, len(variances), variances)[:, 1:]
    clear = variances[:, 1] >= min_axis_ratio * variances[:, 0]
    return torch.where(clear[:, None], signed_axis(vectors[..., -1], prior_axis), prior)


def start_turns(batch, params, generator, device):
    """Return `batch` random start turns (B,) rad about the start axes, as `initial_pose` draws.

    Uniform within `init_max_angle`, drawn and built on `device` (`generator` must be of
    that device); drawing them for B imprints at once advances `generator` as drawing them
    one at a time does.
    """
    noise = torch.rand(batch, generator=generator, device=device) * 2 - 1
    return noise * params.init_max_angle


def initial_pose(points, mask, params, generator, prior_axis=None):
    """Return initial T_grasp_tool (B, 4, 4) from imprints (B, M, 3) with mask (B, M).

    `prior_axis` (B, 3) or (3,): the expected direction of the tool's z axis in the grasp
    frame, which fixes the sign of the imprint's main axis, and is the start where the
    imprint has none (`start_axis`); default straight down.
    """
    axis, mean = start_axis(points, mask, DOWN if prior_axis is None else prior_axis,
                            params.min_axis_ratio)
    angle = torch.atan2(axis[:, 0], -axis[:, 1])
    batch, device = len(points), points.device
    noise = start_turns(batch, params, generator, device)
    transform = torch.eye(4, device=device).repeat(batch, 1, 1)
    if params.planar:
        transform[:, :3, :3] = rotation_x(angle + noise + math.pi)
        transform[:, 1:3, 3] = mean[:, 1:]
    else:
        direction = torch.randn(batch, 3, generator=generator, device=device)
        direction = direction / direction.norm(dim=1, keepdim=True)
        perturb = axis_angle_to_rotation(direction * noise.abs()[:, None])
        transform[:, :3, :3] = perturb @ rotation_x(angle + math.pi)
        transform[:, :3, 3] = mean
    return transform


def _squared_distance(a, b):
    """Return |a - b|^2 (B, M) of points in columns (B, 3, M)."""
    difference = a - b
    return (difference * difference).sum(1)


def procrustes_columns(source, target, weights):
    """Return T (B, 4, 4) minimising sum w |T source - target|^2 (SE(3)).

    Pairs in columns (B, 3, M), weights (B, M). The planar solve is `_PlanarFit.update`.
    """
    total = weights.sum(1).clamp(min=1e-9)
    weighted = source * weights[:, None]
    src_mean = weighted.sum(2) / total[:, None]
    dst_mean = (target @ weights[..., None])[..., 0] / total[:, None]
    # sum w (s - s_mean)(d - d_mean)^T, from the uncentred sums: one batched matmul
    h = weighted @ target.transpose(1, 2) - total[:, None, None] * (
        src_mean[:, :, None] * dst_mean[:, None, :])
    u, _, vh = torch.linalg.svd(h)
    v = vh.transpose(1, 2)
    d = torch.sign(torch.linalg.det(v @ u.transpose(1, 2)))
    fix = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
    rotation = v @ fix @ u.transpose(1, 2)
    transform = torch.eye(4, dtype=source.dtype, device=source.device).repeat(len(source), 1, 1)
    transform[:, :3, :3] = rotation
    transform[:, :3, 3] = dst_mean - (rotation @ src_mean[..., None])[..., 0]
    return transform


def masked_median(values, valid):
    """Return the lower median (B,) of each row's valid values (B, S); NaN where none is.

    As torch.nanmedian of the values with the invalid ones NaN; on the CPU through
    numpy's row sort, which at the ICP's sizes is cheaper than torch's selection.
    """
    if values.device.type != 'cpu':
        return _masked_median_torch(values, valid)
    return _masked_median_numpy(values, valid)


def _masked_median_torch(values, valid):
    """`masked_median` off the CPU: all on the device, nothing read back to the host."""
    return torch.nanmedian(torch.where(valid, values, torch.nan), dim=1).values


def _masked_median_numpy(values, valid):
    """`masked_median` of CPU tensors, through numpy (shares their memory)."""
    valid = valid.numpy()
    ordered = np.sort(np.where(valid, values.numpy(), np.inf), axis=1)
    count = np.count_nonzero(valid, axis=1)
    median = np.take_along_axis(ordered, (np.maximum(count, 1)[:, None] - 1) // 2, 1)[:, 0]
    median[count == 0] = np.nan
    return torch.from_numpy(median)


def _median_limit(squared, mask, params):
    """Return each imprint's squared outlier limit (B,) from its pair distances (B, M)."""
    # the median pair distance of each imprint, from its first `median_sample` points:
    # imprints come randomly ordered, and a full masked median costs more than the lookup
    sample = min(params.median_sample, squared.shape[1])
    median = masked_median(squared[:, :sample], mask[:, :sample]).sqrt()
    limit = torch.clamp(params.outlier_factor * median.nan_to_num(params.max_correspondence),
                        min=params.min_outlier_distance, max=params.max_correspondence)
    return limit * limit


def icp(points, mask, model, params=IcpParams(), field=None, initial=None, generator=None,
        prior_axis=None, normals=None):
    """Fit the tool model to B imprints; return an `IcpResult`.

    Args:
        points: (B, M, 3) imprint points, grasp frame (m); mask (B, M) marks real ones.
        model: (P, 3) tool model points, tool frame (m).
        field: a `ClosestPointField` of the model for `fast` mode; None is `exact` mode.
        initial: (B, 4, 4) initial T_grasp_tool; None for the paper's initialisation. In
            `planar` mode it is taken in the grasp plane (its angle about x, its y-z shift).
        generator: torch.Generator for the random initial orientation.
        prior_axis: see `initial_pose`.
        normals: (P, 3) `model_normals` of the model for `exact` mode (None: computed).
    """
    if params.max_points:
        points, mask = points[:, :params.max_points], mask[:, :params.max_points]
    model = torch.as_tensor(model, dtype=points.dtype, device=points.device)
    if field is None and normals is None:
        normals = model_normals(model)
    transform = initial if initial is not None else initial_pose(
        points, mask, params, generator, prior_axis)
    fit = (_PlanarFit if params.planar else _Se3Fit)(transform, points, params, field, model,
                                                     normals)
    real = mask.float()
    weights = real
    for iteration in range(params.iterations + 1):
        surface = iteration >= params.iterations - params.surface_iterations
        *partner, squared = fit.pairs(surface)
        if iteration == params.iterations:
            break  # the last lookup only scores the fit
        # (a broadcast difference then an in-place test: cheaper than a broadcast <=)
        weights = (squared - _median_limit(squared, mask, params)[:, None]).le_(0).mul_(real)
        fit.update(*partner, weights)
    inliers = weights.sum(1).clamp(min=1)
    rmse = torch.sqrt((squared * weights).sum(1) / inliers)
    return IcpResult(fit.transform(), rmse, weights.sum(1) / mask.sum(1).clamp(min=1))


class _Se3Fit:
    """The estimate as a full T_grasp_tool (B, 4, 4); pairs in columns (B, 3, M)."""

    def __init__(self, transform, points, params, field, model, normals):
        self._transform = transform
        self._columns = points.transpose(1, 2).contiguous()  # see closest_columns
        self._field, self._model, self._normals = field, model, normals

    def pairs(self, surface):
        """Return the imprint's partners (B, 3, M) in the tool frame, squared distances (B, M)."""
        rotation_t = self._transform[:, :3, :3].transpose(1, 2)
        # T^-1 as (B, 3, 4): moves the imprint into the tool frame in one batched product
        motion = torch.cat([rotation_t, -(rotation_t @ self._transform[:, :3, 3:])], 2)
        in_tool = torch.baddbmm(motion[:, :, 3:], motion[:, :, :3], self._columns)
        if self._field is None:
            partner = exact_closest_columns(in_tool, self._model, self._normals, surface)
        else:
            partner = self._field.closest_columns(
                in_tool, self._field.voxels_of(motion, self._columns), surface)
        return partner, _squared_distance(in_tool, partner)

    def update(self, partner, weights):
        """Solve for the new estimate from the tool-frame partners (B, 3, M) of `pairs`."""
        self._transform = procrustes_columns(partner, self._columns, weights)

    def transform(self):
        return self._transform


def _complex_sums():
    """Return the (9, 6) map of `_PlanarFit.update`'s sums to its complex ones.

    The sums S (B, 3, 3), flattened, of [w p_y, w p_z, w] against [g_y, g_z, 1], to
    [sum w conj(p) g, sum w conj(p), sum w g] as (real, imaginary) pairs.
    """
    entries = {(0, 0): 1, (4, 0): 1, (1, 1): 1, (3, 1): -1, (2, 2): 1, (5, 3): -1,
               (6, 4): 1, (7, 5): 1}
    matrix = torch.zeros(9, 6)
    for (row, column), value in entries.items():
        matrix[row, column] = value
    return matrix


COMPLEX_SUMS = _complex_sums()  # built once, and once per device (`_complex_sums_on`)
_COMPLEX_SUMS_ON = {}


def _complex_sums_on(device):
    """Return `COMPLEX_SUMS` on `device`, copied there once per process.

    A copy from the host per fit would, on CUDA, wait for the work queued before the ICP.
    """
    sums = _COMPLEX_SUMS_ON.get(device)
    if sums is None:
        sums = _COMPLEX_SUMS_ON[device] = COMPLEX_SUMS.to(device)
    return sums


class _PlanarFit:
    """The estimate in the grasp plane, per imprint: angle about x (B,), y-z shift (B,).

    The shift is a complex number y + i z, and so is a rotation in the plane, e^(i angle):
    the estimate maps a tool point p to e^(i angle) p + shift, and the Procrustes solve
    restricted to the plane is a few complex sums. The per-point work keeps real,
    contiguous coordinate planes (B, M): on the CPU, element-wise work on strided
    (B, 3, M) views or complex (B, M) tensors costs several times as much, and at the
    controller's batch sizes the per-point work is most of the ICP.
    """

    def __init__(self, transform, points, params, field, model, normals):
        self.angle = torch.atan2(transform[:, 2, 1], transform[:, 1, 1])
        self.shift = torch.complex(transform[:, 1, 3], transform[:, 2, 3])
        self._x, self._y, self._z = (points[..., k].contiguous() for k in range(3))
        # the imprint's [g_y, g_z, 1] (B, M, 3), fixed over the iterations
        self._target = torch.stack([self._y, self._z, torch.ones_like(self._y)], 2)
        self._source = self._target.new_empty(len(points), 3, points.shape[1])  # see update
        self._field, self._model, self._normals = field, model, normals
        if field is not None:
            self._x_voxels = field.plane_voxels(self._x)
        self._complex_sums = _complex_sums_on(points.device)
        self._extrapolation = params.extrapolation
        self._min_cos = math.cos(params.extrapolation_max_angle)
        self._step = None

    def pairs(self, surface):
        """Return the partners' y, z (B, M) each, tool frame, and squared distances (B, M)."""
        # the imprint in the tool frame: e^(-i angle) (g - shift)
        unit = torch.polar(torch.ones_like(self.angle), -self.angle)
        offset = -(unit * self.shift)
        c, s = unit.real[:, None], unit.imag[:, None]
        # (on the CPU a broadcast addcmul costs more than a broadcast product and sum)
        y = (c * self._y).sub_(s * self._z).add_(offset.real[:, None])
        z = (c * self._z).add_(s * self._y).add_(offset.imag[:, None])
        if self._field is not None:
            return self._field.closest_in_plane(self._x_voxels, self._x, y, z, surface)
        in_tool = torch.stack([self._x, y, z], 1)
        partner = exact_closest_columns(in_tool, self._model, self._normals, surface)
        return partner[:, 1], partner[:, 2], _squared_distance(in_tool, partner)

    def update(self, partner_y, partner_z, weights):
        """Solve for the new estimate from the tool-frame partners of `pairs`."""
        # sums of [w p_y, w p_z, w] against [g_y, g_z, 1]: one batched product
        source = self._source
        torch.mul(partner_y, weights, out=source[:, 0])
        torch.mul(partner_z, weights, out=source[:, 1])
        source[:, 2] = weights
        sums = torch.bmm(source, self._target).view(-1, 9)
        cross, partners, imprint = torch.view_as_complex(
            (sums @ self._complex_sums).view(-1, 3, 2)).unbind(1)
        total = sums[:, 8].clamp(min=1e-9)
        # the centred cross sum, sum w conj(p - p_mean)(g - g_mean): its argument is the
        # rotation that takes the partners onto the imprint
        angle = torch.angle(cross - partners * imprint / total)
        shift = (imprint - torch.polar(torch.ones_like(angle), angle) * partners.conj()) / total
        if self._extrapolation:
            angle = self._extrapolate(angle, shift)
        self.angle, self.shift = angle, shift

    def _extrapolate(self, angle, shift):
        """Return the new angle (B,), its step lengthened where it goes the way the last went.

        After Besl and McKay's accelerated ICP. Point-to-point ICP creeps along the
        imprint's weakly constrained rotation: each step goes the same way as the one
        before, and 20 of them stop short. Where two successive steps (angle weighed by
        `ANGLE_LENGTH`, and shift) differ in direction by less than
        `extrapolation_max_angle`, the angle's step is extended by `extrapolation` times
        itself. The shift is left to the next Procrustes solve: extrapolating it too
        overshot the slide along the tool, which only the tool's ends constrain.
        """
        # atan2 wraps at +-pi, where a tool hanging straight down sits
        turn = torch.remainder(angle - self.angle + math.pi, 2 * math.pi) - math.pi
        step = (turn * ANGLE_LENGTH, shift - self.shift)
        length = step[0].square() + step[1].abs().square()  # squared
        if self._step is not None:
            (turn_before, shift_before), length_before = self._step
            dot = step[0] * turn_before + (step[1] * shift_before.conj()).real
            cos_limit = self._min_cos * torch.sqrt(length * length_before).clamp(min=1e-12)
            angle = angle + self._extrapolation * (dot > cos_limit) * turn
        self._step = step, length
        return angle

    def transform(self):
        transform = torch.eye(4, dtype=self.angle.dtype, device=self.angle.device).repeat(
            len(self.angle), 1, 1)
        transform[:, :3, :3] = rotation_x(self.angle)
        transform[:, 1, 3], transform[:, 2, 3] = self.shift.real, self.shift.imag
        return transform
