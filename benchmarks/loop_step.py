"""Benchmark: the controller's step in the closed loop against the same step in isolation.

The isolated step is control_step.py's (the shipped membrane checkpoint, marker_20
settled, N = 100, fast ICP, median of its repeats) in this process, at torch's default
threads (the controller node's, `threads` 0) and on one thread; the step in the loop is the
`controller` node's own timing (its /controller/step record's total) while the simulated
cell, `deformation` and `pose_estimator` run beside it as processes over DDS, as `make demo`
runs them, pivoting marker_20 from 20 toward 70 degrees with the goal hold off so that
every action is timed; the nodes start in the suite's node environment (their OpenMP
threads wait passively: `process_group.NODE_ENVIRONMENT`), this process in the default one.
All at the same N on the same machine, in the same run. The aim is
the step in the loop at most 1.5x the isolated one; against the step on one thread, the
ratio shows how much of the loop's cost is the cores that the other processes take rather
than work redone per step. `--smoke`: N = 10, 2 actions (a check that it runs).

    .venv/bin/python benchmarks/loop_step.py [--smoke] [--steps 6]
"""

import argparse
import math

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_experiments.closed_loop import run_closed_loop
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_msgs_py.action_space import action_space
from control_step import settled_state
import numpy as np
import torch

AIM = 1.5  # the in-loop step at most this many times the isolated one
REPEATS = 7


def isolated_step_ms(samples, repeats):
    """Return the median total (ms) of the control step at N = `samples`, in this process."""
    model, _ = load_checkpoint(shipped_checkpoint('pivoting', 'membrane'))
    cell, signature, tactile, obs = settled_state()
    controller = MembraneController(model, cell.tool.model_points(2048),
                                    action_space('pivoting'),
                                    make_goal('pivoting', math.radians(70.0)), signature,
                                    ControllerParams(num_samples=samples))
    controller.command(tactile, obs.wrench, obs.grasp_pose, obs.tool_pose, obs.width)
    totals = []
    for _ in range(repeats):
        controller.command(tactile, obs.wrench, obs.grasp_pose, obs.tool_pose, obs.width)
        totals.append(controller.timings['total_s'] * 1e3)
    return float(np.median(totals))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--steps', type=int, default=6, help='actions in the loop')
    parser.add_argument('--smoke', action='store_true', help='N = 10, 2 actions')
    args = parser.parse_args()
    torch.set_grad_enabled(False)
    samples, steps, repeats = (10, 2, 2) if args.smoke else (100, args.steps, REPEATS)
    threads = torch.get_num_threads()
    isolated = isolated_step_ms(samples, repeats)
    torch.set_num_threads(1)
    one_thread = isolated_step_ms(samples, repeats)
    torch.set_num_threads(threads)
    result = run_closed_loop('pivoting', 'marker_20', 70.0, steps, 'membrane',
                             initial_angle_deg=20.0,
                             controller_parameters={'num_samples': samples,
                                                    'goal_tolerance_deg': 0.0})
    totals = [step['total_ms'] for step in result.steps if 'total_ms' in step]
    if not totals:
        raise SystemExit('loop_step: the controller sent no action; its output:\n'
                         + result.output[-3000:])
    in_loop = float(np.median(totals))
    ratio = in_loop / isolated
    print(f'control step, membrane dynamics, N = {samples}, fast ICP'
          + (' (smoke)' if args.smoke else ''))
    print(f'isolated, {threads} threads (median of {repeats}): {isolated:8.1f} ms')
    print(f'isolated, 1 thread (median of {repeats}):  {one_thread:8.1f} ms')
    print(f'in the loop (median of {len(totals)} actions): {in_loop:8.1f} ms '
          f'(each: {", ".join(f"{t:.0f}" for t in totals)})')
    print(f'in the loop against isolated: {ratio:.2f}x (aim <= {AIM:g}x: '
          f'{"yes" if ratio <= AIM else "no"}); against isolated on 1 thread: '
          f'{in_loop / one_thread:.2f}x')


if __name__ == '__main__':
    main()
