"""Benchmark: one MPPI control step, broken down as the paper's table 4, against its 3.0 s.

The membrane dynamics model (the shipped pivoting checkpoint, or an untrained one with
`--untrained`), a settled simulated state of marker_20, N x T predicted states through the
observation model in one batch. Rows: N = 100 (the paper's), 300 and 1000 with `fast` ICP,
and N = 100 with `exact` ICP, so that the fast path's gain shows; where the checkpoint has a
pose readout, N = 100 and 1000 by readout (`predicted_pose` 'readout', no ICP), with its
speed-up over fast ICP at N = 100 in the same run. `--smoke`: N = 10 of each, two repeats
(a check that it runs; its numbers are not the benchmark's).

    .venv/bin/python benchmarks/control_step.py [--device cuda] [--untrained] [--smoke]
"""

import argparse
import math
import sys

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_dynamics.models import make_model, TactileAutoencoder
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_msgs_py.action_space import action_space
from bubble_msgs_py.contract import SIDES
from bubble_perception.signature import MembraneSignature
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
from timing import check_device
import torch

PAPER_S = {'dynamics_s': 4e-5, 'pose_estimation_s': 0.6, 'cost_s': 0.4, 'total_s': 3.0}
REPEATS = 7


def settled_state():
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20'), seed=0)
    signature = MembraneSignature({s: cell.intrinsics for s in SIDES}, cell.calibration)
    empty = np.zeros((cell.intrinsics.height, cell.intrinsics.width))
    signature.set_reference({s: [cell.cameras[s].depth_image(empty, cell.rng)
                                 for _ in range(10)] for s in SIDES})
    cell.command(np.array([cell.state.width, 0.0, -0.005, 0.0]))
    cell.run_until_settled()
    frames = cell.render_depth()
    frame = signature.process({s: frames[s][0] for s in SIDES}, cell.state.width)
    observation = cell.observe()
    return cell, signature, frame.tactile.numpy(), observation


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--device', default='auto',
                        help="torch device: 'auto' (CUDA where available), 'cpu', 'cuda:N'")
    parser.add_argument('--untrained', action='store_true')
    parser.add_argument('--smoke', action='store_true', help='N = 10, two repeats')
    args = parser.parse_args()
    args.device = check_device(args.device)
    torch.set_grad_enabled(False)
    if args.untrained:
        model, source = make_model('membrane', TactileAutoencoder()).eval(), 'untrained'
    else:
        try:
            path = shipped_checkpoint('pivoting', 'membrane')
        except FileNotFoundError:
            sys.exit('no shipped checkpoint; run with --untrained')
        model, _ = load_checkpoint(path, device=args.device)
        source = 'shipped checkpoint'
    cell, signature, tactile, obs = settled_state()
    space = action_space('pivoting')
    goal = make_goal('pivoting', math.radians(20.0))
    # (N, how predicted poses are read: an ICP mode or 'readout')
    rows = [(100, 'fast'), (300, 'fast'), (1000, 'fast'), (100, 'exact')]
    readout = [(100, 'readout'), (1000, 'readout')] if model.readout is not None else []
    repeats = {'fast': REPEATS, 'exact': 3, 'readout': REPEATS}
    if args.smoke:
        rows, readout = [(10, 'fast'), (10, 'exact')], [(10, 'readout')][:len(readout)]
        repeats = dict.fromkeys(repeats, 2)
    rows += readout
    print(f'control step on {args.device}, membrane dynamics ({source}), pivoting marker_20, '
          f'T=2, median of {repeats["fast"]} (exact: {repeats["exact"]})'
          + (' (smoke)' if args.smoke else ''))
    print(f'{"N":>5s} {"pose":7s} {"dynamics ms":>12s} {"pose est ms":>12s} {"cost ms":>9s} '
          f'{"total ms":>9s} {"vs paper 3.0 s":>15s}')
    totals = {}
    for samples, mode in rows:
        params = (ControllerParams(num_samples=samples, predicted_pose='readout')
                  if mode == 'readout' else ControllerParams(num_samples=samples, icp_mode=mode))
        controller = MembraneController(model, cell.tool.model_points(2048), space, goal,
                                        signature, params, args.device)
        controller.command(tactile, obs.wrench, obs.grasp_pose, obs.tool_pose, obs.width)
        runs = []
        for _ in range(repeats[mode]):
            controller.command(tactile, obs.wrench, obs.grasp_pose, obs.tool_pose, obs.width)
            if args.device != 'cpu':
                torch.cuda.synchronize()
            runs.append(dict(controller.timings))
        median = {k: float(np.median([r[k] for r in runs])) for k in PAPER_S}
        totals[samples, mode] = median['total_s']
        print(f'{samples:5d} {mode:7s} {1e3 * median["dynamics_s"]:12.2f} '
              f'{1e3 * median["pose_estimation_s"]:12.2f} {1e3 * median["cost_s"]:9.2f} '
              f'{1e3 * median["total_s"]:9.2f} {PAPER_S["total_s"] / median["total_s"]:13.1f}x')
    if readout:
        samples = readout[0][0]
        print(f'readout against fast ICP at N = {samples}: '
              f'{totals[samples, "fast"] / totals[samples, "readout"]:.1f}x faster')
    if args.device != 'cpu':
        print('(on CUDA the stage columns time the launch of their kernels; the total, which '
              'ends reading the action back, is the step)')
    print(f'paper (RTX 3070): dynamics {1e3 * PAPER_S["dynamics_s"]:.2f} ms, pose estimation '
          f'{1e3 * PAPER_S["pose_estimation_s"]:.0f} ms, cost {1e3 * PAPER_S["cost_s"]:.0f} ms, '
          f'total {1e3 * PAPER_S["total_s"]:.0f} ms; aim: total <= 100 ms at N=100')


if __name__ == '__main__':
    main()
