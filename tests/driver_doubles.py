"""Doubles of the cell's real drivers, from their documented behaviour, not from our simulator.

Each double does what its driver's documentation and source say it does at the interface
the bridges meet, and keeps what it received so that a test can judge the bridge by it:

- `FziPoseController`: FZI cartesian_controllers (motion or compliance controller). Takes
  a geometry_msgs/PoseStamped of its `end_effector_link` on `<controller>/target_frame`
  and drops one whose frame_id is not its `robot_base_link` (both ROS parameters of the
  controller); it moves the end effector toward the latest target itself. It publishes no
  measured pose topic: the arm is on /tf (robot_state_publisher from the joint states).
- `LbrTwistController`: lbr_fri_ros2_stack's twist command. Takes an unstamped
  geometry_msgs/Twist of the flange in the base frame on `command/twist`; 0.2 s after the
  commands stop it goes into error and stops for good. The arm is on /tf.
- `TrajectoryGripper`: ros2_control's joint_trajectory_controller on the finger joints.
  Refuses a trajectory whose stamp is non-zero and whose stamp plus its last point's
  time_from_start is already past on the controller's own clock (which may be behind or
  ahead of the bridge's); a zero stamp starts on receipt. Joint states on /joint_states.
- `GripperActionServer`: gripper_action_controller's control_msgs GripperCommand action,
  and `ParallelGripperActionServer`: parallel_gripper_action_controller's
  ParallelGripperCommand. A goal that closes on an object stalls there and, stalling not
  being allowed, is aborted.

A force-torque sensor driver publishes the wrench (WrenchStamped in its frame) beside
the arm's driver: `ArmDouble.wrench`.
"""

import math

from bubble_msgs_py.se3 import (axis_angle_to_matrix, make_transform, matrix_to_axis_angle,
                                matrix_to_quaternion, quaternion_to_matrix)
from builtin_interfaces.msg import Time
from control_msgs.action import GripperCommand, ParallelGripperCommand
from geometry_msgs.msg import (PoseStamped, Quaternion, Transform, TransformStamped, Twist,
                               Vector3, Wrench, WrenchStamped)
import numpy as np
from rclpy.action import ActionServer, CancelResponse
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory

RATE = 100.0  # Hz of the doubles' state streams
FLANGE_DOWN = np.diag([1.0, -1.0, -1.0])  # the flange pointing down at the table
STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def flange_pose(y=0.0, z=0.4):
    """Return a T_base_flange (4, 4) of the flange pointing down at the table."""
    return make_transform(FLANGE_DOWN, [0.0, y, z])


def _stamp(ns):
    ns = max(int(ns), 0)
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def _transform(matrix):
    x, y, z, w = matrix_to_quaternion(matrix[:3, :3])
    return Transform(translation=Vector3(x=float(matrix[0, 3]), y=float(matrix[1, 3]),
                                         z=float(matrix[2, 3])),
                     rotation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)))


def pose_matrix(msg):
    """Return T (4, 4) of a geometry_msgs/Pose, as a driver reads it (no checks)."""
    q = msg.orientation
    return make_transform(quaternion_to_matrix([q.x, q.y, q.z, q.w]),
                          [msg.position.x, msg.position.y, msg.position.z])


class ArmDouble(Node):
    """What every arm driver here shares: the flange on /tf, the F/T sensor's wrench.

    Attributes a test sets: `pose` (T_base_flange), `wrench` (6,) in the sensor frame,
    `tf_on` (False: /tf goes silent), `clock_offset_ns` (the driver's clock against this
    computer's: a clock jump).
    """

    def __init__(self, name, context, base_frame='base_link', flange_frame='tool0',
                 sensor_frame='ft_sensor'):
        super().__init__(name, context=context)
        self.base_frame, self.flange_frame, self.sensor_frame = (base_frame, flange_frame,
                                                                 sensor_frame)
        self.pose, self.wrench = flange_pose(), np.zeros(6)
        self.tf_on, self.clock_offset_ns = True, 0
        self.tf_pub = self.create_publisher(TFMessage, '/tf', 100)
        self.static_pub = self.create_publisher(TFMessage, '/tf_static', STATIC_QOS)
        self.wrench_pub = self.create_publisher(WrenchStamped, '/ft_sensor/wrench', 10)
        # the sensor hangs 50 mm below the flange, axes as the flange's (the calibration's)
        self.static_pub.publish(TFMessage(transforms=[TransformStamped(
            header=Header(stamp=_stamp(self.now_ns()), frame_id=flange_frame),
            child_frame_id=sensor_frame,
            transform=_transform(make_transform(translation=[0.0, 0.0, 0.05])))]))
        self.create_timer(1.0 / RATE, self._state)

    def now_ns(self):
        """Return the driver's clock (ns)."""
        return self.get_clock().now().nanoseconds + self.clock_offset_ns

    def restart(self, pose):
        """Restart the driver with the arm at `pose` (moved while it was down)."""
        self.pose = np.array(pose, dtype=np.float64)

    def move(self, dt):
        """Advance the arm `dt` s; the drivers override it."""

    def _state(self):
        self.move(1.0 / RATE)
        stamp = _stamp(self.now_ns())
        if self.tf_on:
            self.tf_pub.publish(TFMessage(transforms=[TransformStamped(
                header=Header(stamp=stamp, frame_id=self.base_frame),
                child_frame_id=self.flange_frame, transform=_transform(self.pose))]))
        self.publish_wrench(self.wrench, stamp)

    def publish_wrench(self, wrench, stamp=None, frame=None):
        """Publish a wrench (6,), stamped `stamp` (builtin Time; now) in `frame` (sensor's)."""
        w = [float(v) for v in wrench]
        self.wrench_pub.publish(WrenchStamped(
            header=Header(stamp=stamp or _stamp(self.now_ns()),
                          frame_id=frame or self.sensor_frame),
            wrench=Wrench(force=Vector3(x=w[0], y=w[1], z=w[2]),
                          torque=Vector3(x=w[3], y=w[4], z=w[5]))))

    def publish_late_wrench(self, wrench, late_s=0.5):
        """Publish a wrench stamped `late_s` before the newest: one overtaken on the way."""
        self.publish_wrench(wrench, _stamp(self.now_ns() - late_s * 1e9))


class FziPoseController(ArmDouble):
    """FZI cartesian_controllers' motion controller; see the module docstring.

    `targets`: every accepted target with the measured flange and the time (ns) at its
    receipt; `dropped`: the count of targets in another frame than `robot_base_link`;
    `restarts`: when (ns) the driver restarted.
    """

    # s after a restart in which targets sent before it may still arrive (in flight)
    IN_FLIGHT_S = 0.3

    def __init__(self, context, controller='cartesian_motion_controller', gain=20.0,
                 max_speed=0.5):
        super().__init__('fzi_double', context)
        self.declare_parameter('robot_base_link', self.base_frame)
        self.declare_parameter('end_effector_link', self.flange_frame)
        self.gain, self.max_speed = gain, max_speed
        self.goal, self.targets, self.dropped, self.restarts = None, [], 0, []
        self.create_subscription(PoseStamped, f'/{controller}/target_frame', self._on_target,
                                 10)

    def restart(self, pose):
        """Restart at `pose`: a new controller starts where the arm is, with no target."""
        super().restart(pose)
        self.goal = None
        self.restarts.append(self.get_clock().now().nanoseconds)

    def _on_target(self, msg):
        if msg.header.frame_id != self.get_parameter('robot_base_link').value:
            self.dropped += 1
            return
        target = pose_matrix(msg.pose)
        self.targets.append((target, self.pose.copy(), self.get_clock().now().nanoseconds))
        self.goal = target

    def move(self, dt):
        if self.goal is None:
            return
        offset = self.goal[:3, 3] - self.pose[:3, 3]
        step = offset * min(1.0, self.gain * dt)
        if np.linalg.norm(step) > self.max_speed * dt:
            step *= self.max_speed * dt / np.linalg.norm(step)
        turn = matrix_to_axis_angle(self.goal[:3, :3] @ self.pose[:3, :3].T)
        self.pose[:3, :3] = axis_angle_to_matrix(turn * min(1.0, self.gain * dt)) @ (
            self.pose[:3, :3])
        self.pose[:3, 3] += step

    def farthest_target(self, since=0):
        """Return the largest distance (m) of an accepted target from the measured flange.

        Targets that arrived within `IN_FLIGHT_S` after a restart are left out: they were
        sent before the bridge could know of it.
        """
        def in_flight(at):
            return any(0 <= at - r <= self.IN_FLIGHT_S * 1e9 for r in self.restarts)
        return max((float(np.linalg.norm(t[:3, 3] - m[:3, 3]))
                    for t, m, at in self.targets[since:] if not in_flight(at)), default=0.0)


class LbrTwistController(ArmDouble):
    """lbr_fri_ros2_stack's twist command; see the module docstring.

    `twists`: every received (linear (3,), angular (3,)); `error`: why it stopped, or None.
    """

    TIMEOUT_S = 0.2

    def __init__(self, context, topic='/lbr/command/twist'):
        super().__init__('lbr_double', context)
        self.twists, self.error, self.velocity = [], None, np.zeros(6)
        self.last_command = None
        self.create_subscription(Twist, topic, self._on_twist, 10)

    def restart(self, pose):
        """Restart at `pose`: out of any error, at rest until the next command."""
        super().restart(pose)
        self.error, self.velocity, self.last_command = None, np.zeros(6), None

    def _on_twist(self, msg):
        if self.error is not None:
            return
        self.velocity = np.array([msg.linear.x, msg.linear.y, msg.linear.z,
                                  msg.angular.x, msg.angular.y, msg.angular.z])
        self.twists.append(self.velocity.copy())
        self.last_command = self.get_clock().now().nanoseconds

    def move(self, dt):
        if self.last_command is None or self.error is not None:
            return
        if self.get_clock().now().nanoseconds - self.last_command > self.TIMEOUT_S * 1e9:
            self.error, self.velocity = 'command timed out', np.zeros(6)
            return
        self.pose[:3, 3] += self.velocity[:3] * dt
        self.pose[:3, :3] = axis_angle_to_matrix(self.velocity[3:] * dt) @ self.pose[:3, :3]


class TrajectoryGripper(Node):
    """ros2_control joint_trajectory_controller on the fingers; see the module docstring.

    `clock_offset_ns`: the controller's clock against this computer's; `rejected`: the
    trajectories refused as past; `accepted`: the others' last positions.
    """

    def __init__(self, context, joints=('left_finger_joint', 'right_finger_joint'),
                 speed=0.05, positions=0.02, controller='gripper_controller'):
        super().__init__('trajectory_gripper_double', context=context)
        self.joints, self.speed = list(joints), speed
        self.positions = np.full(len(joints), positions, dtype=np.float64)
        self.goal, self.rejected, self.accepted = self.positions.copy(), 0, []
        self.clock_offset_ns = 0
        self.create_subscription(JointTrajectory, f'/{controller}/joint_trajectory',
                                 self._on_trajectory, 10)
        self.state_pub = self.create_publisher(JointState, '/joint_states', 10)
        self.create_timer(1.0 / RATE, self._state)

    def _on_trajectory(self, msg):
        now = self.get_clock().now().nanoseconds + self.clock_offset_ns
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        last = msg.points[-1].time_from_start
        end = stamp + last.sec * 10**9 + last.nanosec
        if stamp != 0 and end < now:
            self.rejected += 1  # "Received trajectory with non-zero start time ... in the past"
            return
        by_name = dict(zip(msg.joint_names, msg.points[-1].positions))
        self.goal = np.array([by_name.get(j, p) for j, p in zip(self.joints, self.positions)])
        self.accepted.append(self.goal.copy())

    def _state(self):
        step = np.clip(self.goal - self.positions, -self.speed / RATE, self.speed / RATE)
        self.positions += step
        self.state_pub.publish(JointState(
            header=Header(stamp=_stamp(self.get_clock().now().nanoseconds)),
            name=self.joints, position=[float(p) for p in self.positions]))


class _GripperAction(Node):
    """A gripper action controller: goals end at once, stalled on an object if one is there.

    `object_width`: m, the grasp width of an object between the fingers (0: none); each
    goal's (width asked, effort) is kept in `goals`; `cancels` counts cancel requests.
    """

    def __init__(self, name, context, action_type, action_name):
        super().__init__(name, context=context)
        self.object_width, self.goals, self.cancels = 0.0, [], 0
        self.server = ActionServer(self, action_type, action_name, self._execute,
                                   cancel_callback=self._cancel)

    def _cancel(self, goal_handle):
        self.cancels += 1
        return CancelResponse.ACCEPT

    def reach(self, width):
        """Return (width reached, stalled) closing toward `width` (m)."""
        if width < self.object_width:
            return self.object_width, True
        return width, False


class GripperActionServer(_GripperAction):
    """gripper_action_controller's GripperCommand: one joint, per finger (width / 2)."""

    def __init__(self, context, action_name='/gripper_controller/gripper_cmd'):
        super().__init__('gripper_action_double', context, GripperCommand, action_name)

    def _execute(self, goal_handle):
        command = goal_handle.request.command
        self.goals.append((2 * command.position, command.max_effort))
        width, stalled = self.reach(2 * command.position)
        result = GripperCommand.Result(position=width / 2, stalled=stalled,
                                       reached_goal=not stalled,
                                       effort=command.max_effort if stalled else 0.0)
        if stalled:
            goal_handle.abort()
        else:
            goal_handle.succeed()
        return result


class ParallelGripperActionServer(_GripperAction):
    """parallel_gripper_action_controller's ParallelGripperCommand on its joints."""

    def __init__(self, context, action_name='/gripper_controller/gripper_cmd'):
        super().__init__('parallel_gripper_double', context, ParallelGripperCommand,
                         action_name)

    def _execute(self, goal_handle):
        command = goal_handle.request.command
        self.goals.append((2 * command.position[0],
                           command.effort[0] if command.effort else math.nan))
        width, stalled = self.reach(2 * command.position[0])
        state = JointState(name=list(command.name), position=[width / 2] * len(command.name))
        result = ParallelGripperCommand.Result(state=state, stalled=stalled,
                                               reached_goal=not stalled)
        if stalled:
            goal_handle.abort()
        else:
            goal_handle.succeed()
        return result
