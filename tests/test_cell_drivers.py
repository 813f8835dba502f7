"""The bridges over DDS against doubles of the real drivers: every fault, and the wiring.

The doubles (`driver_doubles`) do what FZI cartesian_controllers, the LBR FRI stack,
joint_trajectory_controller and the gripper action controllers document. Through every
fault the arm bridge's target stays within `max_step` of the measured flange (a driver
that follows it never sees a jump) and nothing snaps back to where the arm was.
"""

from pathlib import Path
import signal

from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.process_group import module_command, NodeProcess, parameter_value
from bubble_msgs_py.qos import to_rclpy
from diagnostic_msgs.msg import DiagnosticArray
from driver_doubles import (flange_pose, FziPoseController, GripperActionServer,
                            LbrTwistController, ParallelGripperActionServer,
                            TrajectoryGripper)
from geometry_msgs.msg import TransformStamped
from helpers import lifecycle_transition, spin_until
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
from rclpy.node import Node
from std_msgs.msg import Bool, Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[1] / 'src/bubble_bringup/config'
MAX_STEP = 0.05  # m, arm_bridge.yaml's
# m a target may lead the flange it reaches the double with: one command period of motion
# at the bridge's top speed, and the double's own lag behind it
LEAD = 0.01


# the doubles run in the test's own Python process, which a loaded machine may stall for
# longer than a real driver ever is: the deadman and the tracking watchdog wait longer
ARM_TIMEOUTS = {'state_timeout': 1.0, 'tracking_timeout': 3.0}


def bridge(node, parameters, remaps):
    """Start bridge `node` ('arm_bridge', 'gripper_bridge') with its shipped file on top."""
    if node == 'arm_bridge':
        parameters = {**ARM_TIMEOUTS, **parameters}
    args = ['--ros-args', '--params-file', str(CONFIG / f'{node}.yaml')]
    for name, value in parameters.items():
        args += ['-p', f'{name}:={parameter_value(value)}']
    for source, target in remaps.items():
        args += ['-r', f'{source}:={target}']
    return NodeProcess(node, module_command(f'bubble_bringup.{node}_node', *args))


class Probe(Node):
    """The controller's and the operator's side: deltas, widths, lifecycle, diagnostics."""

    def __init__(self, context, node):
        super().__init__('bridge_probe', context=context)
        self.node, self.status, self.held = node, {}, []
        self.delta_pub = self.create_publisher(
            TransformStamped, contract.CARTESIAN_DELTA_CMD.name,
            to_rclpy(contract.CARTESIAN_DELTA_CMD.qos))
        self.width_pub = self.create_publisher(
            Float64, contract.GRIPPER_WIDTH_CMD.name, to_rclpy(contract.GRIPPER_WIDTH_CMD.qos))
        self.held_pub = None
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self._on_status,
                                 to_rclpy(contract.DIAGNOSTICS.qos))
        self.create_subscription(Bool, contract.ARM_HELD.name,
                                 lambda msg: self.held.append(msg.data),
                                 to_rclpy(contract.ARM_HELD.qos))
        self.change = self.create_client(ChangeState, f'/{node}/change_state')
        self.get_state = self.create_client(GetState, f'/{node}/get_state')

    def _on_status(self, msg):
        for status in msg.status:
            if status.name == self.node:
                self.status = {'message': status.message,
                               **{kv.key: kv.value for kv in status.values}}

    def count(self, cause):
        return int(self.status.get(f'count {cause}', 0))

    def send_delta(self, dy=0.0, dz=0.0, frame=contract.GRASP_FRAME, ahead_s=0.0, nan=False):
        stamp = self.get_clock().now().nanoseconds + int(ahead_s * 1e9)
        msg = action_to_commands([0.02, dy, dz, 0.0], stamp)[1]
        msg.header.frame_id = frame
        if nan:
            msg.transform.translation.z = float('nan')
        self.delta_pub.publish(msg)

    def refuses_bad_deltas(self, nodes):
        """Send a delta in the wrong frame, one with NaN, one from the future: each dropped."""
        self.send_delta(dz=-0.01, frame=contract.BASE_FRAME)
        self.send_delta(dz=-0.01, nan=True)
        self.send_delta(dz=-0.01, ahead_s=5.0)
        assert wait(nodes, lambda: self.count('bad cartesian delta') == 2
                    and self.count('delta refused: future-stamped command') == 1), self.status

    def holds_on_a_late_wrench(self, nodes, double, process):
        """Have `double` send a 100 N wrench stamped before its newest: the bridge holds."""
        double.publish_late_wrench([0.0, 0.0, 100.0, 0.0, 0.0, 0.0])
        assert wait(nodes, lambda: self.status.get('state') == 'held'), process.output
        assert 'wrench limit: force 100.0 N > 25 N (out of order)' in self.status['message']
        assert wait(nodes, lambda: self.held[-1:] == [True])

    def settled_deltas(self, nodes):
        """Return the bridge's count of deltas taken once two reports (1 Hz) agree."""
        for _ in range(20):
            taken = int(self.status.get('deltas', -1))
            wait(nodes, lambda: False, 1.2)
            if int(self.status.get('deltas', -1)) == taken:
                return taken
        raise AssertionError(f'the deltas taken never settled: {self.status}')

    def transition(self, nodes, transition_id):
        return lifecycle_transition(nodes, self.change, self.get_state, transition_id)


def wait(nodes, predicate, timeout=20):
    return spin_until(nodes, predicate, timeout)


def test_the_pose_backend_holds_an_fzi_controller_through_every_fault(rclpy_context):
    fzi = FziPoseController(rclpy_context)
    probe = Probe(rclpy_context, 'arm_bridge')
    nodes = [fzi, probe]
    process = bridge('arm_bridge', {'target_controller': 'fzi_double'}, {
        '/arm/target_pose': '/cartesian_motion_controller/target_frame',
        '/arm/sensor_wrench': '/ft_sensor/wrench'})
    stopped = False

    def state():
        return probe.status.get('state')

    def farthest(since=0):
        return fzi.farthest_target(since)

    def stayed_at(restart):
        """Return whether the arm stayed where the driver restarted it.

        The targets sent before the restart and still in flight may move it a little,
        toward where it was; the bridge's own targets, none.
        """
        return (np.linalg.norm(fzi.pose[:3, 3] - restart[:3, 3]) < 0.02
                and np.linalg.norm(fzi.targets[-1][0][:3, 3] - fzi.pose[:3, 3]) < 1e-3)
    try:
        assert probe.transition(nodes, Transition.TRANSITION_CONFIGURE), process.output
        assert process.wait_for_line('fzi_double: targets of tool0 in base_link', 5), (
            process.output)
        assert probe.transition(nodes, Transition.TRANSITION_ACTIVATE), process.output
        assert wait(nodes, lambda: len(fzi.targets) > 10), process.output
        assert fzi.dropped == 0  # every target in the controller's robot_base_link

        # a burst of 100 deltas (those the command queue keeps), then a 1 m one: the step
        # bound, the limits and the speed limit
        for _ in range(100):
            probe.send_delta(dz=0.01)
        taken = probe.settled_deltas(nodes)
        assert taken >= 10, probe.status
        probe.send_delta(dy=1.0)
        assert wait(nodes, lambda: int(probe.status['deltas']) == taken + 1), probe.status
        wait(nodes, lambda: False, 1.0)
        top = fzi.pose[2, 3] - 0.2  # the grasp hangs 0.2 m below the flange
        assert top <= 0.45 + 1e-6  # the calibration's grasp box
        probe.refuses_bad_deltas(nodes)
        # an over-limit wrench overtaken by a calm one: it holds all the same
        probe.holds_on_a_late_wrench(nodes, fzi, process)
        # held, the driver restarts with the arm 0.1 m away: the target goes with it
        since = len(fzi.targets)
        fzi.restart(flange_pose(y=0.1))
        assert wait(nodes, lambda: len(fzi.targets) > since + 50)
        assert farthest(since) <= LEAD
        assert stayed_at(flange_pose(y=0.1))

        # active, the driver restarts elsewhere: held at the jump, re-synced
        assert probe.transition(nodes, Transition.TRANSITION_DEACTIVATE)
        assert probe.transition(nodes, Transition.TRANSITION_ACTIVATE), process.output
        assert wait(nodes, lambda: state() == 'active')
        since = len(fzi.targets)
        fzi.restart(flange_pose(y=0.0))
        assert wait(nodes, lambda: state() == 'held'), probe.status
        assert probe.status['message'].startswith('held: pose jump: the measured flange moved')
        assert wait(nodes, lambda: len(fzi.targets) > since + 20)
        assert farthest(since) <= LEAD and stayed_at(flange_pose(y=0.0))

        # tf goes silent: the deadman holds, and no stale pose is streamed meanwhile
        assert probe.transition(nodes, Transition.TRANSITION_DEACTIVATE)
        assert probe.transition(nodes, Transition.TRANSITION_ACTIVATE), process.output
        assert wait(nodes, lambda: state() == 'active')
        fzi.tf_on = False
        assert wait(nodes, lambda: state() == 'held'), probe.status
        assert probe.status['message'].startswith('held: deadman: no measured pose')
        since = len(fzi.targets)
        wait(nodes, lambda: False, 1.0)
        assert len(fzi.targets) == since

        # the driver's clock jumps 10 s back: its stream is taken again after a few poses
        fzi.clock_offset_ns, fzi.tf_on = -10 * 10**9, True
        assert probe.transition(nodes, Transition.TRANSITION_DEACTIVATE)
        for _ in range(20):  # activation needs fresh measurements again
            if probe.transition(nodes, Transition.TRANSITION_ACTIVATE):
                break
            wait(nodes, lambda: False, 0.5)
        assert wait(nodes, lambda: state() == 'active'), process.output

        # SIGINT: the hold goes out first (the measured pose), then /arm/held
        since = len(fzi.targets)
        process.send_signal(signal.SIGINT)
        # the driver runs on meanwhile: what a writer sent before it left is taken
        assert wait(nodes, lambda: process.process.poll() is not None, 20)
        assert process.wait(5) == 0, process.output
        stopped = True
        assert wait(nodes, lambda: probe.held[-1:] == [True], 5)
        assert len(fzi.targets) > since
        assert 'SIGINT: holding, then exiting' in process.output
        assert farthest() <= MAX_STEP + LEAD, 'a target far from the arm reached the driver'
        assert 'Traceback' not in process.output
    finally:
        fzi.destroy_node()
        probe.destroy_node()
        if not stopped:
            process.stop()


def test_configure_refuses_frames_an_fzi_controller_would_drop(rclpy_context):
    fzi = FziPoseController(rclpy_context)
    probe = Probe(rclpy_context, 'arm_bridge')
    process = bridge('arm_bridge', {'target_controller': 'fzi_double',
                                    'base_frame': 'world'}, {})
    try:
        assert not probe.transition([fzi, probe], Transition.TRANSITION_CONFIGURE)
        assert process.wait_for_line("fzi_double takes targets of robot_base_link 'base_link', "
                                     "but base_frame is 'world'", 10), process.output
    finally:
        fzi.destroy_node()
        probe.destroy_node()
        assert process.stop() == 0, process.output


def test_the_unstamped_twist_backend_holds_an_lbr_through_every_fault(rclpy_context):
    lbr = LbrTwistController(rclpy_context)
    probe = Probe(rclpy_context, 'arm_bridge')
    nodes = [lbr, probe]
    process = bridge('arm_bridge', {'backend': 'twist', 'twist_stamped': False},
                     {'/arm/target_twist': '/lbr/command/twist',
                      '/arm/sensor_wrench': '/ft_sensor/wrench'})
    stopped = False

    def state():
        return probe.status.get('state')

    def zeros_since(since):
        """Return whether every twist after the first `since` + 1 is zero, and some came."""
        later = lbr.twists[since + 1:]
        return len(later) > 20 and not np.any(np.array(later))

    def reactivate(deactivate=True):
        assert not deactivate or probe.transition(nodes, Transition.TRANSITION_DEACTIVATE)
        # 0.2 s without commands stop the stack for good: its operator restarts it in place
        wait(nodes, lambda: False, 0.3)  # once the bridge's last twist has landed
        lbr.restart(lbr.pose)
        for _ in range(20):  # activation needs fresh measurements
            if probe.transition(nodes, Transition.TRANSITION_ACTIVATE):
                break
            wait(nodes, lambda: False, 0.5)
        assert wait(nodes, lambda: state() == 'active'), process.output
    try:
        assert probe.transition(nodes, Transition.TRANSITION_CONFIGURE), process.output
        assert probe.transition(nodes, Transition.TRANSITION_ACTIVATE), process.output
        assert wait(nodes, lambda: len(lbr.twists) > 10), process.output
        start = lbr.pose[1, 3]
        probe.send_delta(dy=0.02)  # grasp +y is the flange's -y (it points down)
        assert wait(nodes, lambda: abs(lbr.pose[1, 3] - start) > 0.015), process.output

        # a burst of 100 deltas, then a 1 m one: the step bound, the limits, the speed limit
        for _ in range(100):
            probe.send_delta(dz=0.01)
        taken = probe.settled_deltas(nodes)
        probe.send_delta(dy=1.0)
        assert wait(nodes, lambda: int(probe.status['deltas']) == taken + 1), probe.status
        wait(nodes, lambda: False, 1.5)
        assert lbr.pose[2, 3] - 0.2 <= 0.45 + 1e-3  # the calibration's grasp box
        probe.refuses_bad_deltas(nodes)
        # an over-limit wrench overtaken by a calm one: held, and zeros keep the stack alive
        probe.holds_on_a_late_wrench(nodes, lbr, process)
        since = len(lbr.twists)
        # held, the driver restarts with the arm 0.1 m away: nothing moves it back
        restart = flange_pose(y=0.1)
        lbr.restart(restart)
        assert wait(nodes, lambda: zeros_since(since)), process.output
        assert lbr.error is None and np.allclose(lbr.pose, restart)

        # inactive, the bridge sends nothing: the stack stops on its own timeout
        assert probe.transition(nodes, Transition.TRANSITION_DEACTIVATE)
        assert wait(nodes, lambda: lbr.error == 'command timed out', 5)
        lbr.restart(flange_pose(y=0.0))  # moved while it was down
        wait(nodes, lambda: False, 0.5)  # its pose on /tf before activation takes it

        # active, the driver restarts elsewhere: held at the jump, zeros, no snap back
        reactivate(deactivate=False)
        wait(nodes, lambda: False, 0.5)
        since = len(lbr.twists)
        lbr.restart(restart)
        assert wait(nodes, lambda: state() == 'held'), probe.status
        assert probe.status['message'].startswith('held: pose jump: the measured flange moved')
        since = len(lbr.twists)
        assert wait(nodes, lambda: zeros_since(since))
        assert np.linalg.norm(lbr.pose[:3, 3] - restart[:3, 3]) < 0.01

        # tf goes silent: the deadman holds, and the zeros go on
        reactivate()
        lbr.tf_on = False
        assert wait(nodes, lambda: state() == 'held'), probe.status
        assert probe.status['message'].startswith('held: deadman: no measured pose')
        since = len(lbr.twists)
        assert wait(nodes, lambda: zeros_since(since)) and lbr.error is None

        # the driver's clock jumps 10 s back: its stream is taken again after a few poses
        lbr.clock_offset_ns, lbr.tf_on = -10 * 10**9, True
        reactivate()
        since = len(lbr.twists)

        # SIGINT: a zero twist goes out first, then /arm/held
        assert wait(nodes, lambda: len(lbr.twists) > since + 20) and lbr.error is None
        since = len(lbr.twists)
        process.send_signal(signal.SIGINT)
        assert wait(nodes, lambda: process.process.poll() is not None, 20)
        assert process.wait(5) == 0, process.output
        stopped = True
        assert wait(nodes, lambda: probe.held[-1:] == [True], 5)
        assert len(lbr.twists) > since and not np.any(lbr.twists[-1])
        assert 'SIGINT: holding, then exiting' in process.output
        twists = np.array(lbr.twists)
        assert np.max(np.linalg.norm(twists[:, :3], axis=1)) <= 0.1 + 1e-9  # max_linear_speed
        assert np.max(np.linalg.norm(twists[:, 3:], axis=1)) <= 1.0 + 1e-9  # max_angular_speed
        assert 'Traceback' not in process.output
    finally:
        lbr.destroy_node()
        probe.destroy_node()
        if not stopped:
            process.stop()


def test_joint_trajectories_start_on_receipt_whatever_the_controller_clock(rclpy_context):
    # a Robotiq-style knuckle, on a controller whose clock is 5 s ahead of the bridge's
    gripper = TrajectoryGripper(rclpy_context, joints=('finger_joint',), positions=0.0)
    gripper.clock_offset_ns = 5 * 10**9
    probe = Probe(rclpy_context, 'gripper_bridge')
    nodes = [gripper, probe]
    process = bridge('gripper_bridge', {
        'joint_names': ['finger_joint'], 'autostart': True, 'trajectory_time': 0.2,
        'finger_table': '0.0:0.085 0.2:0.07 0.4:0.05 0.6:0.026 0.8:0.0'}, {
        '/gripper/joint_trajectory': '/gripper_controller/joint_trajectory',
        '/gripper/joint_states': '/joint_states'})
    try:
        assert wait(nodes, lambda: probe.status.get('state') == 'active', 30), process.output
        probe.width_pub.publish(Float64(data=0.05))
        assert wait(nodes, lambda: abs(gripper.positions[0] - 0.4) < 1e-9), process.output
        assert gripper.rejected == 0
        assert wait(nodes, lambda: probe.status.get('last width') == '0.05')
        # what a trajectory stamped with the bridge's clock gets from this controller
        late = JointTrajectory(joint_names=['finger_joint'],
                               points=[JointTrajectoryPoint(positions=[0.2])])
        late.header.stamp = probe.get_clock().now().to_msg()
        late.points[0].time_from_start.nanosec = 200_000_000
        stale = probe.create_publisher(JointTrajectory, '/gripper_controller/joint_trajectory',
                                       10)
        assert wait(nodes, lambda: stale.publish(late) or gripper.rejected > 0, 10)
    finally:
        gripper.destroy_node()
        probe.destroy_node()
        assert process.stop() == 0, process.output


@pytest.mark.parametrize('backend, server', [('gripper_action', GripperActionServer),
                                             ('parallel_gripper_action',
                                              ParallelGripperActionServer)])
def test_gripper_actions_report_their_ends_and_stop_when_the_arm_holds(rclpy_context, backend,
                                                                       server):
    double = server(rclpy_context)
    probe = Probe(rclpy_context, 'gripper_bridge')
    held = probe.create_publisher(Bool, contract.ARM_HELD.name,
                                  to_rclpy(contract.ARM_HELD.qos))
    nodes = [double, probe]
    process = bridge('gripper_bridge', {'backend': backend, 'autostart': True}, {})
    try:
        assert wait(nodes, lambda: probe.status.get('state') == 'active', 30), process.output
        # until the bridge has found the server (its first goals are dropped before)
        assert wait(nodes, lambda: probe.width_pub.publish(Float64(data=0.04))
                    or double.goals, 20), probe.status
        assert wait(nodes, lambda: probe.count('goal succeeded') >= 1), probe.status
        assert double.goals[0] == pytest.approx((0.04, 20.0))  # the calibration's effort
        wait(nodes, lambda: False, 0.5)
        sent = len(double.goals)
        double.object_width = 0.03  # a tool between the fingers: closing on it stalls
        probe.width_pub.publish(Float64(data=0.02))
        assert wait(nodes, lambda: probe.count('goal aborted') == 1), probe.status
        assert probe.status['last goal'].startswith('aborted: short of it, stalled')
        assert process.wait_for_line('goal aborted: short of it, stalled', 5), process.output
        probe.width_pub.publish(Float64(data=0.0))  # never below the calibration's 5 mm
        assert wait(nodes, lambda: len(double.goals) == sent + 2)
        assert double.goals[-1][0] == pytest.approx(0.005)
        held.publish(Bool(data=True))
        assert wait(nodes, lambda: probe.status.get('arm held') == 'True')
        probe.width_pub.publish(Float64(data=0.035))
        assert wait(nodes, lambda: probe.count('arm held') == 1)
        assert len(double.goals) == sent + 2
    finally:
        double.destroy_node()
        probe.destroy_node()
        assert process.stop() == 0, process.output
