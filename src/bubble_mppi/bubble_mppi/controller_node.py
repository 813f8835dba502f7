"""`controller`: the MPPI controller of the paper on the cell's contract.

    ros2 run bubble_mppi controller --ros-args --params-file controller.yaml
    controller --ros-args -p task:=pivoting -p goal_angle_deg:=20.0      (off the cell)

Inputs: the tactile signature, wrench, grasp pose, width and tool pose estimate of the
perception nodes and the arm, the tool model, the deformation node's reference depth and
camera_info (to turn predicted tactile maps into imprints), and /controller/goal (pivoting
reads its angle; the `goal_angle_deg` parameter until one arrives). Outputs
/gripper/width_cmd and /arm/cartesian_delta_cmd, /diagnostics with the stage timings of
the paper's table 4, and per action a JSON record on /controller/step: the action, the
estimated tool angle it started from, the angle the model predicts after it
(`predicted_angle_deg`, the MPPI methods; MembraneController.predicted_angle) and the
timings.

A managed node: it starts unconfigured and commands only while active. `configure` loads
the model, the calibration and the episode (failing with one line when something is
missing), `activate` starts commanding, `deactivate` holds, `cleanup` forgets what configure
loaded (`ros2 lifecycle set /controller configure`, then `activate`). Inputs are received and
/diagnostics published in every state; `autostart` configures and activates at start-up.

Modes: `blocking` (default, as on the real cell): one action per settled observation, i.e.
after each command it waits until grasp pose, width and wrench are still and a tactile
signature and a tool pose estimate newer than that arrive; `periodic`: one action every
1/`rate` seconds. No motion while any input it needs is older than `max_input_age` (by
arrival time); every command is clamped to the task's action space and a non-finite one
is never sent. Pivoting holds, sending nothing and saying why on /diagnostics, while the
estimated tool angle is within `goal_tolerance_deg` of the goal (bubble_mppi.goal_hold).
With `episode_file` set, a restarted controller goes on with the episode
(goal and width band) instead of starting a new one.
"""

from dataclasses import dataclass, field
import json
import math
import os
import time

from bubble_dynamics.checkpoint import CheckpointError, load_checkpoint, shipped_checkpoint
from bubble_dynamics.collection import SettleDetector
from bubble_mppi.controller import ControllerParams, MembraneController, reads_out
from bubble_mppi.costs import (DRAWING_PRESS_FORCE, LIFT_OFF_WEIGHT, make_goal,
                               PIVOTING_PRESS_FORCE)
from bubble_mppi.goal_hold import DEFAULT_TOLERANCE_DEG, goal_hold
from bubble_mppi.pseudo_random import PseudoRandomPolicy
from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.action_space import (action_space, DEFAULT_ALPHA_IMPEDANCE_M,
                                         DEFAULT_D_ENV_M, TASKS)
from bubble_msgs_py.calibration import calibration_path, CalibrationError, load_calibration
from bubble_msgs_py.cell_limits import load_surface, load_task_frame
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, InputHealth, OK, WARN
from bubble_msgs_py.lifecycle import AUTOSTART, ManagedNode, spin_managed
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import (dataclass_from_parameters, dataclass_parameters,
                                       DEVICE_DESCRIPTION, DEVICE_PATTERN, parameter)
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import StampGuard, time_to_ns
from bubble_msgs_py.subscription import subscribe_decoded
from bubble_perception.device import describe_device, resolve_device
from bubble_perception.signature import MembraneSignature
import numpy as np
from std_msgs.msg import String

MODELS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian', 'pseudo_random')


@dataclass(frozen=True)
class ControllerNodeSettings:
    """The controller node's ROS parameters that the core (`ControllerParams`) does not take.

    Read once at start-up, but `max_steps`, which is checked before every action.
    """

    task: str = field(default='pivoting', metadata=parameter("'pivoting' or 'drawing'",
                                                             choices=TASKS))
    model: str = field(default='membrane', metadata=parameter(f'one of {MODELS}',
                                                              choices=MODELS))
    checkpoint: str = field(default='', metadata=parameter(
        'model checkpoint (.pt); empty: the shipped <task>_<model>.pt'))
    d_env: float = field(default=DEFAULT_D_ENV_M, metadata=parameter(
        'pivoting action space: the most one action moves toward the table (m)', (0.0, 0.1)))
    alpha_impedance: float = field(default=DEFAULT_ALPHA_IMPEDANCE_M, metadata=parameter(
        'drawing action space: the most one action lifts (m)', (0.0, 0.1)))
    goal_angle_deg: float = field(default=0.0, metadata=parameter(
        'pivoting: goal tool angle in hand (deg) until /controller/goal', (-180.0, 180.0)))
    pivoting_press_force: float = field(default=PIVOTING_PRESS_FORCE, metadata=parameter(
        "pivoting: the goal wrench's force from the table (N; 0: a goal wrench of zero)",
        (0.0, 100.0)))
    drawing_press_force: float = field(default=DRAWING_PRESS_FORCE, metadata=parameter(
        "drawing: the goal wrench's force from the board (N)", (0.0, 100.0)))
    lift_weight: float = field(default=LIFT_OFF_WEIGHT, metadata=parameter(
        'the lift-off penalty per m^2 of predicted lift (0: none)', (0.0, 1e9)))
    goal_tolerance_deg: float = field(default=DEFAULT_TOLERANCE_DEG, metadata=parameter(
        'pivoting: hold, sending nothing, while the estimated tool angle is within this of '
        'the goal (deg; 0: never hold)', (0.0, 180.0)))
    device: str = field(default='auto', metadata=parameter(DEVICE_DESCRIPTION,
                                                           pattern=DEVICE_PATTERN))
    mode: str = field(default='blocking', metadata=parameter(
        "'blocking' (one action per settled observation) or 'periodic'",
        choices=('blocking', 'periodic')))
    rate: float = field(default=10.0, metadata=parameter(
        'periodic mode: actions per second', (0.01, 1000.0)))
    max_input_age: float = field(default=1.0, metadata=parameter(
        'seconds; no motion while an input is older', (0.0, 3600.0)))
    max_steps: int = field(default=0, metadata=parameter(
        'stop commanding after this many actions (0: never)', (0, 2 ** 63 - 1),
        read_only=False))
    calibration_file: str = field(default='', metadata=parameter(
        "calibration YAML: the cameras' extrinsics and the surface (the table or board of "
        'the costs); empty: the shipped one'))
    episode_file: str = field(default='', metadata=parameter(
        "where to keep the episode's goal and width-band anchor, so that a restarted "
        'controller goes on with it (.json); empty: a restart starts a new episode'))


# every parameter of the node, declared in this order; bubble_bringup/config/controller.yaml
# lists them
PARAMETERS = ([AUTOSTART] + dataclass_parameters(ControllerNodeSettings)
              + dataclass_parameters(ControllerParams))
INPUTS = {'tactile': contract.TACTILE, 'wrench': contract.WRENCH,
          'grasp_pose': contract.GRASP_POSE, 'width': contract.GRIPPER_WIDTH,
          'tool_pose': contract.TOOL_POSE}


class ControllerNode(ManagedNode):
    """Subscribes to the contract, runs `MembraneController`, publishes the commands.

    Parameters are declared and inputs subscribed at construction, so that a node waiting
    to be configured already shows its parameters and an activated one can act at once;
    what the parameters point to (model, calibration, episode) is loaded by `configure`.
    """

    COMMANDS = (contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD)

    def __init__(self):
        super().__init__('controller')
        self.param = declare_parameters(self, PARAMETERS)
        self.task, self.kind = self.param('task'), self.param('model')
        self.goal_angle = math.radians(self.param('goal_angle_deg'))
        try:  # at start-up: a missing GPU is one line now, not a failed configure later
            self.device = resolve_device(self.param('device'))
        except ValueError as err:
            raise StartupError(f'bad parameter: {err}') from None
        self.get_logger().info(f'torch device: {describe_device(self.device)} '
                               f'(device {self.param("device")!r})')
        self.episode_file = self.param('episode_file')
        self.health = InputHealth()
        self.latest, self.arrival = {}, {}
        # stamped inputs: only the newest message is used (a late or reordered one is
        # not), and a clock that jumps back is followed; arrival times judge staleness
        self.stamp_guards = {key: StampGuard(self.param('max_input_age') * 1e9)
                             for key in INPUTS if key != 'width'}
        self.model_points, self.reference, self.intrinsics = None, {}, {}
        self._forget_configuration()
        self.steps, self.timings, self.holding = 0, {}, None
        self.settle = SettleDetector()
        self.last_command_stamp, self._settled_at = None, None
        for key, topic in INPUTS.items():
            self._subscribe(topic, f'bad {key}',
                            lambda msg, value, k=key: self._on_input(k, msg, value))
        self._subscribe(contract.TOOL_MODEL, 'bad tool model', self._on_model)
        self._subscribe(contract.CONTROLLER_GOAL, 'bad goal', self._on_goal)
        for side in contract.SIDES:
            self._subscribe(contract.REFERENCE_DEPTH[side], f'bad {side} reference',
                            lambda msg, depth, s=side: self._on_reference(s, depth))
            self._subscribe(contract.CAMERA_INFO[side], f'bad {side} camera_info',
                            lambda msg, intrinsics, s=side: self._on_camera_info(s, intrinsics))
        self.pub = contract_publishers(self, [contract.DIAGNOSTICS])
        self.step_pub = self.create_publisher(String, contract.CONTROLLER_STEP.name,
                                              to_rclpy(contract.CONTROLLER_STEP.qos))
        period = 1.0 / self.param('rate') if self.param('mode') == 'periodic' else 0.05
        self.create_timer(period, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)

    def _forget_configuration(self):
        """Drop what `configure_node` loaded: unconfigured again."""
        self.space, self.model, self.calibration, self.params = None, None, None, None
        self.random, self.core, self.episode, self.start_width = None, None, None, None

    # lifecycle

    def configure_node(self):
        try:
            bound = ({'d_env': self.param('d_env')} if self.task == 'pivoting' else
                     {'alpha_impedance': self.param('alpha_impedance')})
            space = action_space(self.task, **bound)
        except ContractError as err:
            raise StartupError(str(err)) from None
        model = None
        if self.kind != 'pseudo_random':
            path = self.param('checkpoint') or self._shipped_checkpoint()
            try:
                model, _ = load_checkpoint(path, kind=self.kind, task=self.task,
                                           device=self.device)
            except CheckpointError as err:
                raise StartupError(str(err)) from None
            self.get_logger().info(f'{self.kind} model for {self.task} from {path}')
        calibration = calibration_path(self.param('calibration_file'))
        try:
            loaded = load_calibration(calibration)
            self.surface = load_surface(calibration)
            self.task_frame = load_task_frame(calibration)
        except CalibrationError as err:  # its text names the file
            raise StartupError(str(err)) from None
        self.space, self.model, self.calibration = space, model, loaded
        self.params = dataclass_from_parameters(ControllerParams, self.param)
        if model is not None and reads_out(model, self.params) and model.readout is None:
            raise StartupError(f"predicted_pose 'readout': {path} has no trained pose "
                               "readout; retrain it with `train` or set predicted_pose 'icp'")
        self.random = PseudoRandomPolicy(self.space, self.task, self.param('seed'))
        # m, the episode's first measured width (width_band): the anchor a restarted
        # controller must keep, or each restart may open the grip by up to the band's
        # upper part, and after a few restarts no imprint is left to estimate a pose from
        self.episode = self._load_episode()  # (goal angle, anchor) saved, or None
        self.start_width = self._saved_anchor(self.goal_angle)
        self.core = None
        for topic in self.COMMANDS:
            self.pub[topic.name] = self.create_lifecycle_publisher(
                message_class(topic.msg_type), topic.name, to_rclpy(topic.qos))

    def activate_node(self):
        # a fresh step: act on the inputs as they are now, not on a plan or a wait for
        # settling left from before a deactivation (the cell may have been moved since)
        self.last_command_stamp, self._settled_at = None, None
        if self.core is not None:
            self.core.reset_plan()
        self.get_logger().info('active: commanding')

    def deactivate_node(self):
        self.get_logger().info('inactive: holding, no commands')
        self.holding = None  # judged afresh once active again

    def cleanup_node(self):
        for topic in self.COMMANDS:
            self.destroy_lifecycle_publisher(self.pub.pop(topic.name))
        self._forget_configuration()

    def _shipped_checkpoint(self):
        try:
            return shipped_checkpoint(self.task, self.kind)
        except FileNotFoundError as err:
            raise StartupError(f'no shipped checkpoint: {err}') from None

    def _subscribe(self, topic, cause, callback):
        """Subscribe to a contract topic; `callback(msg, value)`, a bad one dropped as `cause`."""
        subscribe_decoded(self, topic, callback, self.health, cause=cause)

    # inputs

    def _on_input(self, key, msg, value):
        guard = self.stamp_guards.get(key)
        order = guard.check(time_to_ns(msg.header.stamp)) if guard is not None else 'new'
        if order == 'old':
            return self.health.drop(self.get_logger(), f'out-of-order {key}',
                                    'stamped before the newest one')
        if order == 'jump' and self.health.report(f'clock jump on {key}'):
            self.get_logger().warning(f'{key}: the clock jumped back; going on from it')
        self.latest[key], self.arrival[key] = value, time.monotonic()
        if key == 'wrench' and {'grasp_pose', 'width'} <= self.latest.keys():
            stamp = self.get_clock().now().nanoseconds
            self.settle.add(stamp, self.latest['grasp_pose'], self.latest['width'], value)

    def _on_model(self, msg, points):
        if self.model_points is None or not np.array_equal(points, self.model_points):
            self.model_points, self.core = points, None  # rebuilt for the new tool

    def _on_goal(self, msg, goal):
        goal_angle = float(tool_angle(goal))
        if goal_angle == self.goal_angle and self.start_width is not None:
            return  # the latched goal again (after a restart): the same episode
        self.goal_angle = goal_angle
        if self.space is None:
            return  # unconfigured: configure finds the episode of this goal
        self.start_width = self._saved_anchor(goal_angle)  # None: a new episode
        if self.core is not None:
            self.core.set_goal(self._goal())
            if self.start_width is not None:
                self.core.anchor_width(self.start_width)
        self.random.reset()
        self.get_logger().info(f'goal angle {math.degrees(self.goal_angle):.1f} deg')

    def _on_reference(self, side, depth):
        if side not in self.reference or not np.array_equal(depth, self.reference[side],
                                                            equal_nan=True):
            self.reference[side], self.core = depth, None

    def _on_camera_info(self, side, intrinsics):
        if self.intrinsics.get(side) != intrinsics:
            self.intrinsics[side] = intrinsics
            self.core = None

    # the episode across restarts

    def _load_episode(self):
        """Return the (goal angle rad, width-band anchor m) saved in episode_file, or None."""
        if not self.episode_file or not os.path.exists(self.episode_file):
            return None
        try:
            with open(self.episode_file) as stream:
                saved = json.load(stream)
            goal, width = float(saved['goal_angle_rad']), float(saved['start_width_m'])
        except (OSError, ValueError, KeyError, TypeError) as err:
            self.health.drop(self.get_logger(), 'unreadable episode file',
                             f'{self.episode_file}: {err}')
            return None
        if not self.space.low[0] <= width <= self.space.high[0]:
            self.health.drop(self.get_logger(), 'unreadable episode file',
                             f'{self.episode_file}: width {width} m is outside the action '
                             'space')
            return None
        return goal, width

    def _saved_anchor(self, goal_angle):
        """Return the saved episode's anchor if it was toward `goal_angle`, else None."""
        if self.episode is None or self.episode[0] != goal_angle:
            return None
        self.get_logger().info(f'episode from {self.episode_file}: width band anchored at '
                               f'{1e3 * self.episode[1]:.1f} mm')
        return self.episode[1]

    def _save_episode(self):
        if not self.episode_file:
            return
        self.episode = (self.goal_angle, self.start_width)
        temporary = f'{self.episode_file}.tmp'
        try:
            with open(temporary, 'w') as stream:
                json.dump({'goal_angle_rad': self.goal_angle, 'start_width_m': self.start_width},
                          stream)
            os.replace(temporary, self.episode_file)  # never a half-written file
        except OSError as err:
            self.health.drop(self.get_logger(), 'episode not saved',
                             f'{self.episode_file}: {err}')

    # control

    def _goal(self):
        return make_goal(self.task, self.goal_angle, surface=self.surface,
                         force=self.param(f'{self.task}_press_force'),
                         lift_weight=self.param('lift_weight'))

    def _build_core(self):
        """Return the controller core, or the reason it cannot be built yet."""
        if self.kind == 'pseudo_random':
            return None
        if self.model_points is None:
            return 'no tool model yet'
        signature = None
        if self.model.uses_tactile:
            if set(self.reference) != set(contract.SIDES) or \
                    set(self.intrinsics) != set(contract.SIDES):
                return 'no reference depth or camera_info yet'
            signature = MembraneSignature(self.intrinsics, self.calibration)
            signature.set_reference({s: [self.reference[s]] for s in contract.SIDES})
        self.core = MembraneController(self.model, self.model_points, self.space,
                                       self._goal(), signature, self.params,
                                       self.device, task_frame=self.task_frame)
        # the width band belongs to the episode, not to this core: a core rebuilt for a
        # re-sent reference or camera_info must not re-anchor it at a drifted width
        if self.start_width is not None:
            self.core.anchor_width(self.start_width)
        self.get_logger().info(f'controller ready: {self.kind}, N={self.params.num_samples}, '
                               f'T={self.params.horizon}')
        return None

    def _stale(self):
        """Return the names of needed inputs missing or older than max_input_age."""
        needed = ['wrench', 'grasp_pose', 'width', 'tool_pose']
        if self.model is not None and self.model.uses_tactile:
            needed.append('tactile')
        now, limit = time.monotonic(), self.param('max_input_age')
        return [k for k in needed if now - self.arrival.get(k, -math.inf) > limit]

    def _tick(self):
        if not self.is_active():
            return  # only an activated controller commands
        if self.param('max_steps') and self.steps >= self.param('max_steps'):
            return
        stale = self._stale()
        if stale:
            self.health.report('stale input: ' + ', '.join(stale))
            return
        if self.param('mode') == 'blocking' and self.last_command_stamp is not None:
            # one action per settled observation: still since the command, and a tactile
            # signature and a tool pose estimate that arrived after the cell settled (the
            # estimate comes a stage later: under load, the one before came from a frame
            # of the motion)
            if self._settled_at is None:
                if not self.settle.settled_since(self.last_command_stamp):
                    return
                self._settled_at = time.monotonic()
            if any(self.arrival.get(key, 0.0) <= self._settled_at
                   for key in ('tactile', 'tool_pose')):
                return
        if self._hold_at_goal():
            return
        if self.core is None and self.kind != 'pseudo_random':
            reason = self._build_core()
            if reason:
                self.health.report(reason)
                return
        self._act()

    def _hold_at_goal(self):
        """Return True while the estimate is at the goal (bubble_mppi.goal_hold); log changes."""
        reason = goal_hold(self.task, tool_angle(self.latest['tool_pose']), self.goal_angle,
                           self.param('goal_tolerance_deg'))
        if (reason is None) != (self.holding is None):  # logged as it starts and ends
            self.get_logger().info(
                f'holding, {reason}' if reason else
                'acting again: the estimated angle left the goal tolerance')
        self.holding = reason
        return reason is not None

    def _act(self):
        latest = self.latest
        estimate = latest['tool_pose']
        predicted = math.nan
        if self.kind == 'pseudo_random':
            action, timings = self.random.act(latest['width'], tool_angle(estimate)), {}
        else:
            action = self.core.command(latest.get('tactile'), latest['wrench'],
                                       latest['grasp_pose'], estimate, latest['width'])
            if self.start_width != self.core.start_width:
                self.start_width = self.core.start_width
                self._save_episode()
            timings = self.core.timings
            predicted = self.core.predicted_angle
        if not np.all(np.isfinite(action)):
            self.health.report('non-finite action not sent')
            return
        action = self.space.clamp(action)
        width, delta = action_to_commands(action, self.get_clock().now().nanoseconds)
        self.pub[contract.GRIPPER_WIDTH_CMD.name].publish(width)
        self.pub[contract.CARTESIAN_DELTA_CMD.name].publish(delta)
        self.last_command_stamp = self.get_clock().now().nanoseconds
        self._settled_at = None
        self.steps += 1
        self.timings = {k.replace('_s', '_ms'): v * 1e3 for k, v in timings.items()}
        angle = math.degrees(tool_angle(estimate))
        record = {'step': self.steps, 'action': [round(float(a), 5) for a in action],
                  'estimated_angle_deg': round(angle, 2), **self.timings}
        if math.isfinite(predicted):  # JSON has no NaN
            record['predicted_angle_deg'] = round(math.degrees(predicted), 2)
        self.step_pub.publish(String(data=json.dumps(record)))
        self.get_logger().info(
            f'step {self.steps}: action {np.round(action, 4).tolist()}, estimated angle '
            f'{angle:.1f} deg (goal {math.degrees(self.goal_angle):.1f}), '
            f'{self.timings.get("total_ms", 0.0):.0f} ms')

    def _publish_diagnostics(self):
        state = self.lifecycle_state()
        stale = self._stale()
        if state != 'active':
            level, message = OK, state  # holding as asked: not a fault
        else:
            level = WARN if stale else OK
            message = (('stale input: ' + ', '.join(stale)) if stale else
                       f'holding, {self.holding}' if self.holding else 'running')
        values = {'state': state, 'steps': self.steps, 'model': self.kind,
                  'goal_deg': math.degrees(self.goal_angle), 'hold': self.holding or '',
                  **self.timings, **self.health.values()}
        self.pub[contract.DIAGNOSTICS.name].publish(diagnostic_array(
            [diagnostic_status('controller', level, message, values, 'controller')],
            self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('controller', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(ControllerNode, argv, run=spin_managed)


if __name__ == '__main__':
    raise SystemExit(main())
