"""The paper's pivoting experiment (appendix B.3) against the simulated cell, in process.

    .venv/bin/python experiments/pivoting.py [--runs 10] [--tools ...] [--methods ...]

For every method, tool and run: the simulated cell (seeded) holds the tool at its feed
angle, the grasp turned so the tool meets the table at +-45 degrees toward a goal drawn in
[-150, 150] degrees; the controller (the shipped
checkpoint of each method, or the pseudo-random policy) acts on the live perception
(membrane signature, ICP pose estimate) for at most 10 actions, stopping on success (4
degrees), slip or overshoot. The score is |goal - achieved| with the true final angle
(ground truth; the last stable one if the tool was lost). Prints the mean and std per
method on training and unseen tools and writes results.json and a figure in the style of
the paper's figure C.1 into --out. Same seed, same numbers.
"""

import argparse
import dataclasses
import json
import math
from pathlib import Path
import time

from bubble_dynamics.checkpoint import load_checkpoint
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import PivotingGoal
from bubble_mppi.evaluation import (MAX_ACTIONS, pivoting_outcome, pivoting_score,
                                    pivoting_trials)
from bubble_mppi.pseudo_random import PseudoRandomPolicy
from bubble_msgs_py.contract import SIDES
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.resources import config_file
from bubble_perception.pose_estimation import PoseEstimator
from bubble_perception.signature import MembraneSignature
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.tools import TOOLS
import numpy as np
import torch

METHODS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian', 'pseudo_random')


def run_trial(method, tool_id, trial, seed, params):
    """Return the result dict of one execution."""
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id=tool_id,
                                    initial_angle=math.radians(trial.start_deg),
                                    initial_grasp_angle=math.radians(trial.grasp_deg)),
                         seed=seed)
    signature = MembraneSignature({s: cell.intrinsics for s in SIDES}, cell.calibration)
    empty = np.zeros((cell.intrinsics.height, cell.intrinsics.width))
    signature.set_reference({s: [cell.cameras[s].depth_image(empty, cell.rng)
                                 for _ in range(10)] for s in SIDES})
    model_points = cell.tool.model_points(2048)
    estimator = PoseEstimator(model_points, seed=seed)
    if method == 'pseudo_random':
        policy = PseudoRandomPolicy(cell.space, 'pivoting', seed)
    else:
        model, _ = load_checkpoint(config_file('bubble_dynamics',
                                               f'checkpoints/pivoting_{method}.pt'))
        controller = MembraneController(
            model, model_points, cell.space, PivotingGoal(math.radians(trial.goal_deg)),
            signature, dataclasses.replace(params, seed=seed))
    cell.run_until_settled()
    stable, prior, actions = math.degrees(cell.tool_angle), None, 0
    trace = []  # per action: the action, the estimated angle before it, the true one after
    outcome = pivoting_outcome(trial.start_deg, trial.goal_deg, stable, True)
    while outcome is None and actions < MAX_ACTIONS:
        frames = cell.render_depth()
        frame = signature.process({s: frames[s][0] for s in SIDES}, cell.state.width)
        observation = cell.observe()
        estimate = estimator.estimate(
            frame.imprint.points, frame.imprint.mask,
            torch.as_tensor(observation.wrench, dtype=torch.float32)[None],
            torch.as_tensor(observation.grasp_pose, dtype=torch.float32)[None],
            prior_axis=prior)
        pose = estimate.transform[0].numpy()
        prior = estimate.transform[0, :3, 2]
        if method == 'pseudo_random':
            action = policy.act(observation.width, tool_angle(pose))
        else:
            action = controller.command(frame.tactile.numpy(), observation.wrench,
                                        observation.grasp_pose, pose, observation.width)
        cell.command(action)
        cell.run_until_settled()
        actions += 1
        if cell.state.in_grasp:
            stable = math.degrees(cell.tool_angle)
        trace.append({'action': [float(v) for v in action],
                      'estimated_deg': math.degrees(tool_angle(pose)), 'true_deg': stable})
        outcome = pivoting_outcome(trial.start_deg, trial.goal_deg, stable, cell.state.in_grasp)
    return {'method': method, 'tool': tool_id, 'split': TOOLS[tool_id].split,
            'goal_deg': trial.goal_deg, 'start_deg': trial.start_deg, 'achieved_deg': stable,
            'score_deg': pivoting_score(trial.goal_deg, stable),
            'outcome': outcome or 'out of actions', 'actions': actions, 'trace': trace}


def summary(results):
    """Return {method: {split: (mean, std, n)}} of the scores."""
    table = {}
    for method in dict.fromkeys(r['method'] for r in results):
        for split in ('train', 'unseen'):
            scores = [r['score_deg'] for r in results
                      if r['method'] == method and r['split'] == split]
            if scores:
                table.setdefault(method, {})[split] = (float(np.mean(scores)),
                                                       float(np.std(scores)), len(scores))
    return table


def figure(path, results):
    """Scores per method, training and unseen tools side by side (cf. figure C.1)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    methods = list(dict.fromkeys(r['method'] for r in results))
    fig, ax = plt.subplots(figsize=(1.6 * len(methods) + 2, 4))
    for i, method in enumerate(methods):
        for k, split in enumerate(('train', 'unseen')):
            scores = [r['score_deg'] for r in results
                      if r['method'] == method and r['split'] == split]
            if not scores:
                continue
            x = 2 * i + k
            ax.scatter(np.full(len(scores), x) + np.random.default_rng(0).uniform(
                -0.2, 0.2, len(scores)), scores, s=12, color='C0' if k == 0 else 'C1')
            mean, std = np.mean(scores), np.std(scores)
            ax.hlines([mean - std, mean, mean + std], x - 0.3, x + 0.3, color='k',
                      linewidth=[1, 2, 1])
    ax.set_xticks([2 * i + 0.5 for i in range(len(methods))], methods)
    ax.set_ylabel('pivoting score |goal - achieved| (deg)')
    ax.set_title('pivoting: training tools (blue), unseen tools (orange)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=10, help='executions per tool')
    parser.add_argument('--tools', nargs='+', default=sorted(TOOLS))
    parser.add_argument('--methods', nargs='+', default=list(METHODS), choices=METHODS)
    parser.add_argument('--samples', type=int, default=100, help='MPPI samples')
    parser.add_argument('--lambda', dest='lambda_', type=float,
                        default=ControllerParams.lambda_, help='MPPI temperature')
    parser.add_argument('--horizon', type=int, default=ControllerParams.horizon)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, default=Path('data/pivoting'))
    args = parser.parse_args()
    torch.set_grad_enabled(False)
    start = time.monotonic()
    params = ControllerParams(num_samples=args.samples, horizon=args.horizon,
                              lambda_=args.lambda_)
    results = []
    for method in args.methods:
        for tool_id in args.tools:
            trials = pivoting_trials(args.runs, args.seed + sorted(TOOLS).index(tool_id))
            for run, trial in enumerate(trials):
                results.append(run_trial(method, tool_id, trial, args.seed + run, params))
        print(f'{method}: done ({time.monotonic() - start:.0f} s)', flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    table = summary(results)
    (args.out / 'results.json').write_text(json.dumps(
        {'runs': args.runs, 'tools': args.tools, 'seed': args.seed,
         'params': dataclasses.asdict(params), 'summary': table,
         'results': results}, indent=2))
    figure(args.out / 'pivoting.png', results)
    print(f'\npivoting score (deg), mean +- std over {args.runs} runs per tool')
    print(f'{"method":14s} {"training tools":>18s} {"unseen tools":>18s}')
    for method, row in table.items():
        cells = [f'{row[s][0]:6.1f} +- {row[s][1]:5.1f}' if s in row else '-'
                 for s in ('train', 'unseen')]
        print(f'{method:14s} {cells[0]:>18s} {cells[1]:>18s}')
    print(f'({time.monotonic() - start:.0f} s)')


if __name__ == '__main__':
    main()
