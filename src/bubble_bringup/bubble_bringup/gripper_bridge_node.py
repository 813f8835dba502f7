"""`gripper_bridge`: the contract's grasp width to and from the gripper's driver.

    ros2 run bubble_bringup gripper_bridge --ros-args --params-file gripper_bridge.yaml
    ros2 lifecycle set /gripper_bridge configure; ros2 lifecycle set /gripper_bridge activate

A managed node. Commands: /gripper/width_cmd (std_msgs/Float64, grasp width in m) is
clamped to the calibration's `gripper` widths (`min_width`, never 0: at 0 the fingers
squeeze the membranes against each other; `max_width`) and sent, while the node is active
and the arm bridge does not hold (`/arm/held`), to the driver:

    joint_trajectory (default): a trajectory_msgs/JointTrajectory on
        /gripper/joint_trajectory for ros2_control's joint_trajectory_controller:
        `joint_names`, one point at the fingers' positions, reached `trajectory_time` s
        after the controller receives it (stamp zero: a trajectory stamped with this
        computer's clock would be refused by a controller whose clock is behind);
    gripper_action: a control_msgs/action/GripperCommand goal (position of the first
        joint, the calibration's `max_effort`) to `action_name`, for
        gripper_action_controller;
    parallel_gripper_action: a control_msgs/action/ParallelGripperCommand goal (a
        JointState of `joint_names` at their positions, effort `max_effort`) to
        `action_name`, for parallel_gripper_action_controller.

The action backends report each goal's end (succeeded, aborted, canceled; reached the goal
or stalled, and where) on /diagnostics; an abort is logged. When the arm bridge holds, the
fingers stop where they are (a trajectory to the measured width; the goal cancelled) and
width commands are dropped and counted ('arm held') until it no longer holds. A width
command while the node is not active is dropped and counted ('inactive').

Measurement: /gripper/joint_states (sensor_msgs/JointState) becomes /gripper/width
(Float64, m) in every state, since measuring commands nothing. The finger convention (per
finger or total gap, m or mm, offset, or a `finger_table` for revolute fingers) is
`bubble_msgs_py.gripper_joints`'s. Bad input is dropped and counted; /diagnostics once a
second.
"""

from bubble_msgs_py import contract
from bubble_msgs_py.action import width_to_grasp_width
from bubble_msgs_py.calibration import calibration_path, CalibrationError
from bubble_msgs_py.cell_limits import load_gripper_limits
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.gripper_joints import (clamp_grasp_width, FINGER_JOINTS, FingerConvention,
                                           grasp_width_to_joint_positions, gripper_command_goal,
                                           joint_positions_to_grasp_width, parse_finger_table,
                                           UNITS)
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, InputHealth, OK, WARN
from bubble_msgs_py.lifecycle import AUTOSTART, ManagedNode, spin_managed
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import ParameterSpec
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.subscription import subscribe_decoded
from builtin_interfaces.msg import Duration
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

# the action backends: the control_msgs action each sends, by its class name
ACTIONS = {'gripper_action': 'GripperCommand',
           'parallel_gripper_action': 'ParallelGripperCommand'}
BACKENDS = ('joint_trajectory', *ACTIONS)
# action_msgs/GoalStatus codes of a goal's end, as the counts name them
GOAL_ENDS = {4: 'succeeded', 5: 'canceled', 6: 'aborted'}

# every parameter of the node, declared in this order; config/gripper_bridge.yaml lists them
PARAMETERS = [
    ParameterSpec('backend', 'joint_trajectory',
                  "'joint_trajectory' (a position controller's JointTrajectory), "
                  "'gripper_action' (control_msgs GripperCommand) or "
                  "'parallel_gripper_action' (control_msgs ParallelGripperCommand)",
                  choices=BACKENDS),
    ParameterSpec('joint_names', list(FINGER_JOINTS),
                  "the driver's finger joints: one or two per finger, or one for the total "
                  'gap'),
    ParameterSpec('per_finger', True, "true: each joint is one finger's travel (grasp "
                  'width: twice one joint, or the sum of two); false: one joint is the whole '
                  'gap'),
    ParameterSpec('unit', 'm', "the joints' unit, 'm' or 'mm'", choices=tuple(UNITS)),
    ParameterSpec('offset', 0.0, 'm: the joint position at closed fingers (zero grasp '
                  "width), in metres whatever the joints' unit", (-1.0, 1.0)),
    ParameterSpec('finger_table', '', "revolute fingers: 'joint:width ...' pairs, the "
                  "joint's position (its unit, rad) and the grasp width (m) there, e.g. "
                  "'0.0:0.085 0.8:0.0'; '' = the linear convention above"),
    ParameterSpec('finger_tolerance', 0.002,
                  'm: a joint state whose fingers disagree by more is dropped', (0.0, 0.1)),
    ParameterSpec('trajectory_time', 0.5, 'joint_trajectory: seconds from receipt to reach '
                  'the commanded width (time_from_start of the one point)', (0.01, 60.0)),
    ParameterSpec('action_name', '/gripper_controller/gripper_cmd',
                  "the action backends: the controller's action name"),
    ParameterSpec('calibration_file', '',
                  "calibration YAML with the gripper section ('' = bubble_msgs_py's)"),
    AUTOSTART,
]


def trajectory_message(positions, convention, trajectory_time):
    """Return the JointTrajectory of one point at `positions` (driver's unit), in time s.

    Stamped zero: joint_trajectory_controller starts it on receipt.
    """
    seconds = int(trajectory_time)
    point = JointTrajectoryPoint(
        positions=[float(p) for p in positions],
        time_from_start=Duration(sec=seconds,
                                 nanosec=int(round((trajectory_time - seconds) * 1e9))))
    return JointTrajectory(joint_names=list(convention.joint_names), points=[point])


class GripperBridgeNode(ManagedNode):
    """Bridges the grasp width to a JointTrajectory or an action driver and back."""

    def __init__(self):
        super().__init__('gripper_bridge')
        self.param = declare_parameters(self, PARAMETERS)
        self.backend = self.param('backend')
        try:
            self.table = parse_finger_table(self.param('finger_table'))
            self.convention = self._convention()
        except ValueError as err:
            raise StartupError(f'bad finger convention: {err}') from None
        self.health = InputHealth()
        self.commands_sent = 0
        self.last_command, self.last_width, self.last_result = None, None, None
        self.max_effort, self.arm_held = None, False
        self._trajectory_pub = self._action_client = self._goal_type = None
        self._goal_handles = []
        self.pub = contract_publishers(self, [contract.GRIPPER_WIDTH, contract.DIAGNOSTICS])
        subscribe_decoded(self, contract.GRIPPER_WIDTH_CMD, self._on_width_cmd, self.health)
        subscribe_decoded(self, contract.GRIPPER_JOINT_STATES, self._on_joint_state,
                          self.health)
        subscribe_decoded(self, contract.ARM_HELD, self._on_arm_held, self.health)
        self.create_timer(1.0, self._publish_diagnostics)

    def _convention(self, limits=None):
        """Return the `FingerConvention` of the parameters, with the calibration's widths."""
        widths = {} if limits is None else {'min_width': limits.min_width,
                                            'max_width': limits.max_width}
        joint_table, width_table = zip(*self.table) if self.table else ((), ())
        return FingerConvention(
            self.param('joint_names'), self.param('per_finger'), self.param('unit'),
            self.param('offset'), finger_tolerance=self.param('finger_tolerance'),
            joint_table=joint_table, width_table=width_table, **widths)

    # lifecycle

    def configure_node(self):
        path = calibration_path(self.param('calibration_file'))
        try:
            limits = load_gripper_limits(path)
            self.convention = self._convention(limits)
        except (CalibrationError, ValueError) as err:
            raise StartupError(str(err)) from None
        self.max_effort = limits.max_effort
        if self.backend == 'joint_trajectory':
            topic = contract.GRIPPER_TRAJECTORY
            self._trajectory_pub = self.create_lifecycle_publisher(
                JointTrajectory, topic.name, to_rclpy(topic.qos))
            return
        name = ACTIONS[self.backend]
        try:  # control_msgs: apt's on the cell, built into the environment off it
            import control_msgs.action as actions
        except ImportError as err:
            raise StartupError(f'backend {self.backend} needs control_msgs: {err}') from None
        from rclpy.action import ActionClient
        self._goal_type = getattr(actions, name)
        self._action_client = ActionClient(self, self._goal_type, self.param('action_name'))

    def activate_node(self):
        if self._action_client is not None and not self._action_client.server_is_ready():
            self.get_logger().warning(f'no {ACTIONS[self.backend]} server at '
                                      f"{self.param('action_name')} yet")

    def deactivate_node(self):
        self._cancel_goals()

    def cleanup_node(self):
        if self._trajectory_pub is not None:
            self.destroy_lifecycle_publisher(self._trajectory_pub)
        if self._action_client is not None:
            self._action_client.destroy()
        self._trajectory_pub = self._action_client = self._goal_type = None

    def _cancel_goals(self):
        # the controllers hold the fingers where they are once their goal is cancelled
        for handle in self._goal_handles:
            handle.cancel_goal_async()
        self._goal_handles = []

    # commands

    def _on_width_cmd(self, msg):
        try:
            width = width_to_grasp_width(msg)
        except ContractError as err:
            return self.health.drop(self.get_logger(), 'bad width command', err)
        if not self.is_active():
            return self.health.drop(self.get_logger(), 'inactive',
                                    f'width command {width} m while {self.lifecycle_state()}')
        if self.arm_held:
            return self.health.drop(self.get_logger(), 'arm held',
                                    f'width command {width} m while the arm bridge holds')
        clamped = clamp_grasp_width(width, self.convention)
        if clamped.clamped and self.health.report('width command clamped'):
            low, high = self.convention.width_range
            self.get_logger().warning(f'width {width:.4f} m clamped to [{low}, {high}] m')
        self._command(clamped.width)
        self.commands_sent += 1
        self.last_command = clamped.width

    def _command(self, width):
        """Send a grasp width (m), already clamped, through the backend."""
        positions = grasp_width_to_joint_positions(width, self.convention)
        if self._trajectory_pub is not None:
            self._trajectory_pub.publish(trajectory_message(
                positions, self.convention, self.param('trajectory_time')))
            return
        if not self._action_client.server_is_ready():
            return self.health.drop(self.get_logger(), 'no action server',
                                    f"none at {self.param('action_name')}")
        goal = self._goal_type.Goal()
        if self.backend == 'gripper_action':
            goal.command.position, goal.command.max_effort = gripper_command_goal(
                width, self.convention, self.max_effort)
        else:
            goal.command = JointState(name=list(self.convention.joint_names),
                                      position=positions,
                                      effort=[self.max_effort] * len(positions))
        self._action_client.send_goal_async(goal).add_done_callback(self._on_goal_response)

    def _on_goal_response(self, future):
        handle = future.result()
        if not handle.accepted:
            return self.health.drop(self.get_logger(), 'goal rejected',
                                    f'the {ACTIONS[self.backend]} server refused a goal')
        if not self.is_active() or self.arm_held:  # accepted after a stop: hold as asked
            handle.cancel_goal_async()
            return
        # the newest goal preempts the older ones in the controller; keep only it
        self._goal_handles = [handle]
        handle.get_result_async().add_done_callback(self._on_goal_result)

    def _on_goal_result(self, future):
        response = future.result()
        end = GOAL_ENDS.get(response.status, f'status {response.status}')
        self.health.report(f'goal {end}')
        result = response.result
        if self.backend == 'gripper_action':
            where = f'position {result.position:.4g}, effort {result.effort:.3g}'
        else:
            where = f'positions {[round(p, 4) for p in result.state.position]}'
        reached = 'reached the goal' if result.reached_goal else 'short of it'
        stalled = ', stalled' if result.stalled else ''
        self.last_result = f'{end}: {reached}{stalled}; {where}'
        if end == 'aborted':
            self.get_logger().warning(f'{ACTIONS[self.backend]} goal {self.last_result}')

    def _on_arm_held(self, msg):
        held = bool(msg.data)
        if held and not self.arm_held:
            self._stop()
        self.arm_held = held

    def _stop(self):
        """Stop the fingers where they are: the arm holds."""
        if not self.is_active():
            return
        self.get_logger().warning('the arm bridge holds: the fingers stop, width commands '
                                  'wait until it no longer does')
        if self._trajectory_pub is not None:
            if self.last_width is not None:
                self._command(clamp_grasp_width(self.last_width, self.convention).width)
            return
        self._cancel_goals()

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
                  'commands sent': self.commands_sent, 'arm held': self.arm_held,
                  'last commanded width': 'none' if self.last_command is None
                  else self.last_command,
                  'last width': 'none' if self.last_width is None else self.last_width,
                  **self.health.values()}
        if self.last_result is not None:
            values['last goal'] = self.last_result
        level = OK if state == 'active' and not self.arm_held else WARN
        message = 'active, the arm held' if state == 'active' and self.arm_held else state
        self.pub[contract.DIAGNOSTICS.name].publish(diagnostic_array(
            [diagnostic_status('gripper_bridge', level, message, values, 'gripper')],
            self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('gripper_bridge', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(GripperBridgeNode, argv, run=spin_managed)


if __name__ == '__main__':
    raise SystemExit(main())
