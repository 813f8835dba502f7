"""The paper's pivoting experiment (appendix B.3) against the simulated cell, in process.

    pivoting_experiment [--runs 10] [--set tuning|held_out] [--tools ...] [--seed S]
                        [--methods ...] [--checkpoints DIR] [--jobs 2] [--smoke]

For every method, tool and run: the simulated cell (seeded) holds the tool at its feed
angle, the grasp turned so the tool meets the table at +-45 degrees toward a goal drawn in
[-150, 150] degrees; the controller (the shipped checkpoint of each method, or those of
`--checkpoints`, or the pseudo-random policy) acts on the live perception
(membrane signature, ICP pose estimate) for at most 10 actions, stopping on success (4
degrees), slip or overshoot. The score is |goal - achieved| with the true final angle
(ground truth; the last stable one if the tool was lost). Prints the mean and std per
method on training and unseen tools and writes results.json and a figure in the style of
the paper's figure C.1 into --out, and how each run ended (`PIVOTING_BREAKDOWN`: success,
slip, overshoot, lift-off, never moved, out of actions). Same seed, same numbers, with any
`--jobs` (the runs split over processes). A progress bar on stderr counts the executions
done of those planned, with the elapsed and remaining time. A stopped experiment resumes:
each finished run is appended to `<out>/runs.jsonl` (removed once results.json is
written), and the same command, any `--jobs`, more runs or methods, reruns only the runs
it lacks; a journal of other settings is an error (cli.run_all).

`--set` picks the evaluation set (bubble_experiments.evaluation_sets): *tuning*, the
paper's tools from seed 0, on which every setting is chosen, or *held_out*, tools and
seeds nothing was trained or tuned on; `--tools` (any tool of bubble_sim's library,
procedural ones included) and `--seed` override the set's. Each run's trial and seed
depend on the seed, its tool and its index only (bubble_mppi.evaluation.run_seed), so
adding a tool or a run changes no other run.

`--through nodes` runs each execution through the cell's nodes over DDS instead of in
process (`run_through_nodes`: the simulated cell behind the bridges, as on a cell), one at
a time; `--jobs` then does not apply. The in-process harness shares the node's step
decision (bubble_mppi.step_decision), so the two differ in what DDS, the bridges and
separate processes add. The nodes run on to the controller's own goal hold; the execution
is scored where B.3's stop by the truth would have ended it, as in process.

`--smoke` is the same code path at its smallest: 1 run of the set's two smoke tools,
2 methods, at most 2 actions of 10 MPPI samples, into a fresh temporary folder (unless
given --out); its numbers check that it runs, not how well the methods pivot.
"""

import argparse
import dataclasses
from functools import partial
import json
import math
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
                                       print_table, print_turns, summary, turns)
from bubble_mppi.evaluation import (MAX_ACTIONS, PIVOTING_BREAKDOWN, pivoting_breakdown,
                                    pivoting_outcome, pivoting_score, pivoting_trials,
                                    run_seed)
from bubble_mppi.pseudo_random import PseudoRandomPolicy
from bubble_mppi.step_decision import core_action, NOT_SENT
from bubble_msgs_py.pose import tool_angle
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.friction import surface_friction
from bubble_sim.tools import get_tool
import torch

METHODS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian', 'pseudo_random')
SMOKE = {'runs': 1, 'methods': ['membrane', 'jacobian'],
         'num_samples': 10, 'max_actions': 2}


def run_trial(method, tool_id, trial, seed, params, max_actions=MAX_ACTIONS, goal=None,
              checkpoints=None, perception=None, placement=None):
    """Return the result dict of one execution (at most `max_actions` actions).

    `goal`: the goal's settings other than the angle (`goal_settings`), defaults if None;
    `checkpoints`: the folder of the methods' checkpoints, None for the shipped ones;
    `perception`: `CellPerception`'s settings (`perception_settings`), defaults if None;
    `placement`: where the cell stands (`placement_settings`), at the origin if None.
    """
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id=tool_id,
                                    initial_angle=math.radians(trial.start_deg),
                                    initial_grasp_angle=math.radians(trial.grasp_deg),
                                    **(placement or {})),
                         seed=seed)
    perception = CellPerception(cell, seed, **(perception or {}))
    if method == 'pseudo_random':
        policy = PseudoRandomPolicy(cell.space, 'pivoting', seed)
    else:
        controller = perception.controller(
            method, perception.goal('pivoting', math.radians(trial.goal_deg), **(goal or {})),
            params, checkpoints)
    step = HarnessStep('pivoting', perception.step_settings,
                       method != 'pseudo_random' and controller.model.uses_tactile)
    cell.run_until_settled()
    stable, actions = math.degrees(cell.tool_angle), 0
    # per action: the action, the estimated angle before it and whether it was that
    # observation's, the model's prediction after it (None for the pseudo-random policy),
    # the true angles before and after it (deg)
    trace = []
    outcome = pivoting_outcome(trial.start_deg, trial.goal_deg, stable, True)
    held = False
    while outcome is None and actions < max_actions:
        decision = step.observe(perception, math.radians(trial.goal_deg))
        if not decision.act:  # at the goal by the estimate, or no estimate to act on
            held, outcome = decision.hold, decision.reason
            break
        pose, predicted = decision.pose, None
        if method == 'pseudo_random':
            action = policy.act(step.latest['width'], tool_angle(pose))
        else:
            action = core_action(controller, cell.space, step.latest, decision)
            if action is None:
                outcome = NOT_SENT
                break
            if math.isfinite(controller.predicted_angle):  # NaN: no finite rollout
                predicted = math.degrees(controller.predicted_angle)
        before = stable
        cell.command(action)
        step.commanded()
        cell.run_until_settled()
        step.settled()
        actions += 1
        if cell.state.in_grasp:
            stable = math.degrees(cell.tool_angle)
        trace.append({'action': [float(v) for v in action],
                      'estimated_deg': math.degrees(tool_angle(pose)),
                      'pose_current': decision.pose_current, 'predicted_deg': predicted,
                      'true_before_deg': before, 'true_deg': stable,
                      'in_grasp': bool(cell.state.in_grasp),
                      'on_table': bool(cell.result.in_contact)})
        outcome = pivoting_outcome(trial.start_deg, trial.goal_deg, stable, cell.state.in_grasp)
    return {'method': method, 'tool': tool_id, 'split': get_tool(tool_id).split, 'seed': seed,
            'surface_friction': cell.surface_friction,
            'goal_deg': trial.goal_deg, 'start_deg': trial.start_deg, 'achieved_deg': stable,
            'score_deg': pivoting_score(trial.goal_deg, stable),
            'outcome': outcome or 'out of actions', 'actions': actions, 'trace': trace,
            'breakdown': pivoting_breakdown(trial.start_deg, trial.goal_deg, stable,
                                            cell.state.in_grasp,
                                            bool(cell.result.in_contact), held)}


def run_through_nodes(method, tool_id, trial, seed, max_actions, nodes, checkpoints=None,
                      placement=None):
    """Return the result dict of one execution through the cell's nodes over DDS.

    `sim_cell` speaking the drivers' interfaces, the bridges, and the cell's nodes as
    `bubble_bringup.cell_nodes` starts them (`closed_loop.run_closed_loop`), with `nodes`'
    parameters (`cli.node_parameters`) and the method's model and checkpoint (from the
    folder `checkpoints`, or the shipped one); scored from the simulated cell's truth. The
    nodes run until the controller's own goal hold or `max_actions`; B.3's stop is then
    applied to the truth after each action, as in process (`b3_stop`): the execution is
    scored at the action after which B.3 would have stopped it (success, slip or
    overshoot), and where the nodes left the tool is kept beside (`nodes_final_deg`,
    `nodes_actions`). No truth says whether the tool touched the table at the end (its
    breakdown never says lift-off).
    """
    loop = run_closed_loop('pivoting', tool_id, trial.goal_deg, max_actions, method, seed,
                           trial.start_deg, controller_parameters=through_nodes_controller(
                               nodes, 'pivoting', method, checkpoints),
                           interface='driver',
                           pose_estimator_parameters=nodes['pose_estimator'],
                           **(placement or {}))
    if not loop.steps and not math.isfinite(loop.final_angle):
        raise RuntimeError(f'{method} on {tool_id}: the loop sent no action and saw no truth:\n'
                           + loop.output[-2000:])
    # the truth after each action: at the next action's record (the settled cell), then
    # at the end
    after = [(step['true_angle_deg_before'], bool(step['true_in_grasp_before']))
             for step in loop.steps[1:]] + [(loop.final_angle, bool(loop.in_grasp))]
    trace, stable = [], trial.start_deg
    for step, (true, in_grasp) in zip(loop.steps, after):
        before = stable
        stable = true if in_grasp else stable  # the last angle in hand, as in process
        trace.append({'action': step['action'], 'estimated_deg': step['estimated_angle_deg'],
                      'pose_current': step.get('pose_current', True),
                      'predicted_deg': step.get('predicted_angle_deg'),
                      'true_before_deg': before, 'true_deg': stable, 'in_grasp': in_grasp})
    stop = b3_stop(trial, trace)
    scored = trace[:len(trace) if stop is None else stop + 1]
    achieved = scored[-1]['true_deg'] if scored else loop.final_angle
    in_grasp = scored[-1]['in_grasp'] if scored else bool(loop.in_grasp)
    held = stop is None and bool(loop.hold)  # the hold ended it, before any B.3 stop
    outcome = pivoting_outcome(trial.start_deg, trial.goal_deg, achieved, in_grasp)
    return {'method': method, 'tool': tool_id, 'split': get_tool(tool_id).split, 'seed': seed,
            'surface_friction': surface_friction('pivoting', seed),  # the sim node's draw
            'goal_deg': trial.goal_deg, 'start_deg': trial.start_deg, 'achieved_deg': achieved,
            'score_deg': pivoting_score(trial.goal_deg, achieved),
            'outcome': outcome or (loop.hold if held else 'out of actions'),
            'actions': len(scored), 'trace': trace, 'through': 'nodes',
            'nodes_final_deg': loop.final_angle, 'nodes_actions': len(loop.steps),
            'breakdown': pivoting_breakdown(trial.start_deg, trial.goal_deg, achieved,
                                            in_grasp, True, held)}


def b3_stop(trial, trace):
    """Return the index of the action after which B.3 stops an execution, or None.

    The first whose true angle after it (`trace`'s 'true_deg', 'in_grasp') is a success,
    a slip or an overshoot (`pivoting_outcome`).
    """
    for index, step in enumerate(trace):
        if pivoting_outcome(trial.start_deg, trial.goal_deg, step['true_deg'],
                            step['in_grasp']) is not None:
            return index
    return None


def run_planned(method, tool_id, run, trials, seed, params, max_actions, goal, checkpoints,
                perception, placement, nodes=None):
    """Return the result of run `run` of a tool (its trial, its seed).

    `run_trial`'s, in process; with `nodes` (`cli.node_parameters`), `run_through_nodes`'.
    """
    if nodes is not None:
        return run_through_nodes(method, tool_id, trials[tool_id][run],
                                 run_seed(seed, tool_id, run),
                                 max_actions, nodes, checkpoints, placement)
    return run_trial(method, tool_id, trials[tool_id][run], run_seed(seed, tool_id, run),
                     params, max_actions, goal, checkpoints, perception, placement)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=10, help='executions per tool')
    add_set_arguments(parser)
    parser.add_argument('--methods', nargs='+', default=list(METHODS), choices=METHODS)
    add_sampling_arguments(parser)
    add_perception_arguments(parser)
    add_placement_arguments(parser)
    parser.add_argument('--max-actions', type=int, default=MAX_ACTIONS,
                        help='actions per execution at most')
    parser.add_argument('--out', type=Path, default=Path('data/pivoting'))
    add_goal_arguments(parser, 'pivoting')
    add_checkpoints_argument(parser)
    add_jobs_argument(parser)
    add_through_argument(parser)
    args = parse_args(parser, argv, SMOKE, 'pivoting')
    resolve_set(parser, args)
    torch.set_grad_enabled(False)
    start = time.monotonic()
    params = sampling_params(parser, args)
    checkpoints = checkpoint_record('pivoting', args.methods, args.checkpoints)
    # the same trials for every method; each tool's its own (`pivoting_trials`)
    trials = {tool_id: pivoting_trials(args.runs, args.seed, tool_id) for tool_id in args.tools}
    goal, perception = goal_settings(args), perception_settings(args)
    placement = placement_settings(args)
    nodes = node_parameters('pivoting', params, goal, perception)
    run = partial(run_planned, trials=trials, seed=args.seed, params=params,
                  max_actions=args.max_actions, goal=goal, checkpoints=args.checkpoints,
                  perception=perception, placement=placement,
                  nodes=nodes if args.through == 'nodes' else None)
    # the nodes of one run hold the loop's ROS domain: one run at a time
    jobs = args.jobs if args.through == 'process' else 1
    settings = {'seed': args.seed, 'params': dataclasses.asdict(params), 'goal': goal,
                'perception': perception, 'placement': placement,
                'checkpoints': checkpoints, 'node_parameters': nodes,
                'through': args.through, 'max_actions': args.max_actions}
    journal = args.out / JOURNAL
    results = run_all('pivoting', run, args.methods, args.tools, args.runs, jobs, journal,
                      settings)
    table, ended = summary(results), breakdown(results, PIVOTING_BREAKDOWN)
    turned = turns(results)
    (args.out / 'results.json').write_text(json.dumps(
        {'runs': args.runs, 'set': args.set, 'tools': args.tools, **settings,
         'smoke': args.smoke, 'summary': table,
         'breakdown': ended, 'turns': turned, 'results': results}, indent=2))
    journal.unlink()  # results.json holds every run now
    figure(args.out / 'pivoting.png', results, ylabel='pivoting score |goal - achieved| (deg)')
    print_table(table, f'pivoting score (deg), mean +- std over {args.runs} runs per tool')
    print_breakdown(ended, 'how the runs ended')
    print_intervals(results, 'score_deg', lambda r: r['outcome'] == 'success', 'successes',
                    higher_is_better=False, digits=1)
    print_turns(turned, 'turn per action, predicted and true (deg; k above 1: the model '
                'under-predicts it)')
    print(f'({time.monotonic() - start:.0f} s; results.json and pivoting.png in {args.out})')


if __name__ == '__main__':
    raise SystemExit(main())
