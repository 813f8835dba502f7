"""`make demo`: the closed loop against the simulated cell with the shipped checkpoint.

The simulated cell (pivoting: marker_20 fed at 20 degrees in hand, the grasp turned so
that it meets the table at 45 degrees toward the goal, as appendix B.3 starts), the
`deformation` and `pose_estimator` nodes and the MPPI `controller` (membrane dynamics)
run as separate processes over DDS; the controller pivots the tool toward the goal
angle, one action per settled observation, until it holds at the goal (its estimate within
`goal_tolerance_deg`) or has sent `--steps` actions. Each step prints the action, the
estimated and the true tool angle and the step's timings; the end prints why the
controller held, if it did, and the final error.

    bubble_demo [--feed 20] [--goal 70] [--steps 10] [--model membrane]
                [--interface contract|driver] [--arm-backend pose|twist]
                [--table-height M] [--base-yaw-deg D] [--smoke]

`--interface driver`: the simulated cell speaks the real drivers' interfaces and the arm
and gripper bridges stand in between, as on the cell (`--arm-backend`: their arm command).

`--table-height` and `--base-yaw-deg`: where the simulated cell's table and grasp plane lie
in base_link (`bubble_sim.placement`); every node takes the calibration written for it.

`--smoke`: 2 actions (unless --steps), a check that the loop runs end to end.
"""

import argparse
import sys

from bubble_bringup.arm_bridge_node import BACKENDS
from bubble_experiments.closed_loop import INTERFACES, run_closed_loop


def print_step(record, watcher):
    action = ', '.join(f'{a:+.4f}' for a in record['action'])
    true = record['true_angle_deg_before']
    print(f'demo: step {record["step"]:2d}: action ({action}) | angle estimated '
          f'{record["estimated_angle_deg"]:6.1f}, true {true:6.1f} deg | dynamics '
          f'{record.get("dynamics_ms", 0):.1f} ms, pose estimation '
          f'{record.get("pose_estimation_ms", 0):.0f} ms, cost {record.get("cost_ms", 0):.1f}'
          f' ms, total {record.get("total_ms", 0):.0f} ms', flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--feed', type=float, default=20.0,
                        help='tool angle in hand at the start (deg)')
    parser.add_argument('--goal', type=float, default=70.0, help='goal tool angle (deg)')
    parser.add_argument('--steps', type=int, default=10)
    parser.add_argument('--model', default='membrane')
    parser.add_argument('--tool', default='marker_20')
    parser.add_argument('--interface', default='contract', choices=INTERFACES,
                        help='driver: through arm_bridge and gripper_bridge')
    parser.add_argument('--arm-backend', default='pose', choices=BACKENDS)
    parser.add_argument('--table-height', type=float, default=0.0, metavar='M',
                        help="the table top's z in base_link (m; default %(default)s)")
    parser.add_argument('--base-yaw-deg', type=float, default=0.0, metavar='D',
                        help='the base turned about z against the grasp plane (deg; default '
                             '%(default)s)')
    parser.add_argument('--smoke', action='store_true', help='2 actions (unless --steps)')
    if parser.parse_known_args(argv)[0].smoke:
        parser.set_defaults(steps=2)
    args = parser.parse_args(argv)
    print(f'demo: pivoting {args.tool} from {args.feed:.0f} deg to {args.goal:.0f} deg with '
          f'the {args.model} model, {args.steps} actions, {args.interface} interface, the '
          f'table top at z {args.table_height:g} m of base_link, the base turned '
          f'{args.base_yaw_deg:g} deg', flush=True)
    result = run_closed_loop('pivoting', args.tool, args.goal, args.steps, args.model,
                             initial_angle_deg=args.feed, on_step=print_step,
                             interface=args.interface, arm_backend=args.arm_backend,
                             table_height=args.table_height, base_yaw_deg=args.base_yaw_deg)
    if not result.steps:
        print('demo: the controller sent no action; its output:\n' + result.output[-3000:])
        return 1
    if result.hold:
        print(f'demo: the controller holds after {len(result.steps)} actions, {result.hold}')
    print(f'demo: true tool angle {result.start_angle:.1f} -> {result.final_angle:.1f} deg, '
          f'goal {args.goal:.1f} deg: final error {result.final_error:.1f} deg', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
