"""Check that the controller's rollout ranks pivoting actions as the simulated cell does.

    pivoting_cost_check [--goal 70] [--actions 300] [--method membrane] [--tool marker_20]
                        [--checkpoint PATH] [--predicted-pose readout] [--sources]
                        [--smoke]

From the settled start (the tool at 45 degrees in hand, straight grasp), draws random
actions (widths in the controller's band), simulates each from a copy of the cell for the
true tool angle after it, and scores the same actions with the controller's one-step
rollout (the method's dynamics -> predicted maps -> ICP -> cost, or its pose readout with
`--predicted-pose readout`, or the predicted tool pose of object_pose and jacobian).
Prints how well the predicted angles and turns follow the true ones, over every action and
over those that lift the grasp no more than a pressed closed loop does, and the true angles
reached by the ten actions each cost ranks best: the controller's orientation-only goal,
and the goal that also keeps the tool's position in hand as well. `--sources` separates the
ICP path's error: the cell's own next maps, wrench and grasp, then each predicted in turn.
`--checkpoint`: a checkpoint of one's own. `--smoke`: 12 actions (a check that it runs;
too few for the correlation to mean anything).
"""

import argparse
import copy
import math

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_dynamics.models import READOUT_KINDS, State
from bubble_dynamics.poses import tool_angles, transform_error
from bubble_experiments.report import turn_gain
from bubble_mppi.controller import (ControllerParams, MembraneController, PREDICTED_POSES,
                                    repeat_state)
from bubble_mppi.costs import make_goal, pressing_wrench
from bubble_msgs_py.contract import SIDES
from bubble_msgs_py.pose import tool_angle
from bubble_perception.pose_estimation import PoseEstimator
from bubble_perception.se3_torch import pose6_to_matrix, rotation_x
from bubble_perception.signature import MembraneSignature
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
import torch

PRESSED_LIFT = 0.002  # m: the actions that keep a pivoting tool pressed lift no more


class Spy:
    """A pivoting goal that keeps the predicted tool poses and wrenches it scores."""

    def __init__(self, goal):
        self.goal, self.tool, self.wrench, self.grasp = goal, None, None, None
        self.surface = goal.surface

    def cost(self, tool_pose, wrench, grasp_pose, current_tool_pose, points):
        self.tool, self.wrench, self.grasp = tool_pose.clone(), wrench.clone(), grasp_pose.clone()
        return self.goal.cost(tool_pose, wrench, grasp_pose, current_tool_pose, points)


def print_sources(controller, state, actions, reached, turn, start, pressed):
    """Print the turn error of each source of a predicted state's pose (see --sources).

    actions (A, 4); reached: per action the cell's (tactile (2, 20, 25), wrench (6,),
    T_base_grasp (4, 4)) after it; turn (A,) the true turns (deg); start the live estimate
    (deg); pressed (A,) the actions of a pressed closed loop.
    """
    model, count = controller.model, len(actions)
    as_batch = lambda values: torch.as_tensor(np.array(values), dtype=torch.float32)  # noqa
    maps, wrench, grasp = (as_batch([r[k] for r in reached]) for k in range(3))
    action = as_batch(actions)
    predicted = model.step(repeat_state(state, count), controller.z.expand(count, -1), action)
    predicted_wrench = controller.rollout_wrench(predicted.wrench, state)
    decoded = model.decode(State(None, None, predicted.embedding))
    autoencoded = model.autoencoder.decode(model.autoencoder.encode(maps))
    icp = {"the cell's next maps, wrench and grasp": (maps, wrench, grasp),
           'the same maps through the autoencoder': (autoencoded, wrench, grasp),
           "predicted maps, the cell's wrench and grasp": (decoded, wrench, grasp),
           "predicted maps and grasp, the cell's wrench": (
               decoded, wrench, pose6_to_matrix(predicted.grasp_pose)),
           'predicted maps, wrench and grasp (the controller)': (
               decoded, predicted_wrench, pose6_to_matrix(predicted.grasp_pose))}
    angles = {f'ICP of {name}': tool_angles(controller.observe_maps(
        state, *inputs[:1], action[:, 0], *inputs[1:])[0]) for name, inputs in icp.items()}
    if model.readout is not None:
        z = controller.z.expand(count, -1)
        for name, embedding, force in (("the cell's next maps", model.autoencoder.encode(maps),
                                        wrench),
                                       ('the predicted states', predicted.embedding,
                                        predicted_wrench)):
            angles[f'readout of {name}'] = math.radians(start) + model.read_turn(
                state, controller.z, State(force, None, embedding), z)
    print(f'{model.kind}: turn RMS error (deg) by the source of the pose, all actions | '
          f'those lifting {PRESSED_LIFT * 1e3:g} mm or less')
    for name, angle in angles.items():
        error = np.degrees(np.remainder(angle.numpy() - math.radians(start) + math.pi,
                                        2 * math.pi) - math.pi) - turn
        print(f'  {name:58s} {np.sqrt(np.mean(error ** 2)):6.2f} | '
              f'{np.sqrt(np.mean(error[pressed] ** 2)) if pressed.any() else math.nan:6.2f}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--goal', type=float, default=70.0, help='goal tool angle (deg)')
    parser.add_argument('--actions', type=int, default=300)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--method', default='membrane',
                        choices=('membrane', 'linear', 'object_pose', 'fixed', 'jacobian'))
    parser.add_argument('--tool', default='marker_20')
    parser.add_argument('--checkpoint', metavar='PATH',
                        help="the method's checkpoint instead of the shipped one")
    parser.add_argument('--icp-iterations', type=int, default=ControllerParams.icp_iterations,
                        help='ICP iterations for predicted states')
    parser.add_argument('--predicted-pose', choices=PREDICTED_POSES,
                        default=ControllerParams.predicted_pose,
                        help='membrane and linear models: ICP on predicted maps or the pose '
                        'readout')
    parser.add_argument('--sources', action='store_true',
                        help='membrane and linear models: the turn error of the ICP path on '
                        "the cell's own next maps, wrench and grasp, then with each of "
                        "them predicted (and of the pose readout on the cell's maps)")
    parser.add_argument('--smoke', action='store_true', help='12 actions (unless --actions)')
    if parser.parse_known_args(argv)[0].smoke:
        parser.set_defaults(actions=12)
    args = parser.parse_args(argv)
    torch.set_grad_enabled(False)
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id=args.tool,
                                    initial_angle=math.radians(45.0)), seed=args.seed)
    signature = MembraneSignature({s: cell.intrinsics for s in SIDES}, cell.calibration)
    empty = np.zeros((cell.intrinsics.height, cell.intrinsics.width))
    signature.set_reference({s: [cell.cameras[s].depth_image(empty, cell.rng)
                                 for _ in range(10)] for s in SIDES})
    points = cell.tool.model_points(2048)
    model, _ = load_checkpoint(args.checkpoint or shipped_checkpoint('pivoting', args.method),
                               kind=args.method, task='pivoting')
    goal = make_goal('pivoting', math.radians(args.goal))
    spy = Spy(goal)
    controller = MembraneController(model, points, cell.space, spy, signature,
                                    ControllerParams(num_samples=args.actions, horizon=1,
                                                     icp_iterations=args.icp_iterations,
                                                     predicted_pose=args.predicted_pose))
    cell.run_until_settled()
    frames = cell.render_depth()
    frame = signature.process({s: frames[s][0] for s in SIDES}, cell.state.width)
    observation = cell.observe()
    live = PoseEstimator(points, seed=args.seed).estimate(
        frame.imprint.points, frame.imprint.mask,
        torch.as_tensor(observation.wrench, dtype=torch.float32)[None],
        torch.as_tensor(observation.grasp_pose, dtype=torch.float32)[None])
    pose = live.transform[0].numpy()
    rng = np.random.default_rng(args.seed)
    actions, true, reached = [], [], []
    sources = args.sources and args.method in READOUT_KINDS
    for _ in range(args.actions):
        action = rng.uniform(cell.space.low, cell.space.high)
        action[0] = cell.state.width + rng.uniform(*ControllerParams.width_band)
        trial = copy.deepcopy(cell)
        trial.command(action)
        trial.run_until_settled()
        actions.append(action)
        true.append(math.degrees(trial.tool_angle))
        if sources:  # the state reached as the perception sees it
            frames = trial.render_depth()
            after = trial.observe()
            reached.append((signature.process({s: frames[s][0] for s in SIDES},
                                              trial.state.width).tactile,
                            after.wrench, after.grasp_pose))
    true = np.array(true)
    # one command sets up the controller's state as in the loop; then score every action
    controller.command(frame.tactile.numpy(), observation.wrench, observation.grasp_pose,
                       pose, observation.width)
    state = controller.observe(frame.tactile.numpy(), observation.wrench,
                               observation.grasp_pose, pose)
    controller.timings = dict.fromkeys(('dynamics_s', 'pose_estimation_s', 'cost_s'), 0.0)
    batch = torch.tensor(np.array(actions), dtype=torch.float32)[:, None]
    cost = controller.rollout_cost(state, batch).numpy()
    predicted = np.array([math.degrees(tool_angle(t.numpy())) for t in spy.tool])
    old_goal = spy.tool.clone()
    old_goal[:, :3, :3] = rotation_x(torch.tensor([math.radians(args.goal) + math.pi]))[0]
    old_goal[:, :3, 3] = torch.as_tensor(pose[:3, 3], dtype=torch.float32)
    normal = torch.as_tensor(goal.surface.normal, dtype=spy.grasp.dtype)
    wrench_goal = pressing_wrench(spy.grasp, goal.force, normal)  # the goal's wrench term
    old_cost = (transform_error(spy.tool, old_goal, controller.points)
                + goal.wrench_weight * ((spy.wrench - wrench_goal) ** 2).mean(-1)).numpy()
    print(f'start {math.degrees(cell.tool_angle):.1f} deg, goal {args.goal:.1f} deg, '
          f'{args.actions} random actions')
    start = math.degrees(tool_angle(pose))
    turn, predicted_turn = true - math.degrees(cell.tool_angle), predicted - start
    print(f'{args.method}: predicted against true angle after the action: correlation '
          f'{np.corrcoef(predicted, true)[0, 1]:.2f}, median error '
          f'{np.median(np.abs(predicted - true)):.2f} deg; turn (from the start), RMS error '
          f'{np.sqrt(np.mean((predicted_turn - turn) ** 2)):.2f} deg, gain k '
          f'{turn_gain(predicted_turn, turn):.2f}')
    pressed = np.array(actions)[:, 2] <= PRESSED_LIFT
    if pressed.any():  # the actions a pressed closed loop takes (the lift-off penalty)
        error = predicted_turn[pressed] - turn[pressed]
        print(f'{args.method}: of these, the {pressed.sum()} actions lifting the grasp '
              f'{PRESSED_LIFT * 1e3:g} mm or less: turn RMS error '
              f'{np.sqrt(np.mean(error ** 2)):.2f} deg, gain k '
              f'{turn_gain(predicted_turn[pressed], turn[pressed]):.2f}')
    if sources:
        print_sources(controller, state, np.array(actions), reached, turn, start, pressed)
    elif args.sources:
        print(f'--sources: {args.method} predicts no membranes; only '
              f'{" and ".join(READOUT_KINDS)} do')
    near = np.argsort(np.abs(true - args.goal))[:5]
    for name, values in (('orientation-only goal (ours)', cost),
                         ('goal keeping the position in hand', old_cost)):
        ranks = np.argsort(np.argsort(values))
        print(f'{name}: the ten best-ranked actions reach '
              f'{np.round(np.sort(true[np.argsort(values)[:10]]), 1).tolist()} deg; the five '
              f'actions nearest the goal rank {sorted((ranks[near] + 1).tolist())}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
