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

When it acts, and on which estimate, is the step decision the experiments share
(bubble_mppi.step_decision): `blocking` (default, as on the real cell), one action per
settled observation, i.e. after each command it waits until grasp pose, width and wrench
are still and a tactile signature and a tool pose estimate newer than that arrive, or an
imprint (/tactile/imprint) too small for a pose, when it acts on the latest estimate with
the grip kept from opening (`lost_imprint_cap`); `periodic`: one action every 1/`rate`
seconds. No motion while any input it needs is older than `max_input_age` (by arrival
time); every command is clamped to the task's action space and a non-finite one is never
sent. Pivoting holds, sending nothing and saying why on /diagnostics, while the estimated
tool angle is within `goal_tolerance_deg` of the goal (bubble_mppi.goal_hold). With
`episode_file` set, a restarted controller goes on with the episode (goal and width band,
bubble_mppi.episode_store) instead of starting a new one.
"""

from dataclasses import dataclass, field
import json
import math
import time

from bubble_dynamics.checkpoint import CheckpointError, load_checkpoint, shipped_checkpoint
from bubble_mppi.controller import ControllerParams, MembraneController, reads_out
from bubble_mppi.costs import (DRAWING_PRESS_FORCE, LIFT_OFF_WEIGHT, make_goal,
                               PIVOTING_PRESS_FORCE)
from bubble_mppi.episode_store import EpisodeError, EpisodeStore
from bubble_mppi.pseudo_random import PseudoRandomPolicy, tip_height
from bubble_mppi.step_decision import core_action, NOT_SENT, StepDecision, StepSettings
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
from bubble_msgs_py.settle import SettleDetector
from bubble_msgs_py.stamp import StampGuard, time_to_ns
from bubble_msgs_py.subscription import subscribe_decoded
from bubble_perception.device import describe_device, resolve_device
from bubble_perception.signature import MembraneSignature
import numpy as np
from std_msgs.msg import String
import torch

MODELS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian', 'pseudo_random')
# torch's CPU threads by default: torch's own, one per core. In the loop beside the other
# nodes a step on one thread is no faster (benchmarks/loop_step.py), and alone it is slower
CONTROLLER_THREADS = 0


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
    device: str = field(default='auto', metadata=parameter(DEVICE_DESCRIPTION,
                                                           pattern=DEVICE_PATTERN))
    threads: int = field(default=CONTROLLER_THREADS, metadata=parameter(
        "torch's CPU threads (0: torch's default, one per core); the cell's other nodes "
        'share the cores', (0, 1024)))
    rate: float = field(default=10.0, metadata=parameter(
        'periodic mode: actions per second', (0.01, 1000.0)))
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
              + dataclass_parameters(StepSettings) + dataclass_parameters(ControllerParams))
INPUTS = {'tactile': contract.TACTILE, 'wrench': contract.WRENCH,
          'grasp_pose': contract.GRASP_POSE, 'width': contract.GRIPPER_WIDTH,
          'tool_pose': contract.TOOL_POSE}


class ControllerNode(ManagedNode):
    """Subscribes to the contract, runs `MembraneController`, publishes the commands.

    Parameters are declared and inputs subscribed at construction, so that a node waiting
    to be configured already shows its parameters and an activated one can act at once;
    what the parameters point to (model, calibration, episode) is loaded by `configure`.
    When to act, and on which estimate, is the `StepDecision`'s; this node is its wiring.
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
        if self.param('threads') > 0:
            torch.set_num_threads(self.param('threads'))
        self.get_logger().info(f'torch device: {describe_device(self.device)} '
                               f'(device {self.param("device")!r}, '
                               f'{torch.get_num_threads()} CPU threads)')
        self.health = InputHealth()
        self.step_settings = dataclass_from_parameters(StepSettings, self.param)
        # the tactile signature needed until configure knows the model
        self.decision = StepDecision(self.task, self.step_settings)
        # stamped inputs: only the newest message is used (a late or reordered one is
        # not), and a clock that jumps back is followed; arrival times judge staleness
        self.stamp_guards = {key: StampGuard(self.param('max_input_age') * 1e9)
                             for key in INPUTS if key != 'width'}
        self.model_points, self.reference, self.intrinsics = None, {}, {}
        self._forget_configuration()
        self.steps, self.timings, self.holding = 0, {}, None
        self.settle = SettleDetector()
        self.last_command_stamp = None
        for key, topic in INPUTS.items():
            self._subscribe(topic, f'bad {key}',
                            lambda msg, value, k=key: self._on_input(k, msg, value))
        self._subscribe(contract.IMPRINT, 'bad imprint', self._on_imprint)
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
        periodic = self.step_settings.mode == 'periodic'
        self.create_timer(1.0 / self.param('rate') if periodic else 0.05, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)

    def _forget_configuration(self):
        """Drop what `configure_node` loaded: unconfigured again."""
        self.space, self.model, self.calibration, self.params = None, None, None, None
        self.random, self.core, self.episodes, self.start_width = None, None, None, None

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
        self.decision.needs_tactile(model is not None and model.uses_tactile)
        self.episodes = EpisodeStore(self.param('episode_file'),
                                     (float(space.low[0]), float(space.high[0])))
        try:
            self.episodes.load()
        except EpisodeError as err:
            self.health.drop(self.get_logger(), 'unreadable episode file', err)
        self.start_width = self._saved_anchor(self.goal_angle)
        self.core = None
        for topic in self.COMMANDS:
            self.pub[topic.name] = self.create_lifecycle_publisher(
                message_class(topic.msg_type), topic.name, to_rclpy(topic.qos))

    def activate_node(self):
        # a fresh step: act on the inputs as they are now, not on a plan or a wait for
        # settling left from before a deactivation (the cell may have been moved since)
        self.last_command_stamp = None
        self.decision.reset()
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
        self.decision.received(key, time.monotonic(), value)
        self.settle.received(key, self.get_clock().now().nanoseconds, value)

    def _on_imprint(self, msg, points):
        self.decision.imprint(time.monotonic(), len(points))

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

    def _saved_anchor(self, goal_angle):
        """Return the saved episode's anchor if it was toward `goal_angle`, else None."""
        anchor = self.episodes.anchor(goal_angle)
        if anchor is not None:
            self.get_logger().info(f'episode from {self.episodes.path}: width band anchored '
                                   f'at {1e3 * anchor:.1f} mm')
        return anchor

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

    def _tick(self):
        if not self.is_active():
            return  # only an activated controller commands
        if self.param('max_steps') and self.steps >= self.param('max_steps'):
            return
        now = time.monotonic()
        if self.decision.waiting_to_settle and self.settle.settled_since(
                self.last_command_stamp):
            self.decision.settled(now)
        decision = self.decision.decide(now, self.goal_angle)
        self._log_hold(decision)
        if not decision.act:
            if decision.reason and not decision.hold:
                self.health.report(decision.reason)
            return
        if self.core is None and self.kind != 'pseudo_random':
            reason = self._build_core()
            if reason:
                self.health.report(reason)
                return
        self._act(decision)

    def _log_hold(self, decision):
        """Keep why it holds at the goal (bubble_mppi.goal_hold); log it as it starts and ends."""
        if not (decision.hold or decision.act):
            return  # waiting: the hold is judged once the step decides
        holding = self.decision.holding if decision.hold else None
        if (holding is None) != (self.holding is None):
            self.get_logger().info(
                decision.reason if holding else
                'acting again: the estimated angle left the goal tolerance')
        self.holding = holding

    def _act(self, decision):
        latest = self.decision.latest
        predicted = math.nan
        if self.kind == 'pseudo_random':
            tip = 0.0  # pivoting's constraint does not look at it
            if self.task == 'drawing':
                if self.model_points is None:  # the tip's height needs the tool
                    self.health.report('no tool model yet')
                    return
                tip = tip_height(self.surface, latest['grasp_pose'], decision.pose,
                                 self.model_points)
            action = self.space.clamp(self.random.act(latest['width'],
                                                      tool_angle(decision.pose), tip))
            timings = {}
        else:
            action = core_action(self.core, self.space, latest, decision)
            if self.start_width != self.core.start_width:
                self.start_width = self.core.start_width
                try:
                    self.episodes.save(self.goal_angle, self.start_width)
                except EpisodeError as err:
                    self.health.drop(self.get_logger(), 'episode not saved', err)
            timings = self.core.timings
            predicted = self.core.predicted_angle
        if action is None or not np.all(np.isfinite(action)):
            self.health.report(NOT_SENT)
            return
        width, delta = action_to_commands(action, self.get_clock().now().nanoseconds)
        self.pub[contract.GRIPPER_WIDTH_CMD.name].publish(width)
        self.pub[contract.CARTESIAN_DELTA_CMD.name].publish(delta)
        self.last_command_stamp = self.get_clock().now().nanoseconds
        self.decision.commanded(time.monotonic())
        self.steps += 1
        self.timings = {k.replace('_s', '_ms'): v * 1e3 for k, v in timings.items()}
        angle = math.degrees(tool_angle(decision.pose))
        record = {'step': self.steps, 'action': [round(float(a), 5) for a in action],
                  'estimated_angle_deg': round(angle, 2),
                  'pose_current': decision.pose_current, **self.timings}
        if math.isfinite(predicted):  # JSON has no NaN
            record['predicted_angle_deg'] = round(math.degrees(predicted), 2)
        self.step_pub.publish(String(data=json.dumps(record)))
        self.get_logger().info(
            f'step {self.steps}: action {np.round(action, 4).tolist()}, estimated angle '
            f'{angle:.1f} deg (goal {math.degrees(self.goal_angle):.1f})'
            f'{"" if decision.pose_current else ", imprint lost: the grip kept from opening"}, '
            f'{self.timings.get("total_ms", 0.0):.0f} ms')

    def _publish_diagnostics(self):
        state = self.lifecycle_state()
        stale = self.decision.stale(time.monotonic())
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
