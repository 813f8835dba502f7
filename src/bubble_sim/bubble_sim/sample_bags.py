"""`make_sample_bags`: record the sample episodes of `bags/` from the simulated cell.

    make_sample_bags bags/           # or: make bags
    make_sample_bags --every-tool DIR   # one short pivoting episode per tool (accuracy)

Each episode runs the simulated cell offline, in simulated time, and records the cell's
contract (depth, camera_info and IR of both bubbles, wrench, grasp pose, width, tool
model, the commands sent) plus ground truth (/sim/tool_pose, /sim/tool_in_grasp, the
board camera) into a rosbag2 MCAP bag. Everything is seeded and stamped in simulated time
from a fixed epoch, so the same command on the same software versions and CPU rewrites
the bags byte for byte; on another CPU, torch's float kernels can differ in the last bits.

An episode of the style `cell` is recorded as `ros2 bag record --preset cell` would on a
real cell: the PicoFlexx drivers' topics and frames with distorted depth, the arm as /tf
(base_link -> tool0) and /tf_static, the wrench in the force sensor's frame, the fingers'
joint states, the commands, and no ground truth. With `markers`, the episode carries the
collector's markers too (one sequence of its actions), so that the dataset builder reads
it as a collection bag.
"""

import argparse
from pathlib import Path
import shutil
import sys

from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.bag import BagWriter
from bubble_msgs_py.bag.typestore import canonical_cdr, joint_state_cdr, tf_message_cdr
from bubble_msgs_py.calibration import calibration_path, load_arm_mounting
from bubble_msgs_py.drivers import camera_family
from bubble_msgs_py.markers import marker
from bubble_msgs_py.se3 import invert_transform
from bubble_sim import cell_messages
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.driver import DriverInterface
from bubble_sim.tools import TOOLS
import numpy as np
from rclpy.serialization import serialize_message
from std_msgs.msg import String

EPOCH_NS = 1_700_000_000_000_000_000
# membranes without the tool at the start, for the perception's reference (an episode's
# `empty_s` where it keeps only the ten pairs that the replay's reference takes)
EMPTY_S = 2.0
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
# A cell's bag: no ground truth, the drivers' arm and gripper topics, the cameras renamed
CELL_CAMERA = 'pico_flexx'
CELL_TOPICS = [contract.SENSOR_WRENCH, contract.GRIPPER_JOINT_STATES, contract.TF,
               contract.TF_STATIC, contract.TOOL_MODEL, contract.GRIPPER_WIDTH_CMD,
               contract.CARTESIAN_DELTA_CMD, *contract.DEPTH_IMAGE.values(),
               *contract.CAMERA_INFO.values()]
WORLD_FRAME = 'world'
CAMERA_SIDES = {topics[side].name: side for topics in (contract.DEPTH_IMAGE, contract.CAMERA_INFO)
                for side in contract.SIDES}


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
    # as recorded on a cell: the drivers' topics, distorted depth, /tf, no ground truth
    'cell_pivoting_marker_20': {'task': 'pivoting', 'tool': 'marker_20', 'seed': 3,
                                'split': 'train', 'actions': pivoting_actions(5, seed=13),
                                'style': 'cell', 'lens': 'plumb_bob', 'markers': True,
                                'ir': False, 'empty_s': 1.2},
}


def contract_twin(episode):
    """Return the same episode recorded on the contract's topics (with its ground truth).

    The same draws of the simulated cell's noise need the same renders: a cell episode
    has no IR images (`ir` False), nor has its twin.
    """
    return {**episode, 'style': 'contract'}


class EpisodeRecorder:
    """Writes the cell's messages, at their rates and at every settled state, into a bag.

    style: 'contract' (the contract's topics and ground truth) or 'cell' (as a cell
    records its drivers; see the module docstring). markers: write the collector's markers.
    ir: render and write the IR images (a cell's bag has none).
    """

    def __init__(self, cell, path, style='contract', markers=False, ir=True):
        self.cell, self.style, self.markers = cell, style, markers
        self.ir = ir and style != 'cell'
        self.writer = BagWriter(path, flush_period_s=1.0, clock=lambda: cell.time_ns / 1e9)
        self.names = {}  # contract topic: the name recorded
        if style == 'cell':
            family = camera_family(CELL_CAMERA)
            for side in contract.SIDES:
                self.names[contract.DEPTH_IMAGE[side].name] = family.depth[side]
                self.names[contract.CAMERA_INFO[side].name] = family.camera_info[side]
            self.frames = family.frames
            self.driver = DriverInterface(load_arm_mounting(calibration_path()))
        topics = CELL_TOPICS if style == 'cell' else TOPICS
        for topic in topics + ([contract.COLLECTOR_MARKER] if markers else []):
            self.writer.add_topic(self.names.get(topic.name, topic.name), topic.msg_type,
                                  [topic.qos])
        self.schedule = cell_messages.StreamSchedule()

    @property
    def stamp(self):
        return EPOCH_NS + self.cell.time_ns

    def write(self, messages):
        for topic, msg in messages:
            side = CAMERA_SIDES.get(topic.name)
            if self.style == 'cell' and side is not None:
                msg.header.frame_id = self.frames[side]
            data = (joint_state_cdr(msg) if topic is contract.GRIPPER_JOINT_STATES
                    else canonical_cdr(serialize_message(msg), topic.msg_type))
            self.writer.write(self.names.get(topic.name, topic.name), self.stamp, data)

    def mark(self, event, **fields):
        """Write a collector marker, a nanosecond after the messages it follows."""
        if self.markers:
            data = serialize_message(String(data=marker(event, **fields)))
            self.writer.write(contract.COLLECTOR_MARKER.name, self.stamp + 1,
                              canonical_cdr(data, contract.COLLECTOR_MARKER.msg_type))

    def state(self, observation):
        """Return the arm's and gripper's messages of an observation, in the bag's style."""
        if self.style != 'cell':  # the tip's truth is the closed loop's, not the bags'
            return [(topic, msg) for topic, msg in cell_messages.state_messages(
                observation, self.stamp) if topic is not contract.SIM_TOOL_TIP]
        return [(topic, msg) for topic, msg in cell_messages.driver_state_messages(
            observation, self.stamp, self.driver)
            if topic in (contract.SENSOR_WRENCH, contract.GRIPPER_JOINT_STATES)]

    def write_tf(self, observation):
        """Write the arm's moving tf edge, base_link -> tool0, from the flange pose."""
        flange = self.driver.flange_pose(observation.grasp_pose)
        self.writer.write(contract.TF.name, self.stamp, tf_message_cdr(
            [(contract.BASE_FRAME, contract.FLANGE_FRAME, flange, self.stamp)]))

    def write_tf_static(self):
        """Write the fixed edges a robot description gives: world -> base, flange -> sensor."""
        mounting = self.driver.mounting
        flange_to_sensor = mounting.flange_to_grasp @ invert_transform(mounting.sensor_to_grasp)
        self.writer.write(contract.TF_STATIC.name, self.stamp, tf_message_cdr(
            [(WORLD_FRAME, contract.BASE_FRAME, np.eye(4), self.stamp),
             (contract.FLANGE_FRAME, contract.FORCE_SENSOR_FRAME, flange_to_sensor,
              self.stamp)]))

    def record_streams(self, everything=False):
        """Write whatever is due now; with `everything`, a full observation regardless."""
        cell, now = self.cell, self.cell.time_ns
        if self.schedule.due('state', RATES['state'], now) or everything:
            observation = cell.observe()
            self.write(self.state(observation))
            if self.style == 'cell':
                self.write_tf(observation)
        depth_rate = RATES['depth'] if cell.tool_fed else RATES['empty_depth']
        if self.schedule.due('depth', depth_rate, now) or everything:
            frames = cell.render_depth()
            self.write(cell_messages.depth_messages(cell, frames, self.stamp))
            if self.ir and (self.schedule.due('ir', RATES['ir'], now) or everything):
                self.write(cell_messages.ir_messages(cell, frames, self.stamp))
            if not cell.tool_fed:
                self.mark('reference')

    def run(self, actions):
        """Record the episode: settled observation, action, motion, ..., final observation."""
        cell = self.cell
        self.write([cell_messages.model_message(cell, self.stamp)])
        if self.style == 'cell':
            self.write_tf_static()
        else:
            self.write([cell_messages.in_grasp_message(True)])
        self._record_board()
        self.record_streams(everything=True)  # the empty membranes, IR included (A.1)
        while not cell.tool_fed:  # empty membranes first: the reference for perception
            cell.step()
            self.record_streams()
        self.mark('sequence', sequence=0, kind='random', tool=cell.tool.tool_id)
        for step, action in enumerate(actions):
            self.record_streams(everything=True)  # the settled state s_t
            self.mark('observation', sequence=0, step=step)
            executed = cell.command(action)
            self.write(list(zip((contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD),
                                action_to_commands(executed, self.stamp))))
            self.mark('action', sequence=0, step=step, action=executed.tolist())
            in_grasp = cell.state.in_grasp
            cell.run_until_settled(on_step=lambda _: self.record_streams())
            if cell.state.in_grasp != in_grasp and self.style != 'cell':
                self.write([cell_messages.in_grasp_message(cell.state.in_grasp)])
        self.record_streams(everything=True)
        self.mark('observation', sequence=0, step=len(actions))
        self.mark('done')
        self._record_board()
        self.writer.close()

    def _record_board(self):
        if self.cell.config.task == 'drawing' and self.style != 'cell':
            self.write([cell_messages.board_message(self.cell, self.stamp)])


def record(out_dir, name, episode):
    """Record one episode into `out_dir/name` (replacing it); return its summary line."""
    path = Path(out_dir) / name
    if path.exists():
        shutil.rmtree(path)
    cell = SimulatedCell(CellConfig(task=episode['task'], tool_id=episode['tool'],
                                    tool_fed_at=episode.get('empty_s', EMPTY_S),
                                    distortion_model=episode.get('lens', '')),
                         seed=episode['seed'])
    recorder = EpisodeRecorder(cell, path, episode.get('style', 'contract'),
                               episode.get('markers', False), episode.get('ir', True))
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
