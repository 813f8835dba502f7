"""bubble_perception core: depth processing, imprint, closest-point field, ICP, contact."""

import math
from pathlib import Path

from bubble_msgs_py.camera_info import PICOFLEXX_NOMINAL
from bubble_perception.closest_point_field import (ClosestPointField, exact_closest,
                                                   SHARED_FIELDS)
from bubble_perception.contact import in_contact, project_to_surface, surface_distance
from bubble_perception.depth_processing import (camera_rays, Crop, deformation_map,
                                                membrane_points, reference_from_frames,
                                                tactile_signature, upsample)
from bubble_perception.icp import icp, IcpParams, masked_median
from bubble_perception.imprint import (extract_imprint, first_members, imprint_threshold,
                                       ImprintParams, near_core)
from bubble_perception.se3_torch import rotation_x
from bubble_sim.tools import TOOLS
import numpy as np
import pytest
import torch

RNG = np.random.default_rng(5)
BAG = Path(__file__).resolve().parents[1] / 'bags' / 'pivoting_marker_20'


def test_crop_pool_and_upsample_have_the_papers_sizes():
    depth = RNG.random((3, 171, 224)).astype(np.float32)
    cropped = Crop().apply(depth)
    assert cropped.shape == (3, 140, 175)
    np.testing.assert_array_equal(cropped[0], depth[0, 15:155, 24:199])
    tactile = tactile_signature(torch.as_tensor(cropped))
    assert tactile.shape == (3, 20, 25)
    assert tactile[1, 2, 3] == pytest.approx(cropped[1, 14:21, 21:28].mean(), rel=1e-5)
    up = upsample(torch.full((2, 2, 20, 25), 0.004))
    assert up.shape == (2, 2, 140, 175) and torch.allclose(up, torch.tensor(0.004))


def test_reference_ignores_invalid_samples_and_deformation_points_toward_the_camera():
    frames = np.full((4, 3, 3), 0.1, np.float32)
    frames[0, 0, 0] = 0.0        # dropped once: still valid
    frames[:3, 1, 1] = np.nan    # invalid in 3 of 4 frames: invalid
    reference, valid = reference_from_frames(frames)
    assert reference[0, 0] == pytest.approx(0.1) and valid[0, 0] and not valid[1, 1]
    depth = np.full((3, 3), 0.096, np.float32)
    depth[2, 2] = 0.0
    deformation, repaired = deformation_map(depth, reference, valid)
    assert deformation[0, 0] == pytest.approx(0.004)  # pushed 4 mm toward the camera
    assert deformation[2, 2] == 0 and repaired[2, 2] and deformation[1, 1] == 0


def test_membrane_points_lie_along_the_camera_rays():
    crop = Crop()
    rays = camera_rays(PICOFLEXX_NOMINAL, crop)
    reference = torch.full((140, 175), 0.1)
    deformation = torch.zeros(140, 175)
    deformation[70, 87] = 0.01
    transform = torch.eye(4)
    transform[:3, 3] = torch.tensor([0.0, 0.0, -0.1])
    points = membrane_points(deformation, reference, rays, transform)
    assert points[70, 87, 2].item() == pytest.approx(0.09 - 0.1, abs=1e-6)
    u, v = 87 + crop.left, 70 + crop.top
    expected_x = (u - PICOFLEXX_NOMINAL.cx) / PICOFLEXX_NOMINAL.fx * 0.09
    expected_y = (v - PICOFLEXX_NOMINAL.cy) / PICOFLEXX_NOMINAL.fy * 0.09
    assert points[70, 87, 0].item() == pytest.approx(expected_x, abs=1e-6)
    assert points[70, 87, 1].item() == pytest.approx(expected_y, abs=1e-6)


def test_imprint_keeps_the_deep_patch_and_drops_stray_pixels():
    h, w = 40, 50
    deformation = torch.zeros(2, h * w)
    grid = torch.stack(torch.meshgrid(torch.arange(h), torch.arange(w), indexing='ij'), -1)
    points = torch.cat([grid.reshape(-1, 2).float() * 0.001,
                        torch.zeros(h * w, 1)], 1).expand(2, -1, -1).contiguous()
    patch = ((grid[..., 0] - 20) ** 2 + (grid[..., 1] - 25) ** 2 <= 25).reshape(-1)
    deformation[:, patch] = 0.006
    stray = 0  # pixel (0, 0): a lone pixel 32 mm from the patch
    deformation[0, stray] = 0.0065
    deformation[1, 10 * w + 10] = 0.002  # under 3 mm: never imprint
    imprint = extract_imprint(deformation, points, ImprintParams(max_points=200),
                              torch.Generator().manual_seed(0))
    assert imprint.points.shape == (2, 200, 3)
    assert imprint.counts.tolist() == [int(patch.sum())] * 2
    kept = imprint.points[0][imprint.mask[0]]
    assert not any(torch.all(p == points[0, stray]) for p in kept)


def test_near_core_is_the_cluster_rule_by_brute_force():
    # a cluster over points strewn through a box of a few radii, padding: against the
    # rule in plain distances and loops
    generator = torch.Generator().manual_seed(3)
    params = ImprintParams(density_samples=48)
    for count, spread in ((1, 0.002), (20, 0.005), (64, 0.01)):
        chosen = torch.rand(count, 96, 3, generator=generator) * 0.05
        chosen[:, ::2] = 0.025 + torch.randn(count, 48, 3, generator=generator) * spread
        valid = torch.rand(count, 96, generator=generator) < 0.9
        kept = near_core(chosen, valid, params)
        for b in range(count):
            near = torch.cdist(chosen[b], chosen[b, :48]) <= params.cluster_radius
            near &= valid[b, None, :48]
            density = torch.where(valid[b], near.sum(1), 0)
            core = (density[:48] >= params.core_fraction * density.max()) & valid[b, :48]
            expected = valid[b] & (near & core).any(1)
            assert torch.equal(kept[b], expected)


@pytest.mark.parametrize('pixels', [500, 40_000])  # the running count in int16, int32
def test_first_members_are_what_fixed_random_priorities_pick(pixels):
    # the predicted imprints' subsample: pixels in a fixed random order, the first ones
    generator = torch.Generator().manual_seed(0)
    mask = torch.rand(6, pixels, generator=generator) < 0.15
    mask[0] = False  # no member
    mask[1, :] = True  # more members than wanted
    mask[2, :-30] = False  # members only at the end
    keys = torch.rand(pixels, generator=generator)
    order = torch.argsort(keys, descending=True)
    index, valid = first_members(mask[:, order], 40)
    by_priority = torch.topk(torch.where(mask, keys, torch.full_like(keys, -1.0)), 40, dim=1)
    for row in range(6):
        count = min(40, int(mask[row].sum()))
        assert valid[row].tolist() == [True] * count + [False] * (40 - count)
        assert order[index[row, :count]].tolist() == by_priority.indices[row, :count].tolist()


def test_imprint_threshold_is_the_clamped_quantile_with_or_without_the_selection():
    params = ImprintParams()
    deformation = torch.rand(5, 400, generator=torch.Generator().manual_seed(1)) * 0.004
    deformation[0] *= 0.1  # every value under the floor
    deformation[1] += 0.003  # every value over it: the quantile decides
    rank = int(round((1 - params.top_fraction) * 399)) + 1
    expected = torch.kthvalue(deformation, rank, dim=1, keepdim=True).values.clamp(
        min=params.min_deformation)
    threshold = imprint_threshold(deformation, params)
    assert torch.equal(threshold, expected)
    assert threshold[0] == params.min_deformation and threshold[1] > params.min_deformation


def test_masked_median_is_the_lower_median_of_the_valid_values():
    generator = torch.Generator().manual_seed(2)
    values = torch.rand(7, 64, generator=generator)
    valid = torch.rand(7, 64, generator=generator) < 0.6
    valid[0] = False  # none valid: NaN
    valid[1] = True
    valid[2] = False
    valid[2, 5] = True  # one valid
    median = masked_median(values, valid)
    expected = torch.nanmedian(torch.where(valid, values, torch.nan), dim=1).values
    assert torch.isnan(median[0]) and torch.equal(median[1:], expected[1:])
    assert median[2] == values[2, 5]


def posed(model, angle, shift):
    transform = torch.eye(4)
    transform[:3, :3] = rotation_x(torch.tensor([angle + math.pi]))[0]
    transform[1:3, 3] = torch.tensor(shift)
    return transform, model @ transform[:3, :3].T + transform[:3, 3]


@pytest.mark.parametrize('tool_id', sorted(TOOLS))
# fast mode builds each tool's closest-point field first: seconds per tool
@pytest.mark.parametrize('mode', ['exact', pytest.param('fast', marks=pytest.mark.slow)])
def test_icp_recovers_random_rigid_transforms_of_every_tool(tool_id, mode, tmp_path):
    model = torch.as_tensor(TOOLS[tool_id].model_points(1024, seed=2))
    field = ClosestPointField(model, cache_dir=tmp_path) if mode == 'fast' else None
    rng = np.random.default_rng(sorted(TOOLS).index(tool_id))
    batch, truths, starts = [], [], []
    for i in range(4):
        angle, shift = rng.uniform(-1.0, 1.0), rng.uniform(-0.005, 0.005, 2)
        transform, cloud = posed(model, angle, shift.tolist())
        keep = torch.as_tensor(rng.choice(len(cloud), 400, replace=False))
        batch.append(cloud[keep])
        truths.append(transform)
        # start 8 degrees and 3 mm away
        start, _ = posed(model, angle + math.radians(8), (shift + 0.003).tolist())
        starts.append(start)
    points = torch.stack(batch)
    result = icp(points, torch.ones(points.shape[:2], dtype=torch.bool), model,
                 IcpParams(iterations=40), field, initial=torch.stack(starts))
    for estimate, truth in zip(result.transform, truths):
        angle = math.degrees(math.atan2(estimate[2, 1], estimate[1, 1]) -
                             math.atan2(truth[2, 1], truth[1, 1]))
        assert abs((angle + 180) % 360 - 180) < 1.0, tool_id
        assert torch.linalg.norm(estimate[:3, 3] - truth[:3, 3]) < 0.001, tool_id


@pytest.fixture(scope='module')
def replayed(field_cache):
    """Return the sample bag's steps through perception, batched as `replay` batches."""
    from bubble_perception.bag_replay import replay
    return list(replay(BAG, cache_dir=field_cache))


def test_fast_agrees_with_exact_on_simulated_imprints(replayed, field_cache):
    from bubble_perception.icp import initial_pose
    steps = replayed
    points = torch.cat([s.signature.imprint.points for s in steps])
    mask = torch.cat([s.signature.imprint.mask for s in steps])
    truth = torch.as_tensor(np.stack([s.truth for s in steps]), dtype=torch.float32)
    model = torch.as_tensor(TOOLS['marker_20'].model_points(2048))
    params = IcpParams()
    start = initial_pose(points, mask, params, torch.Generator().manual_seed(0), truth[:, :3, 2])
    field = ClosestPointField(model, cache_dir=field_cache)
    fast = icp(points, mask, model, params, field, initial=start.clone()).transform
    exact = icp(points, mask, model, params, None, initial=start.clone()).transform
    angle = torch.rad2deg(torch.atan2(fast[:, 2, 1], fast[:, 1, 1]) -
                          torch.atan2(exact[:, 2, 1], exact[:, 1, 1]))
    angle = ((angle + 180) % 360 - 180).abs()
    position = torch.linalg.norm(fast[:, :3, 3] - exact[:, :3, 3], dim=1)
    assert len(steps) > 20
    assert angle.median() < 1.0 and position.median() < 0.001
    assert (angle < 1.0).float().mean() > 0.8 and (position < 0.001).float().mean() > 0.8


def test_full_se3_icp_recovers_a_3d_transform():
    from bubble_msgs_py.se3 import axis_angle_to_matrix
    model = torch.as_tensor(TOOLS['spoon'].model_points(1024, seed=3))
    truth = torch.eye(4)
    truth[:3, :3] = torch.as_tensor(axis_angle_to_matrix([0.05, -0.04, 0.3]),
                                    dtype=torch.float32) @ rotation_x(torch.tensor([math.pi]))[0]
    truth[:3, 3] = torch.tensor([0.001, 0.002, -0.003])
    cloud = model @ truth[:3, :3].T + truth[:3, 3]
    start = truth.clone()
    start[:3, :3] = torch.as_tensor(axis_angle_to_matrix([0.04, 0.03, -0.05]),
                                    dtype=torch.float32) @ truth[:3, :3]
    start[:3, 3] += torch.tensor([0.002, -0.001, 0.002])
    result = icp(cloud[None], torch.ones(1, len(cloud), dtype=torch.bool), model,
                 IcpParams(iterations=40, planar=False), initial=start[None])
    np.testing.assert_allclose(result.transform[0], truth, atol=1e-4)
    assert result.rmse[0] < 1e-4


def test_closest_point_field_matches_exact_and_is_cached(tmp_path):
    model = torch.as_tensor(TOOLS['marker_20'].model_points(512))
    field = ClosestPointField(model, voxel=0.001, cache_dir=tmp_path)
    assert field.cache_path.exists()
    query = model[None, ::7] + torch.randn(1, len(model[::7]), 3) * 0.002
    fast, exact = field.closest(query), exact_closest(query, model)
    fast_d, exact_d = (query - fast).norm(dim=-1), (query - exact).norm(dim=-1)
    assert torch.all(fast_d - exact_d < 0.0015)  # within a voxel's diagonal
    again = ClosestPointField(model, voxel=0.001, cache_dir=tmp_path)
    assert torch.equal(again.index, field.index)
    other = ClosestPointField(model * 1.01, voxel=0.001, cache_dir=tmp_path)
    assert other.cache_path != field.cache_path
    field.cache_path.write_bytes(b'damaged')
    rebuilt = ClosestPointField(model, voxel=0.001, cache_dir=tmp_path)
    assert torch.equal(rebuilt.index, field.index)


def test_a_tools_field_is_shared_per_process_for_the_latest_tools(tmp_path):
    model = RNG.uniform(0.0, 0.01, (64, 3)).astype(np.float32)
    first = ClosestPointField.shared(model, tmp_path)
    assert ClosestPointField.shared(model.copy(), tmp_path) is first
    for k in range(SHARED_FIELDS):  # as many other tools: the first one drops out
        assert ClosestPointField.shared(model + 0.001 * (k + 1), tmp_path) is not first
    again = ClosestPointField.shared(model, tmp_path)
    assert again is not first and torch.equal(again.index, first.index)


def test_contact_projection_touches_without_penetrating():
    model = torch.as_tensor(TOOLS['marker_20'].model_points(1024))
    transform, _ = posed(model, math.radians(30), [0.0, 0.0])
    transforms = transform.expand(3, 4, 4).clone()
    normal = torch.tensor([[0.0, 0.0, 1.0]]).expand(3, 3)
    plane = torch.tensor([[0.0, 0.0, -0.2], [0.0, 0.0, -0.05], [0.0, 0.0, -0.2]])
    contact = torch.tensor([True, False, False])  # touching; penetrating; free
    projected = project_to_surface(transforms, model, plane, normal, contact)
    distance = surface_distance(projected, model, plane, normal)
    assert distance[0].abs() < 1e-6 and distance[1].abs() < 1e-6
    assert torch.equal(projected[2], transforms[2])
    moved = projected[0, :3, 3] - transforms[0, :3, 3]
    axis = transforms[0, :3, 2]
    assert torch.linalg.norm(torch.linalg.cross(moved, axis)) < 1e-6  # along the tool axis
    wrench = torch.tensor([[0.0, 1.0, 1.4, 0, 0, 0], [0.0, 0.0, -1.6, 0, 0, 0]])
    assert in_contact(wrench, normal[:2]).tolist() == [False, True]


def test_contact_projection_with_a_pivot_turns_a_wrong_angle_toward_the_contact():
    # the tool truly touches the table at 30 degrees; the estimate is 4 degrees off,
    # turned about the imprint's centre (the grasp origin), so its tip is in the air
    model = torch.as_tensor(TOOLS['marker_20'].model_points(1024))
    truth, _ = posed(model, math.radians(30), [0.0, 0.0])
    normal = torch.tensor([[0.0, 0.0, 1.0]])
    plane = torch.tensor([[0.0, 0.0, float(surface_distance(
        truth[None], model, torch.zeros(1, 3), normal)[0])]])
    estimate, _ = posed(model, math.radians(34), [0.0, 0.0])
    pivot = torch.zeros(1, 3)
    projected = project_to_surface(estimate[None], model, plane, normal,
                                   torch.tensor([True]), pivot)
    assert surface_distance(projected, model, plane, normal).abs()[0] < 1e-6
    angle = lambda t: math.degrees(math.atan2(t[2, 1], t[1, 1]))  # noqa: E731
    # the move is split between the turn and the slide: about half the error goes
    assert abs(angle(projected[0]) - angle(truth)) < 2.4  # was 4
    slid = project_to_surface(estimate[None], model, plane, normal, torch.tensor([True]))
    assert abs(angle(slid[0]) - angle(estimate)) < 1e-4  # no pivot: a slide only


def test_a_batch_of_depth_pairs_takes_each_pairs_prior_from_the_estimate_before_it(
        replayed, field_cache):
    # one imprint of the sample bag turned about the grasp axis by 0, 40, ... 200 degrees,
    # as a tool pivoting fast within one batch: with the batch's prior alone, the turns
    # past 90 degrees would pick the imprint's axis the other way round (180 degrees off)
    from types import SimpleNamespace
    from bubble_perception.bag_replay import _estimate
    from bubble_perception.pose_estimation import AxisPrior, PoseEstimator
    step = replayed[-1]
    imprint = step.signature.imprint
    centre = imprint.points[0][imprint.mask[0]].mean(0)
    above = np.eye(4)
    above[2, 3] = 1.0  # the grasp 1 m above the table: no contact to project onto
    turns = [math.radians(40.0 * k) for k in range(6)]
    steps = [SimpleNamespace(
        signature=SimpleNamespace(imprint=SimpleNamespace(
            points=(imprint.points - centre) @ rotation_x(torch.tensor([turn]))[0].T + centre,
            mask=imprint.mask)),
        wrench=np.zeros(6), grasp_pose=above) for turn in turns]
    model = TOOLS['marker_20'].model_points(2048)
    estimator = PoseEstimator(model, cache_dir=field_cache)
    _estimate(estimator, steps, AxisPrior(step.estimate.transform[0, :3, 2]))
    angles = [math.atan2(s.estimate.transform[0, 2, 1], s.estimate.transform[0, 1, 1])
              for s in steps]
    for turn, angle in zip(turns, angles):
        error = math.degrees(angle - angles[0] - turn)
        assert abs((error + 180) % 360 - 180) < 10.0


def test_an_imprint_with_no_main_axis_starts_at_the_prior_and_one_with_an_axis_along_it():
    from bubble_perception.icp import initial_pose
    # in the grasp plane (y, z): a 30 x 4 mm strip along y, and a 10 x 10 mm square
    y, z = torch.meshgrid(torch.linspace(-1, 1, 16), torch.linspace(-1, 1, 16), indexing='ij')
    unit = torch.stack([torch.zeros(256), y.flatten(), z.flatten()], 1)
    strip, square = unit * torch.tensor([0.0, 0.015, 0.002]), unit * 0.005
    points = torch.stack([strip, square]) + torch.tensor([0.0, 0.001, -0.02])
    mask = torch.ones(2, 256, dtype=torch.bool)
    prior = torch.tensor([0.0, math.sin(math.radians(60.0)), -math.cos(math.radians(60.0))])
    start = initial_pose(points, mask, IcpParams(init_max_angle=0.0), None, prior)
    torch.testing.assert_close(start[0, :3, 2], torch.tensor([0.0, 1.0, 0.0]))  # the strip's
    torch.testing.assert_close(start[1, :3, 2], prior)
    torch.testing.assert_close(start[:, 1:3, 3], points.mean(1)[:, 1:])


def test_imprints_with_no_main_axis_take_each_ones_prior_in_a_batch(replayed, field_cache):
    # the sample bag's last imprint squeezed along its main axis until it has none, turned
    # by 0, 10, ... 50 degrees: each fit starts at the estimate before it, so the batch
    # must come out as the pairs one at a time
    from types import SimpleNamespace
    from bubble_perception.bag_replay import _estimate
    from bubble_perception.icp import principal_axes
    from bubble_perception.pose_estimation import AxisPrior, PoseEstimator
    step = replayed[-1]
    imprint = step.signature.imprint
    variances, axes, centre = principal_axes(imprint.points, imprint.mask)
    along = torch.cat([torch.zeros(1), axes[0, :, 1]])
    offset = imprint.points[0] - centre[0]
    keep = float((variances[0, 0] / variances[0, 1]).sqrt())  # both variances alike
    squeezed = centre[0] + offset - (1 - keep) * (offset @ along)[:, None] * along
    above = np.eye(4)
    above[2, 3] = 1.0  # the grasp 1 m above the table: no contact to project onto
    turns = [math.radians(10.0 * k) for k in range(6)]

    def steps():
        return [SimpleNamespace(
            signature=SimpleNamespace(imprint=SimpleNamespace(
                points=((squeezed - centre[0]) @ rotation_x(torch.tensor([turn]))[0].T
                        + centre[0])[None], mask=imprint.mask)),
            wrench=np.zeros(6), grasp_pose=above) for turn in turns]

    estimator = PoseEstimator(TOOLS['marker_20'].model_points(2048), cache_dir=field_cache)
    start = step.estimate.transform[0, :3, 2]
    batched = steps()
    _estimate(estimator, batched, AxisPrior(start))
    estimator.generator.manual_seed(0)  # the random starts drawn again
    prior = AxisPrior(start)
    for one, many in zip(steps(), batched):
        _estimate(estimator, [one], prior)
        torch.testing.assert_close(one.estimate.transform, many.estimate.transform,
                                   atol=1e-5, rtol=0)


def test_the_bag_replays_estimates_do_not_depend_on_its_batch_size(replayed, field_cache):
    from bubble_perception.bag_replay import replay
    single = list(replay(BAG, cache_dir=field_cache, batch=1))
    batched = replayed
    assert len(single) == len(batched) > 30
    for one, many in zip(single, batched):
        torch.testing.assert_close(one.estimate.transform, many.estimate.transform,
                                   atol=1e-5, rtol=0)
        assert torch.equal(one.estimate.valid, many.estimate.valid)
