"""`gripper_bridge`: the contract's grasp width to and from the gripper's driver.

    ros2 run bubble_bringup gripper_bridge --ros-args --params-file gripper_bridge.yaml
    ros2 lifecycle set /gripper_bridge configure; ros2 lifecycle set /gripper_bridge activate

A managed node. Commands: /gripper/width_cmd (std_msgs/Float64, grasp width in m) is
clamped to [min_width, max_width] and sent, while the node is active, to the driver:

    joint_trajectory (default): a trajectory_msgs/JointTrajectory on
        /gripper/joint_trajectory for a ros2_control position controller: `joint_names`,
        one point at the fingers' positions, reached `trajectory_time` s from now;
    gripper_action: a control_msgs/action/GripperCommand goal (position of the first
        joint, `max_effort`) to `action_name`, for gripper_action_controller; needs
        control_msgs, which only the cell's ROS 2 install has.

A width command while the node is not active is dropped and counted ('inactive').
Measurement: /gripper/joint_states (sensor_msgs/JointState) becomes /gripper/width
(Float64, m) in every state, since measuring commands nothing. The finger convention
(per finger or total gap, m or mm, offset) is `bubble_msgs_py.gripper_joints`'s. Bad input
is dropped and counted; /diagnostics once a second.
"""

from bubble_msgs_py import contract
from bubble_msgs_py.action import width_to_grasp_width
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.gripper_joints import (clamp_grasp_width, FINGER_JOINTS, FingerConvention,
                                           grasp_width_to_joint_positions, gripper_command_goal,
                                           joint_positions_to_grasp_width, UNITS)
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, InputHealth, OK, WARN
from bubble_msgs_py.lifecycle import AUTOSTART, ManagedNode, spin_managed
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import ParameterSpec
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.subscription import subscribe_decoded
from builtin_interfaces.msg import Duration
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

BACKENDS = ('joint_trajectory', 'gripper_action')

# every parameter of the node, declared in this order; config/gripper_bridge.yaml lists them
PARAMETERS = [
    ParameterSpec('backend', 'joint_trajectory',
                  "'joint_trajectory' (a position controller's JointTrajectory) or "
                  "'gripper_action' (control_msgs GripperCommand)", choices=BACKENDS),
    ParameterSpec('joint_names', list(FINGER_JOINTS),
                  "the driver's finger joints: one or two per finger, or one for the total "
                  'gap'),
    ParameterSpec('per_finger', True, "true: each joint is one finger's travel (grasp "
                  'width: twice one joint, or the sum of two); false: one joint is the whole '
                  'gap'),
    ParameterSpec('unit', 'm', "the joints' unit, 'm' or 'mm'", choices=tuple(UNITS)),
    ParameterSpec('offset', 0.0, 'm: the joint position at closed fingers (zero grasp '
                  "width), in metres whatever the joints' unit", (-1.0, 1.0)),
    ParameterSpec('min_width', 0.0, 'm: smaller commanded grasp widths are clamped to it',
                  (0.0, 1.0)),
    ParameterSpec('max_width', 0.1, 'm: larger commanded grasp widths are clamped to it',
                  (0.0, 1.0)),
    ParameterSpec('finger_tolerance', 0.002,
                  'm: a joint state whose fingers disagree by more is dropped', (0.0, 0.1)),
    ParameterSpec('max_effort', 20.0, "gripper_action: the goal's max_effort (N)",
                  (0.0, 10000.0)),
    ParameterSpec('trajectory_time', 0.5, 'joint_trajectory: seconds from now to reach the '
                  'commanded width (time_from_start of the one point)', (0.01, 60.0)),
    ParameterSpec('action_name', '/gripper_controller/gripper_cmd',
                  "gripper_action: the GripperCommand action's name"),
    AUTOSTART,
]


def trajectory_message(positions, convention, trajectory_time, stamp):
    """Return the JointTrajectory of one point at `positions` (driver's unit), in time s."""
    seconds = int(trajectory_time)
    point = JointTrajectoryPoint(
        positions=[float(p) for p in positions],
        time_from_start=Duration(sec=seconds,
                                 nanosec=int(round((trajectory_time - seconds) * 1e9))))
    msg = JointTrajectory(joint_names=list(convention.joint_names), points=[point])
    msg.header.stamp = stamp
    return msg


class GripperBridgeNode(ManagedNode):
    """Bridges the grasp width to a JointTrajectory or GripperCommand driver and back."""

    def __init__(self):
        super().__init__('gripper_bridge')
        self.param = declare_parameters(self, PARAMETERS)
        self.backend = self.param('backend')
        try:
            self.convention = FingerConvention(
                self.param('joint_names'), self.param('per_finger'), self.param('unit'),
                self.param('offset'), self.param('min_width'), self.param('max_width'),
                self.param('finger_tolerance'))
        except ValueError as err:
            raise StartupError(f'bad finger convention: {err}') from None
        self.health = InputHealth()
        self.commands_sent = 0
        self.last_command, self.last_width = None, None
        self._trajectory_pub = self._action_client = self._goal_type = None
        self._goal_handles = []
        self.pub = contract_publishers(self, [contract.GRIPPER_WIDTH, contract.DIAGNOSTICS])
        subscribe_decoded(self, contract.GRIPPER_WIDTH_CMD, self._on_width_cmd, self.health)
        subscribe_decoded(self, contract.GRIPPER_JOINT_STATES, self._on_joint_state,
                          self.health)
        self.create_timer(1.0, self._publish_diagnostics)

    # lifecycle

    def configure_node(self):
        if self.backend == 'joint_trajectory':
            topic = contract.GRIPPER_TRAJECTORY
            self._trajectory_pub = self.create_lifecycle_publisher(
                JointTrajectory, topic.name, to_rclpy(topic.qos))
            return
        try:  # only the cell has control_msgs; the rest of the bridge works without it
            from control_msgs.action import GripperCommand
        except ImportError as err:
            raise StartupError(f"backend gripper_action needs control_msgs (the cell's ROS 2 "
                               f'install): {err}') from None
        from rclpy.action import ActionClient
        self._goal_type = GripperCommand
        self._action_client = ActionClient(self, GripperCommand, self.param('action_name'))

    def activate_node(self):
        if self._action_client is not None and not self._action_client.server_is_ready():
            self.get_logger().warning(f'no GripperCommand server at '
                                      f"{self.param('action_name')} yet")

    def deactivate_node(self):
        # the controller holds the fingers where they are once its goal is cancelled
        for handle in self._goal_handles:
            handle.cancel_goal_async()
        self._goal_handles = []

    def cleanup_node(self):
        if self._trajectory_pub is not None:
            self.destroy_lifecycle_publisher(self._trajectory_pub)
        if self._action_client is not None:
            self._action_client.destroy()
        self._trajectory_pub = self._action_client = self._goal_type = None

    # commands

    def _on_width_cmd(self, msg):
        try:
            width = width_to_grasp_width(msg)
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad width command', err)
        if not self.is_active():
            return self.health.drop(self.get_logger(), 'inactive',
                                    f'width command {width} m while {self.lifecycle_state()}')
        clamped = clamp_grasp_width(width, self.convention)
        if clamped.clamped and self.health.report('width command clamped'):
            self.get_logger().warning(
                f'width {width:.4f} m clamped to [{self.convention.min_width}, '
                f'{self.convention.max_width}] m')
        if self._trajectory_pub is not None:
            positions = grasp_width_to_joint_positions(clamped.width, self.convention)
            self._trajectory_pub.publish(trajectory_message(
                positions, self.convention, self.param('trajectory_time'),
                self.get_clock().now().to_msg()))
        else:
            self._send_goal(clamped.width)
        self.commands_sent += 1
        self.last_command = clamped.width

    def _send_goal(self, width):
        if not self._action_client.server_is_ready():
            return self.health.drop(self.get_logger(), 'no action server',
                                    f"none at {self.param('action_name')}")
        goal = self._goal_type.Goal()
        goal.command.position, goal.command.max_effort = gripper_command_goal(
            width, self.convention, self.param('max_effort'))
        self._action_client.send_goal_async(goal).add_done_callback(self._on_goal_response)

    def _on_goal_response(self, future):
        handle = future.result()
        if not handle.accepted:
            return self.health.drop(self.get_logger(), 'goal rejected',
                                    'the GripperCommand server refused a goal')
        if not self.is_active():  # accepted after a deactivation: hold as asked
            handle.cancel_goal_async()
            return
        # the newest goal preempts the older ones in the controller; keep only it
        self._goal_handles = [handle]

    # measurement

    def _on_joint_state(self, msg):
        try:
            width = joint_positions_to_grasp_width(msg.name, msg.position, self.convention)
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad joint state', err)
        self.last_width = width
        self.pub[contract.GRIPPER_WIDTH.name].publish(Float64(data=width))

    # health

    def _publish_diagnostics(self):
        state = self.lifecycle_state()
        values = {'state': state, 'backend': self.backend,
                  'commands sent': self.commands_sent,
                  'last commanded width': 'none' if self.last_command is None
                  else self.last_command,
                  'last width': 'none' if self.last_width is None else self.last_width,
                  **self.health.values()}
        level = OK if state == 'active' else WARN
        self.pub[contract.DIAGNOSTICS.name].publish(diagnostic_array(
            [diagnostic_status('gripper_bridge', level, state, values, 'gripper')],
            self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('gripper_bridge', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(GripperBridgeNode, argv, run=spin_managed)


if __name__ == '__main__':
    raise SystemExit(main())
