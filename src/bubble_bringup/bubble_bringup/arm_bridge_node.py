"""`arm_bridge`: the contract's grasp-frame deltas to an arm driver, behind a safety gate.

A managed (lifecycle) node. `configure` reads the calibration: the `arm` section's mounting
(T_flange_grasp, T_sensor_grasp), payload and absolute limits, and the `surface`. From then
on it republishes the measured flange pose as `/arm/grasp_pose`: with `pose_source` tf (the
default), `flange_frame` in `base_frame` as `/tf` and `/tf_static` hold it (the
robot_state_publisher of a real arm; a stale tf is the deadman's like any stale pose),
with `topic` the driver's `/arm/flange_pose` (PoseStamped in `base_frame`). The driver's
wrench (`/arm/sensor_wrench`, in `sensor_frame`),
less the sensor's offset and the payload's weight, as `/arm/wrench` at the grasp frame's
origin. Only while `active` does it command the arm, with one `backend`:

- `pose`: `/arm/target_pose`, the flange's target in `base_frame`, streamed at `rate` Hz
  and moving toward the equilibrium within the speed limits (FZI cartesian_controllers'
  `target_frame`, which drops a target in any other frame than its `robot_base_link`:
  with `target_controller` set to that controller's node, configure reads its
  `robot_base_link` and `end_effector_link` and refuses frames that differ);
- `twist`: `/arm/target_twist`, the flange velocity toward the equilibrium in
  `base_frame`, zero while held: TwistStamped, or with `twist_stamped` false an unstamped
  geometry_msgs/Twist (the LBR FRI stack's `command/twist`).

The gate (`bubble_bringup.arm_gate`): the equilibrium starts at the measured pose on
`activate`; deltas move it within the step bound and the absolute limits; the wrench limit
(checked on every wrench message, before any ordering or frame check), the deadman, a jump
of the measured pose and the tracking watchdog hold until the next `activate`; held, the
pose backend streams the fresh measured pose and the twist backend zeros, so that the arm
stays where it is and nothing snaps back. `/arm/held` (latched) says whether it holds, for
the gripper bridge, and turns true when the node stops: SIGINT and SIGTERM send the hold
first. `~/tare` (std_srvs/Trigger) zeroes the sensor's offset from the last
`TARE_WINDOW_S` of wrenches: call it with nothing in contact, while not commanding.

Bad inputs (NaN, wrong frame, a delta stamped more than `command_timeout` ago or in the
future, anything stamped before the newest of its stream) are dropped and counted.
`/diagnostics` says the state, the hold's cause, whether the arm has settled, `deltas` (the
deltas the gate has taken since start-up: a reader can tell whether a report already counts
a delta it sent), `wrenches checked` (every wrench message held against the limit), the
sensor's offset and the counts. With `autostart`, it configures at
start-up and activates once the driver's measurements flow, retrying every
`AUTOSTART_RETRY_S` until an activation succeeds. On configure it puts the grasp frame on
`/tf_static` (flange_frame -> grasp_frame, the mounting), where the imprint and the tool
pose live.
"""

from collections import deque
import time

from bubble_bringup.arm_gate import ArmGate, BACKENDS, GateError, GateLimits, Refused
from bubble_bringup.arm_limits import ArmEnvelope
from bubble_msgs_py import contract
from bubble_msgs_py.calibration import calibration_path, CalibrationError, load_arm_mounting
from bubble_msgs_py.cell_limits import load_arm_limits, load_payload
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, ERROR, InputHealth, OK
from bubble_msgs_py.lifecycle import AUTOSTART, ManagedNode, spin_managed, SUCCESS
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import (declare_parameters, parse_node_args, spin_node,
                                        StartupError)
from bubble_msgs_py.parameters import dataclass_from_parameters, dataclass_parameters
from bubble_msgs_py.parameters import ParameterSpec
from bubble_msgs_py.pose import (matrix_to_pose_stamped, matrix_to_transform_stamped,
                                 pose_stamped_to_matrix, transform_stamped_to_matrix,
                                 vector_to_wrench_stamped, wrench_stamped_to_vector)
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import make_header, StampGuard, time_to_ns
from bubble_msgs_py.subscription import subscribe_decoded
from bubble_msgs_py.transform_tree import TransformTree
from geometry_msgs.msg import Twist, TwistStamped, Vector3
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

# A stamp this far behind the newest is a clock that went back, not a late message.
CLOCK_JUMP_S = 1.0
# s of wrench readings `~/tare` averages
TARE_WINDOW_S = 0.5
# s between autostart's activation attempts while the last one failed
AUTOSTART_RETRY_S = 2.0
# s the hold sent on SIGINT or SIGTERM may take to be acknowledged before the node exits
HOLD_ACK_S = 0.5
# s configure waits for the target controller's parameters
CONTROLLER_QUERY_S = 3.0
# s between two republished grasp poses, and between two wrenches: a driver's 1 kHz is
# more than the perception and the controller take, and republishing every message would
# double the bridge's cost per message; the gate still takes every one
REPUBLISH_PERIOD_S = 1.0 / 250.0
# where the measured flange pose comes from
POSE_SOURCES = ('tf', 'topic')
# /tf: the newest poses only; a backlog of older ones is worth less than the next
TF_QOS = contract.QosSpec('reliable', 'volatile', 10)
# the sensor's wrench: every message is held against the limit, so the history holds 50 ms
# of a 1 kHz driver while the executor is busy elsewhere, and each callback drains it
WRENCH_QOS = contract.QosSpec('best_effort', 'volatile', 50)

PARAMETERS = [
    ParameterSpec('backend', 'pose', 'the driver interface commanded', choices=BACKENDS),
    ParameterSpec('twist_stamped', True, 'twist backend: geometry_msgs/TwistStamped; false: '
                  'an unstamped geometry_msgs/Twist (the LBR FRI stack)'),
    ParameterSpec('pose_source', 'tf', "the measured flange: 'tf' (flange_frame in "
                  "base_frame on /tf) or 'topic' (/arm/flange_pose)", choices=POSE_SOURCES),
    ParameterSpec('target_controller', '', "pose backend: the FZI controller's node name, "
                  "whose robot_base_link and end_effector_link configure checks ('': none)"),
    ParameterSpec('rate', 100.0, 'command stream rate (Hz)', (1.0, 1000.0)),
    ParameterSpec('base_frame', contract.BASE_FRAME, "the driver's base frame id"),
    ParameterSpec('flange_frame', contract.FLANGE_FRAME,
                  'the flange (end-effector) link the driver measures and commands'),
    ParameterSpec('grasp_frame', contract.GRASP_FRAME, 'the grasp frame id of the deltas'),
    ParameterSpec('sensor_frame', contract.FORCE_SENSOR_FRAME,
                  "the force sensor's frame id of the driver's wrench"),
    ParameterSpec('calibration_file', '',
                  "calibration YAML with the arm and surface sections ('' = bubble_msgs_py's)"),
    AUTOSTART,
    *dataclass_parameters(GateLimits),
]


class ArmBridgeNode(ManagedNode):
    """Bridges the contract to an arm driver; see the module docstring."""

    def __init__(self):
        super().__init__('arm_bridge')
        self.param = declare_parameters(self, PARAMETERS)
        self.backend, self.gate = self.param('backend'), None
        # read once: the wrench and pose callbacks run at the driver's rate
        self.frames = {name: self.param(name) for name in ('base_frame', 'flange_frame',
                                                           'grasp_frame', 'sensor_frame')}
        self.health = InputHealth()
        self.held_logged, self.held_published = None, None
        self.deltas, self.wrenches = 0, 0  # taken by the gate; checked against its limit
        self.republished = {}  # stream: when (monotonic s) it was last republished
        self.stamp_guards = {}
        self.readings = deque()  # (arrival s, sensor wrench (6,), T_base_flange) for ~/tare
        # the wrench first: rclpy's executor takes ready subscriptions in the order they were
        # made, and under load the limit's input must not wait behind a backlog of poses
        subscribe_decoded(self, contract.SENSOR_WRENCH, self._on_wrench, self.health,
                          qos=WRENCH_QOS, drain=WRENCH_QOS.depth)
        self.tree = TransformTree()
        if self.param('pose_source') == 'tf':
            subscribe_decoded(self, contract.TF, self._on_tf, self.health, qos=TF_QOS,
                              drain=TF_QOS.depth)
            subscribe_decoded(self, contract.TF_STATIC, self._on_tf_static, self.health)
        else:
            subscribe_decoded(self, contract.FLANGE_POSE, self._on_pose, self.health,
                              drain=contract.FLANGE_POSE.qos.depth)
        subscribe_decoded(self, contract.CARTESIAN_DELTA_CMD, self._on_delta, self.health)
        self.pub = {topic.name: self.create_publisher(
            message_class(topic.msg_type), topic.name, to_rclpy(topic.qos))
            for topic in (contract.GRASP_POSE, contract.WRENCH, contract.DIAGNOSTICS,
                          contract.ARM_HELD, contract.TF_STATIC)}
        command = contract.TARGET_POSE if self.backend == 'pose' else contract.TARGET_TWIST
        command_type = message_class(command.msg_type)
        if self.backend == 'twist' and not self.param('twist_stamped'):
            command_type = Twist
        self.command_pub = self.create_lifecycle_publisher(command_type, command.name,
                                                           to_rclpy(command.qos))
        self.period = 1.0 / self.param('rate')
        self.create_timer(self.period, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_service(Trigger, '~/tare', self._on_tare)
        # autostart configures at start-up and activates once the driver's measurements
        # flow (the equilibrium starts at the measured pose, so there must be one), and
        # tries again until an activation succeeds
        self.activate_when_measured = self.param('autostart')
        self.next_attempt = 0.0

    # lifecycle

    def configure_node(self):
        path = calibration_path(self.param('calibration_file'))
        try:
            mounting = load_arm_mounting(path)
            limits, surface = load_arm_limits(path)
            payload = load_payload(path)
        except CalibrationError as err:
            raise StartupError(str(err)) from None
        if self.backend == 'pose' and self.param('target_controller'):
            self._check_target_controller(self.param('target_controller'))
        gate_limits = dataclass_from_parameters(GateLimits, self.param)
        self.gate = ArmGate(gate_limits, mounting, ArmEnvelope(limits, surface, mounting),
                            payload)
        self.stamp_guards = {name: StampGuard(CLOCK_JUMP_S * 1e9)
                             for name in ('pose', 'wrench', 'delta')}
        self._publish_held()
        # the grasp frame on tf, for RViz and tf2 users: the imprint and the tool pose live in it
        self.pub[contract.TF_STATIC.name].publish(TFMessage(transforms=[
            matrix_to_transform_stamped(
                mounting.flange_to_grasp, self.get_clock().now().nanoseconds,
                self.frames['flange_frame'], self.frames['grasp_frame'])]))
        self.get_logger().info(f'arm bridge configured: {self.backend} backend, calibration '
                               f'{path}')

    def _check_target_controller(self, name):
        """Refuse frames that an FZI controller would drop targets for; see the docstring."""
        expected = {'robot_base_link': self.frames['base_frame'],
                    'end_effector_link': self.frames['flange_frame']}
        values = controller_parameters(self.context, name, list(expected))
        if values is None:
            self.get_logger().warning(f'target_controller {name}: no parameters within '
                                      f'{CONTROLLER_QUERY_S:g} s; its frames are not checked')
            return
        for key, want in expected.items():
            if values[key] != want:
                ours = 'base_frame' if key == 'robot_base_link' else 'flange_frame'
                raise StartupError(f'{name} takes targets of {key} {values[key]!r}, but '
                                   f'{ours} is {want!r}: set {ours}:={values[key]} (it drops '
                                   'every target of another frame)')
        self.get_logger().info(f'{name}: targets of {expected["end_effector_link"]} in '
                               f'{expected["robot_base_link"]}, as it takes them')

    def activate_node(self):
        try:
            self.gate.activate(time.monotonic())
        except GateError as err:
            raise StartupError(str(err)) from None
        self.held_logged = None
        self._publish_held()
        self.get_logger().info('active: the equilibrium starts at the measured pose')

    def deactivate_node(self):
        target = self.gate.deactivate()
        # the last command, sent while the publisher is still active: hold where the arm is
        self._publish_command(target, [0.0] * 6)
        self.get_logger().info('inactive: holding at the measured pose')

    def cleanup_node(self):
        self.gate = None

    def stop_on_signal(self, name):
        """SIGINT or SIGTERM: send the hold (the fresh measured pose, or a zero twist)."""
        self._publish_held(True)
        if self.gate is not None and self.gate.active:
            fresh = not self.gate.stale(time.monotonic())
            self.gate.deactivate()
            self._publish_command(self.gate.target if fresh else None, [0.0] * 6)
        self.get_logger().warning(f'{name}: holding, then exiting')
        for publisher in (self.command_pub, self.pub[contract.ARM_HELD.name]):
            publisher.wait_for_all_acked(Duration(seconds=HOLD_ACK_S))

    # inputs

    def _in_order(self, name, msg, what):
        """Return whether a message is stamped no earlier than the newest; count it if not.

        Measurements age by their arrival (the deadman), not by their stamps: the driver's
        clock need not agree with this computer's.
        """
        if self.stamp_guards[name].check(time_to_ns(msg.header.stamp)) == 'old':
            self.health.drop(self.get_logger(), f'out-of-order {what}')
            return False
        return True

    def _age(self, msg):
        """Return how long ago (s, on this node's clock) a message was stamped."""
        return (self.get_clock().now().nanoseconds - time_to_ns(msg.header.stamp)) / 1e9

    def _on_pose(self, msg):
        if self.gate is None:
            return
        try:
            flange = pose_stamped_to_matrix(msg, expect_frame=self.frames['base_frame'])
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad flange pose', err)
        if not self._in_order('pose', msg, 'flange pose'):
            return
        self._measure(flange, time_to_ns(msg.header.stamp))

    def _on_tf_static(self, msg):
        self._take_tf(msg)

    def _on_tf(self, msg):
        stamp = self._take_tf(msg)
        if stamp is None or self.gate is None:
            return
        flange = self.tree.lookup(self.frames['base_frame'], self.frames['flange_frame'])
        if flange is None:
            return self.health.drop(
                self.get_logger(), 'tf: no flange pose',
                f"{self.frames['flange_frame']} is not connected to {self.frames['base_frame']}")
        if self.stamp_guards['pose'].check(stamp) == 'old':
            return self.health.drop(self.get_logger(), 'out-of-order flange pose')
        self._measure(flange, stamp)

    def _take_tf(self, msg):
        """Add a TFMessage's edges to the tree; return the newest stamp (ns) they move it by.

        That is the newest of the edges on the flange's chain to the base: None where the
        message moved none of them.
        """
        moved = []
        for edge in msg.transforms:
            try:
                transform = transform_stamped_to_matrix(edge)
            except ContractError as err:
                self.health.drop(self.get_logger(), 'bad tf', err)
                continue
            stamp = time_to_ns(edge.header.stamp)
            self.tree.add(edge.header.frame_id, edge.child_frame_id, transform, stamp)
            moved.append((edge.child_frame_id.lstrip('/'), stamp))
        chain = self.tree.path_to_root(self.frames['flange_frame'])[:-1]
        return max((stamp for child, stamp in moved if child in chain), default=None)

    def _measure(self, flange, stamp):
        """Take a measured T_base_flange (4, 4) stamped `stamp` (ns)."""
        was_held = self.gate.holding
        grasp = self.gate.measure_pose(flange, stamp / 1e9, time.monotonic())
        self._hold_if_new(was_held)
        if self._due('pose'):
            self.pub[contract.GRASP_POSE.name].publish(
                matrix_to_pose_stamped(grasp, stamp, self.frames['base_frame']))

    def _on_wrench(self, msg):
        if self.gate is None:
            return
        try:
            wrench = wrench_stamped_to_vector(msg)
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad sensor wrench', err)
        self.wrenches += 1
        was_held = self.gate.holding
        frame = msg.header.frame_id
        if frame != self.frames['sensor_frame']:
            # the limit first: a wrench in the wrong frame may still be a collision
            self.gate.check_unframed_wrench(wrench, frame)
            self._hold_if_new(was_held)
            return self.health.drop(self.get_logger(), 'bad sensor wrench',
                                    f"frame {frame!r}, expected {self.frames['sensor_frame']!r}")
        in_order = self._in_order('wrench', msg, 'sensor wrench')
        now = time.monotonic()
        at_grasp = self.gate.measure_wrench(wrench, now, in_order)
        self._hold_if_new(was_held)
        if not in_order:
            return
        self.readings.append((now, wrench, self.gate.measured))
        while self.readings and now - self.readings[0][0] > TARE_WINDOW_S:
            self.readings.popleft()
        if self._due('wrench'):
            self.pub[contract.WRENCH.name].publish(vector_to_wrench_stamped(
                at_grasp, time_to_ns(msg.header.stamp), self.frames['grasp_frame']))

    def _due(self, stream):
        """Return whether `stream`'s republishing is due (at most every REPUBLISH_PERIOD_S)."""
        now = time.monotonic()
        if now - self.republished.get(stream, -1.0) < REPUBLISH_PERIOD_S:
            return False
        self.republished[stream] = now
        return True

    def _hold_if_new(self, was_held):
        """Send the hold if the message just taken made the gate hold."""
        if self.gate.holding and not was_held:
            self._hold_now()

    def _hold_now(self):
        """Send the hold on the message that caused it, not at the next tick."""
        command = self.gate.tick(time.monotonic(), 0.0)
        if command is not None:
            self._publish_command(*command)
        self._log_hold()

    def _on_delta(self, msg):
        if self.gate is None:
            return self.health.drop(self.get_logger(), 'delta while unconfigured')
        try:
            delta = transform_stamped_to_matrix(msg, expect_frame=self.frames['grasp_frame'])
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad cartesian delta', err)
        age = self._age(msg)
        # a stale or future-stamped delta goes on to the gate, which refuses it; the
        # stream's order is kept by the deltas it may take
        fresh = self.gate.fresh_command(age)
        if fresh and not self._in_order('delta', msg, 'cartesian delta'):
            return
        try:
            bounds = self.gate.command(delta, age)
        except Refused as err:
            return self.health.drop(self.get_logger(), f'delta refused: {err}')
        self.deltas += 1
        for bound in bounds:
            if self.health.report(f'delta clamped: {bound.split(":")[0]}'):
                self.get_logger().warning(f'delta clamped by the {bound}')

    def _on_tare(self, request, response):
        if self.gate is None:
            response.success, response.message = False, 'not configured'
            return response
        readings = [(wrench, flange) for _, wrench, flange in self.readings]
        try:
            offset = self.gate.tare(readings)
        except (GateError, ValueError) as err:
            response.success, response.message = False, str(err)
            return response
        response.success = True
        response.message = (f'offset {[round(float(v), 3) for v in offset]} (N, N m) from '
                            f'{len(readings)} wrenches')
        self.get_logger().info(f'tare: {response.message}')
        return response

    # outputs

    def _tick(self):
        if self.gate is None:
            return
        now = time.monotonic()
        if (self.activate_when_measured and now >= self.next_attempt
                and not self.gate.stale(now)):
            self.next_attempt = now + AUTOSTART_RETRY_S
            if self.trigger_activate() == SUCCESS:
                self.activate_when_measured = False
        command = self.gate.tick(now, self.period)
        self._log_hold()
        if command is not None:
            self._publish_command(*command)

    def _publish_command(self, target, twist):
        """Send the backend's command: a target pose (None: nothing) or a twist (6,)."""
        stamp = self.get_clock().now().nanoseconds
        frame = self.frames['base_frame']
        if self.backend == 'pose':
            if target is not None:
                self.command_pub.publish(matrix_to_pose_stamped(target, stamp, frame))
            return
        velocity = Twist(linear=Vector3(x=float(twist[0]), y=float(twist[1]),
                                        z=float(twist[2])),
                         angular=Vector3(x=float(twist[3]), y=float(twist[4]),
                                         z=float(twist[5])))
        if self.param('twist_stamped'):
            velocity = TwistStamped(header=make_header(stamp, frame), twist=velocity)
        self.command_pub.publish(velocity)

    def _publish_held(self, held=None):
        """Publish `/arm/held` when it changes: the gate's hold, or `held` if given."""
        if held is None:
            held = self.gate is not None and self.gate.hold_cause is not None
        if held != self.held_published:
            self.pub[contract.ARM_HELD.name].publish(Bool(data=held))
            self.held_published = held

    def _log_hold(self):
        cause = self.gate.hold_cause
        if cause is not None and cause != self.held_logged:
            self.get_logger().error(f'held: {cause}; `deactivate`, then `activate` to go on')
            self.health.report(f'hold: {cause.split(":")[0]}')
        self.held_logged = cause
        self._publish_held()

    def state_label(self):
        """Return 'unconfigured', 'inactive', 'active' or 'held'."""
        label = self.lifecycle_state()
        if label == 'active' and self.gate is not None and self.gate.hold_cause:
            return 'held'
        return label

    def _publish_diagnostics(self):
        state = self.state_label()
        values = {'state': state, 'backend': self.backend, 'deltas': self.deltas,
                  'wrenches checked': self.wrenches, **self.health.values()}
        level, message = OK, state
        if self.gate is not None:
            now = time.monotonic()
            values['settled'] = self.gate.settled(now)
            values['wrench offset'] = [round(float(v), 3)
                                       for v in self.gate.compensation.offset]
            stale = self.gate.stale(now)
            if stale:
                values['stale'] = stale
            if self.gate.hold_cause:
                level, message = ERROR, f'held: {self.gate.hold_cause}'
        self.pub[contract.DIAGNOSTICS.name].publish(diagnostic_array(
            [diagnostic_status('arm_bridge', level, message, values, 'arm bridge')],
            self.get_clock().now().nanoseconds))


def controller_parameters(context, name, names, timeout=CONTROLLER_QUERY_S):
    """Return {parameter: value} of node `name`'s `names`, or None if it does not answer.

    From a node and an executor of its own: configure runs inside the bridge's executor,
    which cannot also spin the answer in.
    """
    node = rclpy.create_node('arm_bridge_controller_query', context=context,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = AsyncParameterClient(node, name)
        if not client.wait_for_services(timeout):
            return None
        future = client.get_parameters(names)
        executor.spin_until_future_complete(future, timeout)
        if not future.done() or future.result() is None:
            return None
        return {key: value.string_value for key, value in zip(names, future.result().values)}
    finally:
        executor.shutdown()
        node.destroy_node()


def main(argv=None):
    parse_node_args('arm_bridge', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(ArmBridgeNode, argv,
                     run=lambda node, until: spin_managed(node, activate=False, until=until),
                     on_signal=lambda node, name: node.stop_on_signal(name))


if __name__ == '__main__':
    raise SystemExit(main())
