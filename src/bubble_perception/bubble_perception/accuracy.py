"""`perception_accuracy`: pose-estimation error against ground truth, per tool.

    perception_accuracy bags/pivoting_marker_20 bags/drawing_marker_15 /tmp/episodes/*

Replays bags recorded from the simulated cell (they carry /sim/tool_pose) through the
perception pipeline and prints, per tool, the median and 90th percentile of the tool-angle
error (degrees: the in-hand angle, the paper's pivoting metric) and of the position error
(mm: distance between estimated and true tool origins), against the aims in `AIMS`.
A bag recorded on a cell (`--camera`, `--remap`, `--calibration`, as `replay`'s) has no
ground truth: the report says so and counts the estimates the bag gave.
"""

import argparse
from collections import defaultdict
from pathlib import Path
import sys

from bubble_msgs_py.bag import BagError, CellBag, CellBagSettings
from bubble_msgs_py.bag.cell_bag import add_arguments, settings_from_arguments
from bubble_msgs_py.pose import tool_angle
from bubble_perception.bag_replay import replay
import numpy as np

AIMS = {'train': (2.0, 0.002), 'unseen': (3.0, 0.003)}  # median angle (deg), position (m)


def pose_errors(estimate, truth):
    """Return (angle error deg, position error m) of T_grasp_tool estimate vs truth (4, 4)."""
    difference = np.degrees(tool_angle(estimate) - tool_angle(truth))
    angle = abs((difference + 180.0) % 360.0 - 180.0)
    return angle, float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]))


def bag_tool(reader):
    """Return (tool id, split) from an open bag's custom data ('unknown', 'train' if absent)."""
    custom = reader.custom_data
    return custom.get('tool', 'unknown'), custom.get('split', 'train')


def evaluate(paths, settings=CellBagSettings()):
    """Return {tool: {'split', 'angle': [deg], 'position': [m], 'estimates'}} over the bags.

    `estimates`: the valid pose estimates, with ground truth or not.
    """
    results = defaultdict(lambda: {'angle': [], 'position': [], 'estimates': 0})
    for path in map(Path, paths):
        with CellBag(path, settings) as bag:
            tool, split = bag_tool(bag)
            entry = results[tool]
            entry['split'] = split
            for step in replay(bag):
                if not bool(step.estimate.valid[0]):
                    continue
                entry['estimates'] += 1
                if step.truth is None:
                    continue
                angle, position = pose_errors(
                    step.estimate.transform[0].numpy().astype(float), step.truth)
                entry['angle'].append(angle)
                entry['position'].append(position)
    return dict(results)


def report(results):
    """Return the report's lines."""
    lines = [f'{"tool":16s} {"split":7s} {"n":>5s} {"angle med":>10s} {"p90":>7s} '
             f'{"pos med":>8s} {"p90":>7s}  aim (median)']
    for tool, entry in sorted(results.items()):
        if not entry['angle']:
            lines.append(f'{tool:16s} no ground truth in the bag(s) (no /sim/tool_pose): '
                         f'{entry["estimates"]} pose estimates, no error measured')
            continue
        angle, position = np.array(entry['angle']), np.array(entry['position']) * 1e3
        aim_angle, aim_position = AIMS.get(entry['split'], AIMS['train'])
        met = np.median(angle) <= aim_angle and np.median(position) <= aim_position * 1e3
        lines.append(
            f'{tool:16s} {entry["split"]:7s} {len(angle):5d} {np.median(angle):8.2f} deg '
            f'{np.percentile(angle, 90):5.2f}  {np.median(position):6.2f} mm '
            f'{np.percentile(position, 90):5.2f}  <= {aim_angle:.0f} deg, '
            f'{aim_position * 1e3:.0f} mm: {"met" if met else "NOT met"}')
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(prog='perception_accuracy',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('bags', nargs='+', help='bags recorded from the simulated cell')
    add_arguments(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        results = evaluate(args.bags, settings_from_arguments(args))
    except (BagError, ValueError) as err:
        print(f'error: {err}')
        return 1
    print('\n'.join(report(results)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
