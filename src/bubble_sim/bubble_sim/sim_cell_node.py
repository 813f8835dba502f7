"""`sim_cell`: the simulated cell on the cell's contract.

Publishes what the real cell publishes (both bubbles' depth, camera_info and IR images,
the arm's wrench and grasp pose, the gripper's width, the tool model), plus ground truth
(/sim/tool_pose, /sim/tool_in_grasp), the board camera's image, /clock and /diagnostics;
executes /gripper/width_cmd and /arm/cartesian_delta_cmd within the task's action space.
std_srvs/Trigger `~/reset` puts the tool back in hand: the n-th reset starts from seed + n
(pivoting: a new random side, +-45 degrees), and the membranes are empty again for
`tool_fed_after` seconds, as when a user re-feeds the tool. Stamps keep increasing.

Time: the cell runs on simulated time, `real_time_factor` times faster than the wall clock,
published on /clock; stamps are simulated time from the node's start-up wall time, so at
the default factor 1 they read as wall time.
"""

import math
import time

from bubble_msgs_py import contract
from bubble_msgs_py.action import delta_to_motion, width_to_grasp_width
from bubble_msgs_py.action_space import TASKS
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, ERROR, InputHealth, OK
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import ParameterSpec, SEED_RANGE
from bubble_msgs_py.stamp import ns_to_time
from bubble_msgs_py.subscription import subscribe_decoded
from bubble_sim import cell_messages
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.tools import TOOLS
import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger


# The stream rates are read on every tick, so they may change at run time.
PARAMETERS = [
    ParameterSpec('task', 'pivoting', "'pivoting' (table) or 'drawing' (board)",
                  choices=TASKS),
    ParameterSpec('tool', 'marker_20', f'tool id, one of {sorted(TOOLS)}'),
    ParameterSpec('seed', 0, 'seeds the sensor noise and the random start', SEED_RANGE),
    ParameterSpec('initial_angle_deg', math.nan,
                  'tool angle in hand at the start; NaN: the task default'),
    ParameterSpec('initial_grasp_angle_deg', 0.0,
                  'the grasp turned about its axis at the start: the tool meets the table at '
                  'this plus its angle in hand', (-180.0, 180.0)),
    ParameterSpec('tool_fed_after', 0.0,
                  'simulated seconds of empty membranes before the tool is fed (time for '
                  'perception to capture its reference)', (0.0, 60.0)),
    ParameterSpec('depth_rate', 30.0, 'depth and camera_info frames per simulated second',
                  (1.0, 30.0), read_only=False),
    ParameterSpec('state_rate', 100.0, 'wrench, grasp pose, width and ground truth (Hz)',
                  (1.0, 200.0), read_only=False),
    ParameterSpec('ir_rate', 5.0, 'infrared dot images (Hz; 0 is off)', (0.0, 30.0),
                  read_only=False),
    ParameterSpec('board_rate', 1.0, 'board camera images (Hz; 0 is off)', (0.0, 10.0),
                  read_only=False),
    ParameterSpec('real_time_factor', 1.0, 'simulated seconds per wall-clock second',
                  (0.1, 20.0)),
]


class SimCellNode(Node):
    """Steps the `SimulatedCell` on a timer and speaks the contract."""

    def __init__(self):
        super().__init__('sim_cell')
        value = self._value = declare_parameters(self, PARAMETERS)
        task, tool, angle = value('task'), value('tool'), value('initial_angle_deg')
        try:
            self.cell = SimulatedCell(CellConfig(
                task=task, tool_id=tool,
                initial_angle=None if math.isnan(angle) else math.radians(angle),
                initial_grasp_angle=math.radians(value('initial_grasp_angle_deg')),
                tool_fed_at=value('tool_fed_after')), seed=value('seed'))
        except (KeyError, ValueError) as err:
            raise StartupError(str(err).strip('"')) from None
        self._epoch_ns = time.time_ns()
        self._seed, self._resets = value('seed'), 0
        self._health = InputHealth()
        self._timings = {'step_ms': 0.0, 'render_ms': 0.0}
        self._published = {'state': 0, 'depth': 0}  # message sets, for loss figures
        self._schedule = cell_messages.StreamSchedule()
        self._make_publishers()
        subscribe_decoded(self, contract.GRIPPER_WIDTH_CMD, self._on_width, self._health)
        subscribe_decoded(self, contract.CARTESIAN_DELTA_CMD, self._on_delta, self._health)
        self.create_service(Trigger, '~/reset', self._on_reset)
        rtf = value('real_time_factor')
        self.create_timer(self.cell.config.physics_dt / rtf, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self._publish_latched()
        self.get_logger().info(f'simulated cell: task {task}, tool {tool}, '
                               f'angle {math.degrees(self.cell.tool_angle):.1f} deg')

    def _make_publishers(self):
        topics = [contract.WRENCH, contract.GRASP_POSE, contract.GRIPPER_WIDTH,
                  contract.SIM_TOOL_POSE, contract.SIM_TOOL_IN_GRASP, contract.TOOL_MODEL,
                  contract.SIM_BOARD_IMAGE, contract.CLOCK, contract.DIAGNOSTICS]
        for per_side in (contract.DEPTH_IMAGE, contract.CAMERA_INFO, contract.IR_IMAGE):
            topics.extend(per_side.values())
        self._pub = contract_publishers(self, topics)

    def _publish(self, messages):
        for topic, msg in messages:
            self._pub[topic.name].publish(msg)

    @property
    def stamp_ns(self):
        return self._epoch_ns + self.cell.time_ns

    def _due(self, stream):
        return self._schedule.due(stream, self._value(f'{stream}_rate'), self.cell.time_ns)

    def _tick(self):
        start = time.perf_counter()
        self.cell.step()
        self._timings['step_ms'] = (time.perf_counter() - start) * 1e3
        stamp = self.stamp_ns
        self._publish([(contract.CLOCK, Clock(clock=ns_to_time(stamp)))])
        if self._due('state'):
            observation = self.cell.observe()
            self._publish(cell_messages.state_messages(observation, stamp))
            self._published['state'] += 1
            if observation.in_grasp != self._last_in_grasp:
                self._publish([cell_messages.in_grasp_message(observation.in_grasp)])
                if not observation.in_grasp and self.cell.tool_fed:
                    self.get_logger().error(
                        f'the tool left the grasp: {self.cell.state.loss_reason}')
                self._last_in_grasp = observation.in_grasp
        if self._due('depth'):
            start = time.perf_counter()
            frames = self.cell.render_depth()
            self._timings['render_ms'] = (time.perf_counter() - start) * 1e3
            self._publish(cell_messages.depth_messages(self.cell, frames, stamp))
            self._published['depth'] += 1
            if self._due('ir'):
                self._publish(cell_messages.ir_messages(self.cell, frames, stamp))
        if self._due('board'):
            self._publish([cell_messages.board_message(self.cell, stamp)])

    def _publish_latched(self):
        # in the grasp as observed: not before the tool is fed (it would flap to False)
        self._last_in_grasp = bool(self.cell.state.in_grasp and self.cell.tool_fed)
        self._publish([cell_messages.in_grasp_message(self._last_in_grasp),
                       cell_messages.model_message(self.cell, self.stamp_ns)])

    def _reject(self, cause, err):
        self._health.drop(self.get_logger(), cause, err)

    def _on_width(self, msg):
        try:
            width = width_to_grasp_width(msg)
        except ContractError as err:
            return self._reject('bad width command', err)
        low, high = self.cell.space.low[0], self.cell.space.high[0]
        if not low <= width <= high and self._health.report('width command clamped'):
            self.get_logger().warning(f'width {width:.4f} m clamped to [{low}, {high}]')
        self.cell.command_width(width)

    def _on_delta(self, msg):
        try:
            motion = delta_to_motion(msg)
        except ContractError as err:
            return self._reject('bad cartesian delta', err)
        low, high = self.cell.space.low[1:], self.cell.space.high[1:]
        outside = (motion < low - 1e-9) | (motion > high + 1e-9)  # not the bound's rounding
        if np.any(outside) and self._health.report('delta clamped'):
            self.get_logger().warning(f'delta {np.round(motion, 4).tolist()} clamped to the '
                                      f'{self.cell.space.name} action space')
        self.cell.command_delta(motion)

    def _on_reset(self, request, response):
        # stamps run on: the cell's clock restarts at 0, the epoch takes up the time so far
        self._epoch_ns += self.cell.time_ns
        self._resets += 1
        self.cell.reset(seed=self._seed + self._resets)
        self._schedule.clear()
        self._publish_latched()
        response.success = True
        response.message = (f'tool {self.cell.tool.tool_id} back in hand at '
                            f'{math.degrees(self.cell.tool_angle):.1f} deg')
        return response

    def _publish_diagnostics(self):
        state = self.cell.state
        level = OK if state.in_grasp else ERROR
        message = 'running' if state.in_grasp else f'tool left the grasp: {state.loss_reason}'
        values = {'sim_time_s': self.cell.time_ns / 1e9, 'settled': self.cell.settled,
                  'tool': self.cell.tool.tool_id, **self._timings,
                  **{f'published {k}': n for k, n in self._published.items()},
                  **self._health.values()}
        self._publish([(contract.DIAGNOSTICS, diagnostic_array(
            [diagnostic_status('sim_cell', level, message, values, 'simulated cell')],
            self.stamp_ns))])


def main(argv=None):
    parse_node_args('sim_cell', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(SimCellNode, argv)


if __name__ == '__main__':
    raise SystemExit(main())
