"""`replay BAG --out DIR`: a recorded bag through perception, dynamics and the controller.

In process, as fast as the CPU allows. The bag's settled states are the last depth pair
before each command and before the end; for each recorded action a_t between s_t and
s_t+1 the replay reports:

- the pose error of the live estimate against ground truth (bags from the simulated cell),
  for every depth pair, marked `valid` where its imprint gave a pose (the summary's
  medians are over those);
- the model's prediction of s_t+1 from (s_t, a_t) against the recorded s_t+1: tactile map
  (RMS, mm), wrench (RMS, N) and grasp pose (position mm, rotation deg), the last beside
  the robot action model's alone;
- the action the controller would have taken at s_t, on the latest valid estimate up to
  s_t (pose_estimation.LatestEstimate: a depth pair whose imprint gave no pose leaves the
  one before standing, as the controller on the cell keeps the last estimate it received).

Without ground truth (a bag recorded on a cell) the report says so and gives, for every
depth pair, the live estimate instead (tool angle, position, valid), with its spread
while the arm stands still: the standard deviation of the valid estimates between two
actions, the median over those stretches.

It writes `report.json` and PNG figures (the deformation maps of each state, predicted
against recorded tactile maps, errors over time) into DIR and prints a summary with the
replay's speed against real time. Works on the sample bags, on any bag that follows the
contract, and on bags recorded on a cell with `ros2 bag record` (`--camera`, `--remap`,
`--calibration`: see `bubble_msgs_py.bag.cell_bag`); the gripper must be empty for the
first depth pairs, which become the reference.
"""

import argparse
import json
import math
from pathlib import Path
import sys
import time

from bubble_dynamics.checkpoint import CheckpointError, load_checkpoint, shipped_checkpoint
from bubble_dynamics.poses import robot_action
from bubble_mppi.allocator import keep_freed_memory
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_msgs_py import contract
from bubble_msgs_py.action import commands_to_action
from bubble_msgs_py.action_space import action_space
from bubble_msgs_py.bag import BagError, BagMessage, CellBag
from bubble_msgs_py.bag.cell_bag import add_arguments, settings_from_arguments
from bubble_msgs_py.calibration import calibration_path, CalibrationError
from bubble_msgs_py.cell_limits import load_surface, load_task_frame
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.se3 import invert_transform
from bubble_perception.bag_replay import replay as perceive
from bubble_perception.pose_estimation import LatestEstimate
from bubble_perception.se3_torch import pose6_to_matrix
import numpy as np
import torch


COMMAND_TOPICS = (contract.GRIPPER_WIDTH_CMD.name, contract.CARTESIAN_DELTA_CMD.name)


def recorded_actions(reader, messages):
    """Return [(stamp_ns, action (4,))] of the bag's command pairs, in order.

    `messages`: the bag's raw `BagMessage`s on `COMMAND_TOPICS`, in bag order.
    """
    widths, deltas = [], []
    for message in messages:
        (widths if message.topic == contract.GRIPPER_WIDTH_CMD.name else deltas).append(
            (message.timestamp_ns, reader.decode(message)))
    actions = []
    for (_, width), (stamp, delta) in zip(widths, deltas):
        try:
            actions.append((stamp, commands_to_action(width, delta)))
        except ContractError:
            continue  # a bad command in the bag is no action of this cell
    return actions


def settled_states(steps, actions):
    """Return the settled states: the last replay step before each action, then the last.

    A None stands where an action has no depth pair before it.
    """
    states, index = [], 0  # steps come in stamp order: one pass
    for stamp, _ in actions:
        start = index
        while index < len(steps) and steps[index].stamp_ns <= stamp:
            index += 1
        states.append(steps[index - 1] if index > start else None)
    states.append(steps[-1] if steps else None)
    return states


def acted_on_estimates(steps):
    """Return {id(step): (T_grasp_tool (4, 4), current)}: what a controller acts on.

    The latest valid estimate up to and including the step, and whether it is that step's
    own (`LatestEstimate.pose` and `.current`).
    """
    latest = LatestEstimate()
    acted_on = {}
    for step in steps:
        acted_on[id(step)] = latest.update(step.estimate), latest.current
    return acted_on


def task_of(reader, actions):
    """Return the bag's task: its custom data, else what its actions fit."""
    task = reader.custom_data.get('task')
    if task in ('pivoting', 'drawing'):
        return task
    drawing = action_space('drawing')
    return 'drawing' if actions and all(drawing.contains(a) for _, a in actions) else 'pivoting'


def main(argv=None):
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n')[0])
    parser.add_argument('bag', type=Path)
    parser.add_argument('--out', type=Path, required=True)
    parser.add_argument('--model', default='membrane')
    parser.add_argument('--checkpoint', help='default: the shipped <task>_<model>.pt')
    parser.add_argument('--goal-deg', type=float, default=0.0, help='pivoting goal angle')
    parser.add_argument('--samples', type=int, default=100, help='MPPI samples')
    parser.add_argument('--no-figures', action='store_true')
    add_arguments(parser)
    args = parser.parse_args(argv)
    keep_freed_memory()
    with torch.no_grad():  # a context, so that a caller in the same process keeps autograd
        return _replay(args)


def _replay(args):
    """Run `main`'s replay of parsed arguments; its exit status."""
    start = time.perf_counter()
    try:
        settings = settings_from_arguments(args)
        with CellBag(args.bag, settings) as reader:  # one pass: commands with perception
            duration_s = (reader.time_span_ns[1] - reader.time_span_ns[0]) / 1e9
            if contract.TOOL_MODEL.name not in reader.topics:
                raise BagError(f'{reader.path}: no {contract.TOOL_MODEL.name} in the bag')
            steps, commands, models = [], [], []
            # one pass over the bag: the tool model comes with the commands
            for item in perceive(reader, passthrough=(*COMMAND_TOPICS,
                                                      contract.TOOL_MODEL.name)):
                if not isinstance(item, BagMessage):
                    steps.append(item)
                else:
                    (models if item.topic == contract.TOOL_MODEL.name
                     else commands).append(item)
            tool_points = point_cloud_to_xyz(reader.decode(models[0]))
            actions = recorded_actions(reader, commands)
            task = task_of(reader, actions)
            bag_notes = {'camera': reader.camera, 'ground_truth': reader.ground_truth,
                         'derived': reader.derived,
                         'unconverted': reader.counts}
    except (BagError, ValueError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    if not steps:
        print(f'error: {args.bag}: no depth pairs after the reference', file=sys.stderr)
        return 1
    try:
        path = args.checkpoint or shipped_checkpoint(task, args.model)
        model, _ = load_checkpoint(path, kind=args.model)
    except (CheckpointError, FileNotFoundError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    try:
        report = replay_report(args, task, steps, actions, model, duration_s, tool_points)
    except CalibrationError as err:  # its text names the file
        print(f'error: {err}', file=sys.stderr)
        return 1
    report.update(bag_notes)
    report['replay_s'] = time.perf_counter() - start
    report['speed_vs_real_time'] = duration_s / report['replay_s']
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'report.json').write_text(json.dumps(report, indent=2))
    if not args.no_figures:
        from bubble_mppi.replay_figures import write_figures
        write_figures(args.out, report, steps)
    print_summary(report)
    return 0


def _pose_errors(steps):
    """Return a row per depth pair with ground truth; `valid`: the imprint gave a pose.

    Pairs without one (the gripper still open, a light touch) keep their row but stay out
    of the summary, as in `perception_accuracy`.
    """
    rows = []
    for step in steps:
        if step.truth is None:
            continue
        estimate = step.estimate.transform[0].numpy()
        angle = math.degrees(tool_angle(estimate) - tool_angle(step.truth))
        rows.append({'stamp_s': step.stamp_ns / 1e9, 'valid': bool(step.estimate.valid[0]),
                     'angle_error_deg': abs((angle + 180) % 360 - 180),
                     'position_error_mm': 1e3 * float(np.linalg.norm(
                         estimate[1:3, 3] - step.truth[1:3, 3]))})
    return rows


def live_estimates(steps):
    """Return a row per depth pair: the live estimate's tool angle (deg), y and z (mm), valid."""
    rows = []
    for step in steps:
        estimate = step.estimate.transform[0].numpy()
        rows.append({'stamp_s': step.stamp_ns / 1e9, 'valid': bool(step.estimate.valid[0]),
                     'angle_deg': math.degrees(tool_angle(estimate)),
                     'y_mm': 1e3 * float(estimate[1, 3]), 'z_mm': 1e3 * float(estimate[2, 3])})
    return rows


def estimate_spread(rows, actions):
    """Return the median over still stretches of the valid estimates' std (deg, mm), or Nones.

    A still stretch: the depth pairs between two recorded actions (the arm settles before
    each action), at least three valid estimates; the angle's spread is taken about the
    stretch's circular mean, y and z's together as one distance.
    """
    bounds = [-math.inf] + [stamp / 1e9 for stamp, _ in actions] + [math.inf]
    angles, positions = [], []
    for low, high in zip(bounds, bounds[1:]):
        still = [r for r in rows if r['valid'] and low < r['stamp_s'] <= high]
        if len(still) < 3:
            continue
        angle = np.radians([r['angle_deg'] for r in still])
        mean = math.atan2(np.sin(angle).mean(), np.cos(angle).mean())
        angles.append(math.degrees(float(np.sqrt(np.mean(
            np.square(np.angle(np.exp(1j * (angle - mean)))))))))
        yz = np.array([[r['y_mm'], r['z_mm']] for r in still])
        positions.append(float(np.sqrt(np.mean(np.sum(np.square(yz - yz.mean(0)), 1)))))
    if not angles:
        return None, None
    return float(np.median(angles)), float(np.median(positions))


def replay_report(args, task, steps, actions, model, duration_s, tool_points):
    """Return the report dict of a replayed bag (see the module docstring).

    `tool_points` (P, 3): the bag's tool model, tool frame (m).
    """
    states = settled_states(steps, actions)
    acted_on = acted_on_estimates(steps)
    space = action_space(task)
    calibration = calibration_path(args.calibration)
    goal = make_goal(task, math.radians(args.goal_deg), surface=load_surface(calibration))
    # the models predict grasps in the task frame, where the recorded ones are compared
    task_frame = load_task_frame(calibration)
    task_from_base = invert_transform(task_frame)
    controller = MembraneController(model, tool_points, space, goal,
                                    steps[0].membranes,
                                    ControllerParams(num_samples=args.samples),
                                    task_frame=task_frame)
    transitions = []
    for i, (stamp, action) in enumerate(actions):
        before, after = states[i], states[i + 1]
        if before is None or after is None or after is before:
            continue
        tool_pose, current = acted_on[id(before)]
        decision = controller.command(before.signature.tactile.numpy(), before.wrench,
                                      before.grasp_pose, tool_pose, width=before.width,
                                      pose_current=current)
        z = controller.z.expand(1, -1) if controller.z is not None else None
        predicted = model.step(controller.state, z,
                               torch.as_tensor(action, dtype=torch.float32)[None])
        row = {'step': i, 'stamp_s': stamp / 1e9, 'action': action.tolist(),
               'wrench_error_n': _rms(predicted.wrench[0].numpy() - after.wrench)}
        recorded = task_from_base @ after.grasp_pose
        row['grasp_error_mm'], row['grasp_error_deg'] = grasp_error(
            predicted.grasp_pose[0], recorded)
        row['robot_action_grasp_error_mm'], row['robot_action_grasp_error_deg'] = grasp_error(
            robot_action(controller.state.grasp_pose[0], predicted.grasp_pose.new_tensor(
                action)), recorded)
        if model.uses_tactile:
            tactile = model.decode(predicted)[0].numpy()
            row['tactile_error_mm'] = 1e3 * _rms(tactile - after.signature.tactile.numpy())
            row['predicted_tactile'] = tactile.tolist()
            row['recorded_tactile'] = after.signature.tactile.numpy().tolist()
        row['controller_action'] = decision.tolist()
        row['controller_total_ms'] = 1e3 * controller.timings['total_s']
        transitions.append(row)
    poses = _pose_errors(steps)
    valid = [row for row in poses if row['valid']]
    estimates = live_estimates(steps)
    spread_deg, spread_mm = estimate_spread(estimates, actions)
    summary = {
        'estimate_valid': sum(row['valid'] for row in estimates),
        'estimate_spread_deg': spread_deg,
        'estimate_spread_mm': spread_mm,
        'pose_angle_median_deg': _median(valid, 'angle_error_deg'),
        'pose_position_median_mm': _median(valid, 'position_error_mm'),
        'pose_valid': len(valid),
        'tactile_error_mean_mm': _mean(transitions, 'tactile_error_mm'),
        'wrench_error_mean_n': _mean(transitions, 'wrench_error_n'),
        'grasp_error_rms_mm': _rms_of(transitions, 'grasp_error_mm'),
        'grasp_error_rms_deg': _rms_of(transitions, 'grasp_error_deg'),
        'robot_action_grasp_error_rms_mm': _rms_of(transitions, 'robot_action_grasp_error_mm'),
        'robot_action_grasp_error_rms_deg': _rms_of(transitions,
                                                    'robot_action_grasp_error_deg'),
        'controller_step_median_ms': _median(transitions, 'controller_total_ms'),
    }
    return {'bag': str(args.bag), 'task': task, 'model': model.kind,
            'duration_s': duration_s, 'depth_pairs': len(steps), 'actions': len(actions),
            'summary': summary, 'pose_errors': poses, 'estimates': estimates,
            'transitions': transitions}


def grasp_error(predicted, recorded):
    """Return (position mm, rotation deg) between a predicted grasp pose (6,) and a (4, 4)."""
    predicted = pose6_to_matrix(predicted.double()).numpy()
    position = 1e3 * float(np.linalg.norm(predicted[:3, 3] - recorded[:3, 3]))
    relative = predicted[:3, :3].T @ recorded[:3, :3]
    angle = math.acos(min(1.0, max(-1.0, (np.trace(relative) - 1) / 2)))
    return position, math.degrees(angle)


def _rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def _rms_of(rows, key):
    values = [r[key] for r in rows if key in r]
    return _rms(values) if values else None


def _median(rows, key):
    values = [r[key] for r in rows if key in r]
    return float(np.median(values)) if values else None


def _mean(rows, key):
    values = [r[key] for r in rows if key in r]
    return float(np.mean(values)) if values else None


def print_summary(report):
    s = report['summary']
    fmt = lambda v, unit: '-' if v is None else f'{v:.2f} {unit}'  # noqa: E731
    print(f'replay: {report["bag"]} ({report["task"]}, {report["model"]} model): '
          f'{report["depth_pairs"]} depth pairs, {report["actions"]} actions')
    print(f'  depth cameras: the {report["camera"]} family\'s topics')
    for name, how in report.get('derived', {}).items():
        print(f'  {name}: derived from {how}')
    for reason, count in report.get('unconverted', {}).items():
        print(f'  dropped {count} message(s): {reason}')
    if report['pose_errors']:
        print(f'  pose error median: {fmt(s["pose_angle_median_deg"], "deg")}, '
              f'{fmt(s["pose_position_median_mm"], "mm")} ({s["pose_valid"]} pairs with a '
              f'pose of {len(report["pose_errors"])} with ground truth)')
    else:
        print('  no ground truth in this bag (no /sim/tool_pose): the pose error is not '
              'measured')
    print(f'  live pose estimates: {s["estimate_valid"]} valid of {report["depth_pairs"]} '
          f'depth pairs; spread while still {fmt(s["estimate_spread_deg"], "deg")}, '
          f'{fmt(s["estimate_spread_mm"], "mm")} (median std between actions)')
    print(f'  prediction error mean: tactile {fmt(s["tactile_error_mean_mm"], "mm")}, '
          f'wrench {fmt(s["wrench_error_mean_n"], "N")}')
    print(f'  grasp pose prediction RMS: {fmt(s["grasp_error_rms_mm"], "mm")}, '
          f'{fmt(s["grasp_error_rms_deg"], "deg")} (robot action model alone: '
          f'{fmt(s["robot_action_grasp_error_rms_mm"], "mm")}, '
          f'{fmt(s["robot_action_grasp_error_rms_deg"], "deg")})')
    print(f'  controller step median: {fmt(s["controller_step_median_ms"], "ms")}')
    print(f'  {report["duration_s"]:.1f} s of bag in {report["replay_s"]:.1f} s: '
          f'{report["speed_vs_real_time"]:.1f}x real time')


if __name__ == '__main__':
    raise SystemExit(main())
