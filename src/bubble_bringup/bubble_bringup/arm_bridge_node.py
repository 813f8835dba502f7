"""`arm_bridge`: the contract's grasp-frame deltas to an arm driver, behind a safety gate.

A managed (lifecycle) node. `configure` reads the calibration's `arm` section (T_flange_grasp,
T_sensor_grasp); from then on it republishes the driver's measured flange pose
(`/arm/flange_pose`, in `base_frame`) as `/arm/grasp_pose` and the driver's wrench
(`/arm/sensor_wrench`, in `sensor_frame`) as `/arm/wrench` at the grasp frame's origin.
Only while `active` does it command the arm, with one `backend`:

- `pose`: `/arm/target_pose`, the flange's target in `base_frame`, streamed at `rate` Hz
  and moving toward the equilibrium within the speed limits (remap it to FZI
  cartesian_controllers' `target_frame` or a franka equilibrium-pose topic);
- `twist`: `/arm/target_twist`, the flange velocity toward the equilibrium in
  `base_frame`, zero while held or stale (for velocity interfaces such as the LBR stack's).

The gate (`bubble_bringup.arm_gate`): the equilibrium starts at the measured pose on
`activate`; deltas move it within the step bound and the workspace box; the wrench limit and
the deadman hold until the next `activate`; `deactivate` holds. Bad inputs (NaN, wrong
frame, a delta stamped more than `command_timeout` ago, anything stamped before the newest
of its stream) are dropped and counted. `/diagnostics` says the state, the
hold's cause, whether the arm has settled, `deltas` (the deltas the gate has taken since
start-up: a reader can tell whether a report already counts a delta it sent) and the counts.
"""

import time

from bubble_bringup.arm_gate import ArmGate, BACKENDS, GateError, GateLimits, Refused
from bubble_msgs_py import contract
from bubble_msgs_py.calibration import CalibrationError, load_arm_mounting
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, ERROR, InputHealth, OK
from bubble_msgs_py.lifecycle import AUTOSTART, ManagedNode, spin_managed
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import (declare_parameters, parse_node_args, spin_node,
                                        StartupError)
from bubble_msgs_py.parameters import dataclass_from_parameters, dataclass_parameters
from bubble_msgs_py.parameters import ParameterSpec
from bubble_msgs_py.pose import (matrix_to_pose_stamped, pose_stamped_to_matrix,
                                 transform_stamped_to_matrix, vector_to_wrench_stamped,
                                 wrench_stamped_to_vector)
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.stamp import make_header, StampGuard, time_to_ns
from bubble_msgs_py.subscription import subscribe_decoded
from geometry_msgs.msg import Twist, TwistStamped, Vector3

# A stamp this far behind the newest is a clock that went back, not a late message.
CLOCK_JUMP_S = 1.0

PARAMETERS = [
    ParameterSpec('backend', 'pose', 'the driver interface commanded', choices=BACKENDS),
    ParameterSpec('rate', 100.0, 'command stream rate (Hz)', (1.0, 1000.0)),
    ParameterSpec('base_frame', contract.BASE_FRAME, "the driver's base frame id"),
    ParameterSpec('flange_frame', contract.FLANGE_FRAME,
                  'the flange (end-effector) link the driver measures and commands'),
    ParameterSpec('grasp_frame', contract.GRASP_FRAME, 'the grasp frame id of the deltas'),
    ParameterSpec('sensor_frame', contract.FORCE_SENSOR_FRAME,
                  "the force sensor's frame id of the driver's wrench"),
    ParameterSpec('calibration_file', '',
                  "calibration YAML with the arm section ('' = bubble_msgs_py's)"),
    AUTOSTART,
    *dataclass_parameters(GateLimits),
]


class ArmBridgeNode(ManagedNode):
    """Bridges the contract to an arm driver; see the module docstring."""

    def __init__(self):
        super().__init__('arm_bridge')
        self.param = declare_parameters(self, PARAMETERS)
        self.backend, self.gate = self.param('backend'), None
        self.health = InputHealth()
        self.held_logged = None
        self.deltas = 0
        self.stamp_guards = {}
        subscribe_decoded(self, contract.FLANGE_POSE, self._on_pose, self.health)
        subscribe_decoded(self, contract.SENSOR_WRENCH, self._on_wrench, self.health)
        subscribe_decoded(self, contract.CARTESIAN_DELTA_CMD, self._on_delta, self.health)
        self.pub = {topic.name: self.create_publisher(
            message_class(topic.msg_type), topic.name, to_rclpy(topic.qos))
            for topic in (contract.GRASP_POSE, contract.WRENCH, contract.DIAGNOSTICS)}
        command = contract.TARGET_POSE if self.backend == 'pose' else contract.TARGET_TWIST
        self.command_pub = self.create_lifecycle_publisher(
            message_class(command.msg_type), command.name, to_rclpy(command.qos))
        self.period = 1.0 / self.param('rate')
        self.create_timer(self.period, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        # autostart configures at start-up and activates once the driver's measurements
        # flow: the equilibrium starts at the measured pose, so there must be one
        self.activate_when_measured = self.param('autostart')

    # lifecycle

    def configure_node(self):
        path = self.param('calibration_file') or config_file('bubble_msgs_py',
                                                             'calibration.yaml')
        try:
            mounting = load_arm_mounting(path)
        except CalibrationError as err:
            raise StartupError(str(err)) from None
        limits = dataclass_from_parameters(GateLimits, self.param)
        self.gate = ArmGate(limits, mounting)
        self.stamp_guards = {name: StampGuard(CLOCK_JUMP_S * 1e9)
                             for name in ('pose', 'wrench', 'delta')}
        self.get_logger().info(f'arm bridge configured: {self.backend} backend, calibration '
                               f'{path}')

    def activate_node(self):
        try:
            self.gate.activate(time.monotonic())
        except GateError as err:
            raise StartupError(str(err)) from None
        self.held_logged = None
        self.get_logger().info('active: the equilibrium starts at the measured pose')

    def deactivate_node(self):
        target = self.gate.deactivate()
        # the last command, sent while the publisher is still active: hold where the arm is
        self._publish_command(target, [0.0] * 6)
        self.get_logger().info('inactive: holding at the measured pose')

    def cleanup_node(self):
        self.gate = None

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
            flange = pose_stamped_to_matrix(msg, expect_frame=self.param('base_frame'))
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad flange pose', err)
        if not self._in_order('pose', msg, 'flange pose'):
            return
        stamp = time_to_ns(msg.header.stamp)
        grasp = self.gate.measure_pose(flange, stamp / 1e9, time.monotonic())
        self.pub[contract.GRASP_POSE.name].publish(
            matrix_to_pose_stamped(grasp, stamp, self.param('base_frame')))

    def _on_wrench(self, msg):
        if self.gate is None:
            return
        try:
            wrench = wrench_stamped_to_vector(msg, expect_frame=self.param('sensor_frame'))
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad sensor wrench', err)
        if not self._in_order('wrench', msg, 'sensor wrench'):
            return
        was_held = self.gate.hold_cause is not None
        at_grasp = self.gate.measure_wrench(wrench, time.monotonic())
        if self.gate.hold_cause is not None and not was_held:
            # on this very message, not at the next tick: hold where the arm is
            self._publish_command(self.gate.target, [0.0] * 6)
        self._log_hold()
        self.pub[contract.WRENCH.name].publish(vector_to_wrench_stamped(
            at_grasp, time_to_ns(msg.header.stamp), self.param('grasp_frame')))

    def _on_delta(self, msg):
        if self.gate is None:
            return self.health.drop(self.get_logger(), 'delta while unconfigured')
        try:
            delta = transform_stamped_to_matrix(msg, expect_frame=self.param('grasp_frame'))
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad cartesian delta', err)
        age = self._age(msg)
        # a stale delta goes on to the gate, which refuses it as stale
        if age <= self.gate.limits.command_timeout and not self._in_order(
                'delta', msg, 'cartesian delta'):
            return
        try:
            bounds = self.gate.command(delta, age)
        except Refused as err:
            return self.health.drop(self.get_logger(), f'delta refused: {err}')
        self.deltas += 1
        for bound in bounds:
            if self.health.report(f'delta clamped: {bound}'):
                self.get_logger().warning(f'delta clamped by the {bound}')

    # outputs

    def _tick(self):
        if self.gate is None:
            return
        if self.activate_when_measured and not self.gate.stale(time.monotonic()):
            self.activate_when_measured = False
            self.trigger_activate()
        command = self.gate.tick(time.monotonic(), self.period)
        self._log_hold()
        if command is not None:
            self._publish_command(*command)

    def _publish_command(self, target, twist):
        stamp = self.get_clock().now().nanoseconds
        frame = self.param('base_frame')
        if self.backend == 'pose':
            if target is not None:
                self.command_pub.publish(matrix_to_pose_stamped(target, stamp, frame))
            return
        self.command_pub.publish(TwistStamped(
            header=make_header(stamp, frame),
            twist=Twist(linear=Vector3(x=float(twist[0]), y=float(twist[1]),
                                       z=float(twist[2])),
                        angular=Vector3(x=float(twist[3]), y=float(twist[4]),
                                        z=float(twist[5])))))

    def _log_hold(self):
        cause = self.gate.hold_cause
        if cause is not None and cause != self.held_logged:
            self.get_logger().error(f'held: {cause}; `deactivate`, then `activate` to go on')
            self.health.report(f'hold: {cause.split(":")[0]}')
        self.held_logged = cause

    def state_label(self):
        """Return 'unconfigured', 'inactive', 'active' or 'held'."""
        label = self.lifecycle_state()
        if label == 'active' and self.gate is not None and self.gate.hold_cause:
            return 'held'
        return label

    def _publish_diagnostics(self):
        state = self.state_label()
        values = {'state': state, 'backend': self.backend, 'deltas': self.deltas,
                  **self.health.values()}
        level, message = OK, state
        if self.gate is not None:
            now = time.monotonic()
            values['settled'] = self.gate.settled(now)
            stale = self.gate.stale(now)
            if stale:
                values['stale'] = stale
            if self.gate.hold_cause:
                level, message = ERROR, f'held: {self.gate.hold_cause}'
        self.pub[contract.DIAGNOSTICS.name].publish(diagnostic_array(
            [diagnostic_status('arm_bridge', level, message, values, 'arm bridge')],
            self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('arm_bridge', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(ArmBridgeNode, argv, run=lambda node: spin_managed(node, activate=False))


if __name__ == '__main__':
    raise SystemExit(main())
