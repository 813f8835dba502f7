"""Benchmark: the perception pipeline and batched ICP, with baselines in the same run.

- the membrane signature of one depth pair (crop, deformation, tactile map, membrane
  points, imprint); aim <= 3 ms;
- one live pose estimate (ICP `fast` + contact projection); aim <= 15 ms;
- ICP of 200 simulated imprints in one batch, `fast` (aim <= 30 ms) against `exact`
  and against Open3D's registration_icp on the same clouds from the same start (when
  Open3D is installed: pip install -r requirements-bench.txt; it needs Debian's
  libusb-1.0-0); aim >= 5x faster than Open3D at equal or lower error. Also at twice
  the imprint's size (512 points), the speed/accuracy trade of ImprintParams.max_points.

`--smoke`: the same measurements on 8 imprints with few rounds (a check that it runs; its
numbers are not the benchmark's).

    .venv/bin/python benchmarks/perception.py [--device cuda] [--smoke]
"""

import argparse
import dataclasses
import math
import tempfile
import time

from bubble_msgs_py.contract import SIDES
from bubble_msgs_py.pose import tool_angle
from bubble_perception.closest_point_field import ClosestPointField
from bubble_perception.icp import icp, IcpParams, initial_pose
from bubble_perception.imprint import ImprintParams
from bubble_perception.pose_estimation import PoseEstimator
from bubble_perception.signature import MembraneSignature
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
from timing import check_device, median_ms
import torch

BATCH = 200
SMOKE_BATCH = 8
CONTROLLER_POINTS = 128  # the controller's subsample (IcpParams.max_points)


def simulated_imprints(count, seed=0):
    """Return (signature, cell, reference frames, [(depth frames, width, truth)]).

    The reference frames {side: [10 empty-membrane depth images (m)]} set the signature's
    reference.
    """
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20'), seed=seed)
    signature = MembraneSignature({s: cell.intrinsics for s in SIDES}, cell.calibration)
    empty = np.zeros((cell.intrinsics.height, cell.intrinsics.width))
    reference = {s: [cell.cameras[s].depth_image(empty, cell.rng) for _ in range(10)]
                 for s in SIDES}
    signature.set_reference(reference)
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(count):
        cell.reset(initial_angle=rng.uniform(-1.0, 1.0))
        cell.command_width(cell.tool.grip_thickness - 2 * rng.uniform(0.004, 0.007))
        cell.run_until_settled()
        frames = cell.render_depth()
        samples.append(({s: frames[s][0] for s in SIDES}, cell.state.width, cell.tool_pose))
    return signature, cell, reference, samples


def angle_errors(transforms, truths):
    errors = [abs((math.degrees(tool_angle(t) - tool_angle(g)) + 180) % 360 - 180)
              for t, g in zip(transforms, truths)]
    return float(np.median(errors))


def open3d_missing():
    """Return why Open3D cannot be imported ('' when it can)."""
    try:
        import open3d  # noqa: F401
    except ImportError as err:  # also a missing shared library, e.g. libusb-1.0-0
        return f'Open3D is not importable ({err})'
    return ''


def open3d_icp(points, masks, model, starts, params):
    """Return (seconds, transforms) of Open3D point-to-point ICP, one cloud at a time."""
    import open3d as o3d
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(model.numpy().astype(float)))
    results = []
    start_time = time.perf_counter()
    for cloud, mask, start in zip(points, masks, starts):
        source = o3d.geometry.PointCloud(
            o3d.utility.Vector3dVector(cloud[mask].numpy().astype(float)))
        # imprint -> model, so the result is T_tool_grasp; invert for T_grasp_tool
        result = o3d.pipelines.registration.registration_icp(
            source, target, params.max_correspondence, np.linalg.inv(start.numpy()),
            o3d.pipelines.registration.TransformationEstimationPointToPoint(),
            o3d.pipelines.registration.ICPConvergenceCriteria(
                relative_fitness=0.0, relative_rmse=0.0, max_iteration=params.iterations))
        results.append(np.linalg.inv(result.transformation))
    return time.perf_counter() - start_time, results


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--device', default='auto',
                        help="torch device: 'auto' (CUDA where available), 'cpu', 'cuda:N'")
    parser.add_argument('--smoke', action='store_true', help='a few imprints and rounds')
    args = parser.parse_args()
    args.device = check_device(args.device)
    torch.set_grad_enabled(False)
    batch = SMOKE_BATCH if args.smoke else BATCH
    rounds = (lambda n: min(n, 2)) if args.smoke else (lambda n: n)
    signature, cell, reference, samples = simulated_imprints(batch)
    depth, width, _ = samples[0]
    signature_ms = median_ms(lambda: signature.process(depth, width), rounds(50))
    frames = [signature.process(d, w) for d, w, _ in samples]
    points = torch.cat([f.imprint.points for f in frames])
    masks = torch.cat([f.imprint.mask for f in frames])
    wide = MembraneSignature({s: cell.intrinsics for s in SIDES}, cell.calibration,
                             imprint_params=ImprintParams(max_points=2 * points.shape[1]))
    wide.set_reference(reference)  # the same frames: the same reference
    wide_frames = [wide.process(d, w).imprint for d, w, _ in samples]
    wide_points = torch.cat([f.points for f in wide_frames])
    wide_masks = torch.cat([f.mask for f in wide_frames])
    truths = [t for _, _, t in samples]
    model = torch.as_tensor(cell.tool.model_points(2048))
    params = IcpParams()
    cache = tempfile.mkdtemp(prefix='bubble_bench_')
    build_start = time.perf_counter()
    field = ClosestPointField(model, cache_dir=cache).to(args.device)
    build_s = time.perf_counter() - build_start
    estimator = PoseEstimator(model, cache_dir=cache, device=args.device)
    wrench, grasp = torch.zeros(1, 6), torch.eye(4)[None]

    def live():
        estimate = estimator.estimate(points[:1], masks[:1], wrench, grasp)
        if args.device != 'cpu':  # timed to the result, not to the launch of its kernels
            torch.cuda.synchronize()
        return estimate
    live_ms = median_ms(live, rounds(30))

    axes = torch.as_tensor(np.stack([t[:3, 2] for t in truths]), dtype=torch.float32)
    start = initial_pose(points, masks, params, torch.Generator().manual_seed(0), axes)
    wide_start = initial_pose(wide_points, wide_masks, params,
                              torch.Generator().manual_seed(0), axes)
    on = {k: v.to(args.device) for k, v in
          {'points': points, 'masks': masks, 'start': start, 'model': model,
           'wide_points': wide_points, 'wide_masks': wide_masks,
           'wide_start': wide_start}.items()}

    def batched(mode_field, settings=params, prefix=''):
        result = icp(on[prefix + 'points'], on[prefix + 'masks'], on['model'], settings,
                     mode_field, initial=on[prefix + 'start'].clone())
        if args.device != 'cpu':
            torch.cuda.synchronize()
        return result
    fast_ms = median_ms(lambda: batched(field), rounds(10))
    subsampled = dataclasses.replace(params, max_points=CONTROLLER_POINTS)
    sub_ms = median_ms(lambda: batched(field, subsampled), rounds(10))
    sub_error = angle_errors(batched(field, subsampled).transform.cpu().numpy(), truths)
    wide_ms = median_ms(lambda: batched(field, prefix='wide_'), rounds(10))
    wide_error = angle_errors(batched(field, prefix='wide_').transform.cpu().numpy(), truths)
    exact_ms = median_ms(lambda: batched(None), rounds(3))
    fast_error = angle_errors(batched(field).transform.cpu().numpy(), truths)
    exact_error = angle_errors(batched(None).transform.cpu().numpy(), truths)

    print(f'perception on {args.device}, tool marker_20, simulated imprints'
          + (' (smoke: few imprints and rounds)' if args.smoke else ''))
    print(f'{"stage":50s} {"ms":>9s} {"x fast":>7s} {"angle err":>10s}')
    print(f'{"membrane signature, one depth pair":50s} {signature_ms:9.2f}   (aim <= 3 ms)')
    print(f'{"one live pose estimate (fast ICP + contact)":50s} {live_ms:9.2f}   (aim <= 15 ms)')
    print(f'{f"ICP, {batch} imprints in one batch, fast, {points.shape[1]} points":50s} '
          f'{fast_ms:9.2f} {1.0:7.1f} {fast_error:8.2f} deg  (aim <= 30 ms)')
    print(f'{f"ICP, {batch} imprints, fast, {wide_points.shape[1]} points each":50s} '
          f'{wide_ms:9.2f} {wide_ms / fast_ms:7.1f} {wide_error:8.2f} deg')
    print(f'{f"ICP, {batch} imprints, fast, {CONTROLLER_POINTS} points each":50s} '
          f'{sub_ms:9.2f} {sub_ms / fast_ms:7.1f} {sub_error:8.2f} deg')
    print(f'{f"ICP, {batch} imprints in one batch, exact":50s} {exact_ms:9.2f} '
          f'{exact_ms / fast_ms:7.1f} {exact_error:8.2f} deg')
    missing = open3d_missing()
    if missing:
        print(f'ICP, Open3D comparison skipped: {missing} (pip install -r '
              "requirements-bench.txt; Open3D needs Debian's libusb-1.0-0 too)")
    else:
        o3d_s, o3d_transforms = open3d_icp(points, masks, model, start, params)
        o3d_ms = o3d_s * 1e3
        print(f'{f"ICP, {batch} imprints one by one, Open3D":50s} {o3d_ms:9.2f} '
              f'{o3d_ms / fast_ms:7.1f} {angle_errors(o3d_transforms, truths):8.2f} deg'
              '  (aim: fast >= 5x faster)')
    print(f'closest-point field built in {build_s:.2f} s (cached afterwards)')


if __name__ == '__main__':
    main()
