"""Write docs/nodes.md, every node's ROS parameters, from the nodes' own declarations.

`python docs/nodes.py` rewrites the file; `--check` exits 1 when it is out of date (a test
runs that, so the table cannot drift from the code).
"""

import argparse
import importlib
import math
from pathlib import Path
import sys

# the largest ROS integer: a bound that only says 'any non-negative value'
INT64_MAX = 2 ** 63 - 1
OUT = Path(__file__).with_name('nodes.md')
# (executable, package, module): every node executable that declares ROS parameters
NODES = (
    ('deformation', 'bubble_perception', 'bubble_perception.deformation_node'),
    ('pose_estimator', 'bubble_perception', 'bubble_perception.pose_estimator_node'),
    ('controller', 'bubble_mppi', 'bubble_mppi.controller_node'),
    ('arm_bridge', 'bubble_bringup', 'bubble_bringup.arm_bridge_node'),
    ('gripper_bridge', 'bubble_bringup', 'bubble_bringup.gripper_bridge_node'),
    ('calibrate_surface', 'bubble_bringup', 'bubble_bringup.calibrate_surface_node'),
    ('collector', 'bubble_dynamics', 'bubble_dynamics.collector_node'),
    ('sim_cell', 'bubble_sim', 'bubble_sim.sim_cell_node'),
    ('fault_injector', 'bubble_msgs_py', 'bubble_msgs_py.fault_injector_node'),
)
HEADER = """\
# Nodes' parameters

Written by `python docs/nodes.py` from each node's declarations (the `PARAMETERS` of its
module), which `--help` lists as well; a test checks that this file is current. Set a
parameter with `--ros-args -p NAME:=VALUE` (a double with a decimal point) or in the node's
file of `bubble_bringup/config/`. *Run time*: a value that may change while the node runs
(`ros2 param set`); the others are read at start-up and a change is refused. Topics and
services: [README.md](../README.md#nodes).
"""


def _value(value):
    if isinstance(value, str):
        return f"`'{value}'`"
    if isinstance(value, float) and math.isnan(value):
        return '`nan`'
    return f'`{value!r}`'


def _allowed(spec):
    if spec.choices is not None:
        return ', '.join(f'`{c}`' for c in spec.choices)
    if spec.pattern is not None:
        return f'`{spec.pattern}`'.replace('|', '\\|')
    if spec.bounds is None:
        return ''
    low, high = spec.bounds
    return f'>= {low!r}' if high == INT64_MAX else f'{low!r} to {high!r}'


def node_table(executable, package, module):
    """Return the Markdown section of one node: its first docstring line and its table."""
    node_module = importlib.import_module(module)
    lines = [f'## `{executable}` ({package})', '',
             node_module.__doc__.strip().split('\n')[0].split(': ', 1)[-1], '',
             '| parameter | default | values | run time | meaning |',
             '|---|---|---|---|---|']
    for spec in node_module.PARAMETERS:
        description = ' '.join(spec.description.split()).replace('|', '\\|')
        lines.append(f'| `{spec.name}` | {_value(spec.default)} | {_allowed(spec)} | '
                     f'{"" if spec.read_only else "yes"} | {description} |')
    return '\n'.join(lines) + '\n'


def render():
    """Return the whole of docs/nodes.md."""
    return '\n'.join([HEADER] + [node_table(*node) for node in NODES])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--check', action='store_true',
                        help='exit 1 when docs/nodes.md differs from the declarations')
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(f'{OUT} is out of date: run python docs/nodes.py', file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f'wrote {OUT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
