"""The paper's drawing experiment (appendix B.2) against the simulated cell, in process.

    drawing_experiment [--runs 5] [--tools ...] [--methods ...] [--checkpoints DIR]
                       [--jobs 2] [--smoke]

For every method, tool and run: the simulated cell (seeded) holds the marker-like tool
touching the board; the controller (the shipped drawing checkpoint of each method, or those
of `--checkpoints`, or the pseudo-random policy) acts on the live perception for
`--actions` actions, the marker drawing where it presses; then the board camera's image is
scored as B.2 does (bubble_mppi.drawing_evaluation: AprilTags, unwarp to 565x860 at 1
px/mm, adaptive threshold, |D_meas AND D_goal| / |D_meas|) against the evaluation line, and
the line's coverage is reported beside it. Our choices where the paper is silent: the
evaluation line runs along +y from the tip's start for `--line` metres (15 actions at the
action space's mean of 10 mm); each run starts from its seed's sensor noise. Writes
results.json and a figure like C.1 into --out, and how each drawing ended
(`DRAWING_BREAKDOWN`: drawn, slip, lift-off: the nib off the board after more than 2
actions, nothing drawn). Same seed, same numbers, with any `--jobs` (the runs split over
processes). A progress bar on stderr counts the drawings done of those planned, with the
elapsed and remaining time.

`--smoke` is the same code path at its smallest: 1 run of 1 training and 1 unseen tool,
2 methods, 2 actions of 10 MPPI samples, into a fresh temporary folder (unless given
--out); its numbers check that it runs, not how well the methods draw.
"""

import argparse
import dataclasses
from functools import partial
import json
from pathlib import Path
import time

from bubble_experiments.cell_perception import CellPerception, HarnessStep
from bubble_experiments.cli import (add_checkpoints_argument, add_goal_arguments,
                                    add_jobs_argument, add_perception_arguments,
                                    add_placement_arguments, add_sampling_arguments,
                                    checkpoint_record, goal_settings, node_parameters,
                                    parse_args, perception_settings, placement_settings,
                                    run_all, sampling_params)
from bubble_experiments.report import breakdown, figure, print_breakdown, print_table, summary
from bubble_mppi.drawing_evaluation import DrawingEvaluationError, evaluate_drawing
from bubble_mppi.evaluation import DRAWING_BREAKDOWN, drawing_breakdown
from bubble_mppi.pseudo_random import PseudoRandomPolicy
from bubble_mppi.step_decision import core_action, NOT_SENT
from bubble_msgs_py.pose import tool_angle
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.tools import TOOLS
import torch

METHODS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian', 'pseudo_random')
SMOKE = {'runs': 1, 'tools': ['marker_15', 'spatula'], 'methods': ['membrane', 'jacobian'],
         'num_samples': 10, 'actions': 2}


def run_trial(method, tool_id, seed, params, actions, line, goal=None, checkpoints=None,
              perception=None, placement=None):
    """Return the result dict of one drawing.

    `goal`: the goal's settings (`goal_settings`); `checkpoints`: the folder of the methods'
    checkpoints, None for the shipped ones; `perception`: `CellPerception`'s settings
    (`perception_settings`), defaults if None; `placement`: where the cell stands
    (`placement_settings`), at the origin if None.
    """
    cell = SimulatedCell(CellConfig(task='drawing', tool_id=tool_id, **(placement or {})),
                         seed=seed)
    perception = CellPerception(cell, seed, **(perception or {}))
    if method == 'pseudo_random':
        policy = PseudoRandomPolicy(cell.space, 'drawing', seed)
    else:
        controller = perception.controller(method, perception.goal('drawing', **(goal or {})),
                                           params, checkpoints)
    step = HarnessStep('drawing', perception.step_settings,
                       method != 'pseudo_random' and controller.model.uses_tactile)
    cell.run_until_settled()
    tip = cell.mechanics.lowest_point(cell.state, cell.result.deflection)
    start, end = (float(tip[0]), float(tip[1])), (float(tip[0]), float(tip[1]) + line)
    lifted = 0  # actions after which the nib did not touch the board
    stopped = None  # why the controller sent no action, if it stopped
    for _ in range(actions):
        if not cell.state.in_grasp:
            break
        decision = step.observe(perception)
        if not decision.act:  # no estimate to act on
            stopped = decision.reason
            break
        if method == 'pseudo_random':
            tip_now = cell.mechanics.lowest_point(cell.state, cell.result.deflection)
            action = policy.act(step.latest['width'], tool_angle(decision.pose),
                                float(tip_now[2]))
        else:
            action = core_action(controller, cell.space, step.latest, decision)
            if action is None:
                stopped = NOT_SENT
                break
        cell.command(action)
        step.commanded()
        cell.run_until_settled()
        step.settled()
        lifted += not cell.result.in_contact
    try:
        result = evaluate_drawing(cell.render_board(), start, end)
        score, coverage, error = result.score, result.coverage, None
    except DrawingEvaluationError as err:
        score, coverage, error = 0.0, 0.0, str(err)
    return {'method': method, 'tool': tool_id, 'split': TOOLS[tool_id].split, 'seed': seed,
            'score': score, 'coverage': coverage, 'in_grasp': bool(cell.state.in_grasp),
            'line': [start, end], 'error': error, 'lifted_actions': lifted,
            'stopped': stopped,
            'breakdown': drawing_breakdown(cell.state.in_grasp, lifted, coverage)}


def run_planned(method, tool_id, run, seed, params, actions, line, goal, checkpoints,
                perception, placement):
    """Return `run_trial`'s result of run `run` of a tool (its seed)."""
    return run_trial(method, tool_id, seed + run, params, actions, line, goal, checkpoints,
                     perception, placement)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=5, help='drawings per tool')
    parser.add_argument('--tools', nargs='+', default=sorted(TOOLS))
    parser.add_argument('--methods', nargs='+', default=list(METHODS), choices=METHODS)
    parser.add_argument('--actions', type=int, default=15)
    parser.add_argument('--line', type=float, default=0.15, help='evaluation line (m)')
    add_sampling_arguments(parser)
    add_perception_arguments(parser)
    add_placement_arguments(parser)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, default=Path('data/drawing'))
    add_goal_arguments(parser, 'drawing')
    add_checkpoints_argument(parser)
    add_jobs_argument(parser)
    args = parse_args(parser, argv, SMOKE, 'drawing')
    torch.set_grad_enabled(False)
    params = sampling_params(parser, args)
    checkpoints = checkpoint_record('drawing', args.methods, args.checkpoints)
    start = time.monotonic()
    goal, perception = goal_settings(args), perception_settings(args)
    placement = placement_settings(args)
    run = partial(run_planned, seed=args.seed, params=params, actions=args.actions,
                  line=args.line, goal=goal, checkpoints=args.checkpoints,
                  perception=perception, placement=placement)
    results = run_all('drawing', run, args.methods, args.tools, args.runs, args.jobs)
    args.out.mkdir(parents=True, exist_ok=True)
    scores, coverage = summary(results, 'score'), summary(results, 'coverage')
    ended = breakdown(results, DRAWING_BREAKDOWN)
    (args.out / 'results.json').write_text(json.dumps(
        {'args': {k: str(v) for k, v in vars(args).items()},
         'params': dataclasses.asdict(params), 'goal': goal,
         'perception': perception, 'placement': placement, 'checkpoints': checkpoints,
         'node_parameters': node_parameters('drawing', params, goal, perception),
         'score': scores,
         'coverage': coverage,
         'breakdown': ended, 'results': results}, indent=2))
    figure(args.out / 'drawing.png', results, 'score', 'drawing score (B.2)')
    print_table(scores, f'drawing score, mean +- std over {args.runs} runs per tool',
                '{:6.2f} +- {:5.2f}')
    print_table(coverage, 'coverage of the evaluation line', '{:6.2f} +- {:5.2f}')
    print_breakdown(ended, 'how the drawings ended')
    print(f'({time.monotonic() - start:.0f} s; results.json and drawing.png in {args.out})')


if __name__ == '__main__':
    raise SystemExit(main())
