"""`make demo`: the closed loop against the simulated cell with the shipped checkpoint.

The simulated cell (pivoting, marker_20 fed at 45 degrees against the table), the
`deformation` and `pose_estimator` nodes and the MPPI `controller` (membrane dynamics)
run as separate processes over DDS; the controller pivots the tool toward the goal
angle, one action per settled observation. Each step prints the action, the estimated
and the true tool angle and the step's timings; the end prints the final error.

    python -m bubble_mppi.demo [--goal 10] [--steps 10] [--model membrane]
"""

import argparse
import sys

from bubble_mppi.closed_loop import run_closed_loop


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
    parser.add_argument('--goal', type=float, default=10.0, help='goal tool angle (deg)')
    parser.add_argument('--steps', type=int, default=10)
    parser.add_argument('--model', default='membrane')
    parser.add_argument('--tool', default='marker_20')
    args = parser.parse_args(argv)
    print(f'demo: pivoting {args.tool} from 45 deg to {args.goal:.0f} deg with the '
          f'{args.model} model, {args.steps} actions', flush=True)
    result = run_closed_loop('pivoting', args.tool, args.goal, args.steps, args.model,
                             on_step=print_step)
    if not result.steps:
        print('demo: the controller sent no action; its output:\n' + result.output[-3000:])
        return 1
    print(f'demo: true tool angle {result.start_angle:.1f} -> {result.final_angle:.1f} deg, '
          f'goal {args.goal:.1f} deg: final error {result.final_error:.1f} deg', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
