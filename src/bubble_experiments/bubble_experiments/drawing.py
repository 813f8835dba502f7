"""The paper's drawing experiment (appendix B.2) against the simulated cell, in process.

    drawing_experiment [--runs 5] [--set tuning|held_out] [--tools ...] [--seed S]
                       [--methods ...] [--checkpoints DIR] [--jobs 2] [--smoke]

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
elapsed and remaining time. A stopped experiment resumes: the same command reruns only
the drawings its journal (`<out>/runs.jsonl`, cli.run_all) lacks.

`--set`, `--tools` and `--seed` choose the evaluation set, its tools and its seed, as
pivoting_experiment's do (`cli.add_set_arguments`); each drawing's seed is its tool's and
run's own (bubble_mppi.evaluation.run_seed).

`--through nodes` runs each drawing through the cell's nodes over DDS instead of in process
(`run_through_nodes`, one at a time, as `pivoting_experiment --through nodes` does): the
line starts where the simulator's true tip (/sim/tool_tip) was before the first command,
and the board camera's last image is scored.

`--smoke` is the same code path at its smallest: 1 run of the set's two smoke tools,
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
                                    add_set_arguments, add_through_argument, checkpoint_record,
                                    goal_settings, JOURNAL, node_parameters, parse_args,
                                    perception_settings, placement_settings, resolve_set, run_all,
                                    sampling_params, through_nodes_controller)
from bubble_experiments.closed_loop import run_closed_loop
from bubble_experiments.report import (breakdown, figure, print_breakdown, print_intervals,
                                       print_table, summary)
from bubble_mppi.drawing_evaluation import DrawingEvaluationError, evaluate_drawing
from bubble_mppi.evaluation import DRAWING_BREAKDOWN, drawing_breakdown, run_seed
from bubble_mppi.pseudo_random import PseudoRandomPolicy, tip_height
from bubble_mppi.step_decision import core_action, NOT_SENT
from bubble_msgs_py.pose import tool_angle
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.friction import surface_friction
from bubble_sim.in_hand import MechanicsParams
from bubble_sim.tools import get_tool
import torch

METHODS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian', 'pseudo_random')
SMOKE = {'runs': 1, 'methods': ['membrane', 'jacobian'],
         'num_samples': 10, 'actions': 2}
# the board camera's rate through the nodes (Hz): the last image comes after the last motion
THROUGH_BOARD_RATE_HZ = 1.0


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
    start, end = evaluation_line(cell.tip, line)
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
            action = policy.act(step.latest['width'], tool_angle(decision.pose),
                                tip_height(perception.surface, step.latest['grasp_pose'],
                                           decision.pose, perception.model_points))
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
    return drawing_result(method, tool_id, seed, cell.render_board(), (start, end),
                          bool(cell.state.in_grasp), lifted, stopped)


def evaluation_line(tip, line):
    """Return the evaluation line ((x, y), (x, y)) m: `line` m along +y from a tip (3,)."""
    x, y = float(tip[0]), float(tip[1])
    return (x, y), (x, y + line)


def drawing_result(method, tool_id, seed, board, line, in_grasp, lifted, stopped):
    """Return the result dict of a drawing: its board image (H, W, 3) scored as B.2 does.

    `line`: the evaluation line (`evaluation_line`); `lifted`: the actions after which the
    nib was off the board; `stopped`: why the controller sent no more actions, or None.
    """
    try:
        result = evaluate_drawing(board, *line)
        score, coverage, error = result.score, result.coverage, None
    except DrawingEvaluationError as err:
        score, coverage, error = 0.0, 0.0, str(err)
    return {'method': method, 'tool': tool_id, 'split': get_tool(tool_id).split, 'seed': seed,
            'surface_friction': surface_friction('drawing', seed),  # the cell's draw
            'score': score, 'coverage': coverage, 'in_grasp': in_grasp,
            'line': list(line), 'error': error, 'lifted_actions': lifted,
            'stopped': stopped,
            'breakdown': drawing_breakdown(in_grasp, lifted, coverage)}


def run_through_nodes(method, tool_id, seed, actions, line, nodes, checkpoints=None,
                      placement=None):
    """Return the result dict of one drawing through the cell's nodes over DDS.

    As `pivoting.run_through_nodes`: `sim_cell` speaking the drivers' interfaces, the
    bridges and the cell's nodes with `nodes`' parameters (`cli.node_parameters`) and the
    method's model, for `actions` actions. The evaluation line starts at the true tip
    before the first command; the board camera's last image, after the last action's
    motion, is scored. An action counts as lifted when the true tip after it is above the
    board by more than the simulated contact's tolerance (a tip pulled off the board while
    it just touches counts as touching).
    """
    loop = run_closed_loop('drawing', tool_id, 0.0, actions, method, seed, 0.0,
                           controller_parameters=through_nodes_controller(
                               nodes, 'drawing', method, checkpoints),
                           interface='driver',
                           pose_estimator_parameters=nodes['pose_estimator'],
                           sim_parameters={'board_rate': THROUGH_BOARD_RATE_HZ},
                           **(placement or {}))
    if loop.start_tip is None or loop.board is None:
        raise RuntimeError(f'{method} on {tool_id}: the loop saw no tip or no board image:\n'
                           + loop.output[-2000:])
    after = [step['true_tip_before'] for step in loop.steps[1:]] + [loop.final_tip.tolist()]
    lifted = sum(tip is not None and tip[2] > MechanicsParams.contact_tolerance
                 for tip in after)
    result = drawing_result(method, tool_id, seed, loop.board,
                            evaluation_line(loop.start_tip, line), bool(loop.in_grasp),
                            lifted, loop.hold or None)
    return {**result, 'actions': len(loop.steps), 'through': 'nodes'}


def run_planned(method, tool_id, run, seed, params, actions, line, goal, checkpoints,
                perception, placement, nodes=None):
    """Return the result of run `run` of a tool (its seed).

    `run_trial`'s, in process; with `nodes` (`cli.node_parameters`), `run_through_nodes`'.
    """
    if nodes is not None:
        return run_through_nodes(method, tool_id, run_seed(seed, tool_id, run), actions, line,
                                 nodes, checkpoints, placement)
    return run_trial(method, tool_id, run_seed(seed, tool_id, run), params, actions, line, goal,
                     checkpoints, perception, placement)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=5, help='drawings per tool')
    add_set_arguments(parser)
    parser.add_argument('--methods', nargs='+', default=list(METHODS), choices=METHODS)
    parser.add_argument('--actions', type=int, default=15)
    parser.add_argument('--line', type=float, default=0.15, help='evaluation line (m)')
    add_sampling_arguments(parser)
    add_perception_arguments(parser)
    add_placement_arguments(parser)
    parser.add_argument('--out', type=Path, default=Path('data/drawing'))
    add_goal_arguments(parser, 'drawing')
    add_checkpoints_argument(parser)
    add_jobs_argument(parser)
    add_through_argument(parser)
    args = parse_args(parser, argv, SMOKE, 'drawing')
    resolve_set(parser, args)
    torch.set_grad_enabled(False)
    params = sampling_params(parser, args)
    checkpoints = checkpoint_record('drawing', args.methods, args.checkpoints)
    start = time.monotonic()
    goal, perception = goal_settings(args), perception_settings(args)
    placement = placement_settings(args)
    nodes = node_parameters('drawing', params, goal, perception)
    run = partial(run_planned, seed=args.seed, params=params, actions=args.actions,
                  line=args.line, goal=goal, checkpoints=args.checkpoints,
                  perception=perception, placement=placement,
                  nodes=nodes if args.through == 'nodes' else None)
    # the nodes of one run hold the loop's ROS domain: one run at a time
    jobs = args.jobs if args.through == 'process' else 1
    settings = {'seed': args.seed, 'actions': args.actions, 'line': args.line,
                'params': dataclasses.asdict(params), 'goal': goal,
                'perception': perception, 'placement': placement,
                'checkpoints': checkpoints, 'node_parameters': nodes,
                'through': args.through}
    journal = args.out / JOURNAL
    results = run_all('drawing', run, args.methods, args.tools, args.runs, jobs, journal,
                      settings)
    scores, coverage = summary(results, 'score'), summary(results, 'coverage')
    ended = breakdown(results, DRAWING_BREAKDOWN)
    (args.out / 'results.json').write_text(json.dumps(
        {'args': {k: str(v) for k, v in vars(args).items()},
         'set': args.set, 'tools': args.tools, **settings,
         'score': scores,
         'coverage': coverage,
         'breakdown': ended, 'results': results}, indent=2))
    journal.unlink()  # results.json holds every run now
    figure(args.out / 'drawing.png', results, 'score', 'drawing score (B.2)')
    print_table(scores, f'drawing score, mean +- std over {args.runs} runs per tool',
                '{:6.2f} +- {:5.2f}')
    print_table(coverage, 'coverage of the evaluation line', '{:6.2f} +- {:5.2f}')
    print_breakdown(ended, 'how the drawings ended')
    print_intervals(results, 'score', lambda r: r['breakdown'] == 'drawn', 'drawn',
                    higher_is_better=True, digits=2)
    print(f'({time.monotonic() - start:.0f} s; results.json and drawing.png in {args.out})')


if __name__ == '__main__':
    raise SystemExit(main())
