"""`make_sample_bags`: record the sample episodes of `bags/` from the simulated cell.

    make_sample_bags bags/           # or: make bags
    make_sample_bags --every-tool DIR   # one short pivoting episode per tool (accuracy)

Each episode runs the simulated cell offline, in simulated time, and records the cell's
contract (depth, camera_info and IR of both bubbles, wrench, grasp pose, width, tool
model, the commands sent) plus ground truth (/sim/tool_pose, /sim/tool_in_grasp, the
board camera) into a rosbag2 MCAP bag. Everything is seeded and stamped in simulated time
from a fixed epoch, so the same command on the same software versions rewrites the bags
byte for byte.
"""

import argparse
from pathlib import Path
import shutil
import sys

from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.bag import BagWriter
from bubble_msgs_py.bag.typestore import canonical_cdr
from bubble_sim import cell_messages
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.tools import TOOLS
import numpy as np
from rclpy.serialization import serialize_message

EPOCH_NS = 1_700_000_000_000_000_000
EMPTY_S = 2.0  # membranes without the tool at the start, for the perception's reference
# Streams recorded at these rates (Hz of simulated time), and in full at every settled
# state: enough for replay and perception tests, small enough for git. IR images come at
# settled states only, the board camera at the start and the end of a drawing episode;
# during the first EMPTY_S, before the tool is fed, depth comes at 10 Hz (the reference).
RATES = {'state': 20.0, 'depth': 3.0, 'ir': 0.0, 'empty_depth': 10.0}
TOPICS = [contract.WRENCH, contract.GRASP_POSE, contract.GRIPPER_WIDTH, contract.SIM_TOOL_POSE,
          contract.SIM_TOOL_IN_GRASP, contract.TOOL_MODEL, contract.SIM_BOARD_IMAGE,
          contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD,
          *contract.DEPTH_IMAGE.values(), *contract.CAMERA_INFO.values(),
          *contract.IR_IMAGE.values()]


def pivoting_actions(count, seed, thickness=0.020):
    """Return `count` random pivoting actions (m, m, m, rad) that keep the tool on the table.

    The grasp squeezes each membrane by 4 to 5.5 mm of the tool's `thickness`.
    """
    rng = np.random.default_rng(seed)
    return [np.array([rng.uniform(thickness - 0.011, thickness - 0.008),
                      rng.uniform(-0.02, 0.02), rng.uniform(-0.008, 0.003),
                      rng.uniform(-0.08, 0.08)])
            for _ in range(count)]


def drawing_actions(count):
    """Return `count` actions drawing along +y: press the nib once, then drag it."""
    return [np.array([0.005, 0.015, -0.003 if i == 0 else 0.0, 0.0]) for i in range(count)]


def every_tool_episodes(actions=6):
    """Return one short pivoting episode per tool of the library, for accuracy reports."""
    return {f'pivoting_{tool_id}': {
        'task': 'pivoting', 'tool': tool_id, 'seed': 100 + i, 'split': TOOLS[tool_id].split,
        'actions': pivoting_actions(actions, 200 + i, TOOLS[tool_id].grip_thickness)}
        for i, tool_id in enumerate(sorted(TOOLS))}


EPISODES = {
    'pivoting_marker_20': {'task': 'pivoting', 'tool': 'marker_20', 'seed': 1,
                           'split': 'train', 'actions': pivoting_actions(10, seed=11)},
    'drawing_marker_15': {'task': 'drawing', 'tool': 'marker_15', 'seed': 2, 'split': 'train',
                          'actions': drawing_actions(10)},
}


class EpisodeRecorder:
    """Writes the cell's messages, at their rates and at every settled state, into a bag."""

    def __init__(self, cell, path):
        self.cell = cell
        self.writer = BagWriter(path, flush_period_s=1.0, clock=lambda: cell.time_ns / 1e9)
        for topic in TOPICS:
            self.writer.add_topic(topic.name, topic.msg_type, [topic.qos])
        self.schedule = cell_messages.StreamSchedule()

    @property
    def stamp(self):
        return EPOCH_NS + self.cell.time_ns

    def write(self, messages):
        for topic, msg in messages:
            data = canonical_cdr(serialize_message(msg), topic.msg_type)
            self.writer.write(topic.name, self.stamp, data)

    def record_streams(self, everything=False):
        """Write whatever is due now; with `everything`, a full observation regardless."""
        cell, now = self.cell, self.cell.time_ns
        if self.schedule.due('state', RATES['state'], now) or everything:
            self.write(cell_messages.state_messages(cell.observe(), self.stamp))
        depth_rate = RATES['depth'] if cell.tool_fed else RATES['empty_depth']
        if self.schedule.due('depth', depth_rate, now) or everything:
            frames = cell.render_depth()
            self.write(cell_messages.depth_messages(cell, frames, self.stamp))
            if self.schedule.due('ir', RATES['ir'], now) or everything:
                self.write(cell_messages.ir_messages(cell, frames, self.stamp))

    def run(self, actions):
        """Record the episode: settled observation, action, motion, ..., final observation."""
        cell = self.cell
        self.write([cell_messages.model_message(cell, self.stamp),
                    cell_messages.in_grasp_message(True)])
        self._record_board()
        self.record_streams(everything=True)  # the empty membranes, IR included (A.1)
        while not cell.tool_fed:  # empty membranes first: the reference for perception
            cell.step()
            self.record_streams()
        for action in actions:
            self.record_streams(everything=True)  # the settled state s_t
            executed = cell.command(action)
            self.write(list(zip((contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD),
                                action_to_commands(executed, self.stamp))))
            in_grasp = cell.state.in_grasp
            cell.run_until_settled(on_step=lambda _: self.record_streams())
            if cell.state.in_grasp != in_grasp:
                self.write([cell_messages.in_grasp_message(cell.state.in_grasp)])
        self.record_streams(everything=True)
        self._record_board()
        self.writer.close()

    def _record_board(self):
        if self.cell.config.task == 'drawing':
            self.write([cell_messages.board_message(self.cell, self.stamp)])


def record(out_dir, name, episode):
    """Record one episode into `out_dir/name` (replacing it); return its summary line."""
    path = Path(out_dir) / name
    if path.exists():
        shutil.rmtree(path)
    cell = SimulatedCell(CellConfig(task=episode['task'], tool_id=episode['tool'],
                                    tool_fed_at=EMPTY_S), seed=episode['seed'])
    recorder = EpisodeRecorder(cell, path)
    for key in ('task', 'tool', 'seed', 'split'):
        recorder.writer.set_custom_data(key, episode[key])
    recorder.writer.set_custom_data('actions', len(episode['actions']))
    recorder.run(episode['actions'])
    size = sum(f.stat().st_size for f in path.iterdir())
    return (f'{name}: {episode["task"]}, tool {episode["tool"]}, {len(episode["actions"])} '
            f'actions, {cell.time_ns / 1e9:.1f} s, {recorder.writer.message_count} messages, '
            f'{size / 1e6:.1f} MB, tool in grasp at the end: {cell.state.in_grasp}')


def main(argv=None):
    parser = argparse.ArgumentParser(prog='make_sample_bags', description=__doc__.split('\n')[0])
    parser.add_argument('out_dir', nargs='?', default='bags')
    parser.add_argument('--only', choices=sorted(EPISODES), default=None)
    parser.add_argument('--every-tool', action='store_true',
                        help='record one short pivoting episode per tool instead')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    Path(args.out_dir).mkdir(parents=True, exist_ok=True)
    episodes = every_tool_episodes() if args.every_tool else EPISODES
    for name, episode in episodes.items():
        if args.only in (None, name):
            print(record(args.out_dir, name, episode), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
