"""arm_bridge over DDS: the test is the arm's driver, measuring the flange and the wrench."""

import math

from bubble_bringup.cell_nodes import SIM_STATE_TIMEOUT_S
from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.pose import (matrix_to_pose_stamped, pose_stamped_to_matrix,
                                 vector_to_wrench_stamped)
from bubble_msgs_py.process_group import module_command, NodeProcess, ros_args
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.se3 import make_transform
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TransformStamped, TwistStamped, WrenchStamped
from helpers import lifecycle_transition, spin_until
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
from rclpy.node import Node

pytestmark = pytest.mark.ros

MODULE = 'bubble_bringup.arm_bridge_node'
FLANGE = make_transform(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 0.4])


class Driver(Node):
    """The arm's driver as the bridge sees it: measured flange pose and wrench at 100 Hz."""

    def __init__(self, context):
        super().__init__('fake_arm_driver', context=context)
        self.flange, self.wrench, self.measuring = FLANGE.copy(), np.zeros(6), True
        self.nan_pose, self.late_pose = False, False
        qos = to_rclpy(contract.SENSOR_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, contract.FLANGE_POSE.name, qos)
        self.wrench_pub = self.create_publisher(WrenchStamped, contract.SENSOR_WRENCH.name, qos)
        self.delta_pub = self.create_publisher(
            TransformStamped, contract.CARTESIAN_DELTA_CMD.name,
            to_rclpy(contract.CARTESIAN_DELTA_CMD.qos))
        self.targets, self.twists, self.grasp, self.status = [], [], [], {}
        self.create_subscription(PoseStamped, contract.TARGET_POSE.name, self.targets.append,
                                 to_rclpy(contract.TARGET_POSE.qos))
        self.create_subscription(TwistStamped, contract.TARGET_TWIST.name, self.twists.append,
                                 to_rclpy(contract.TARGET_TWIST.qos))
        self.create_subscription(PoseStamped, contract.GRASP_POSE.name, self.grasp.append, qos)
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self._on_status,
                                 to_rclpy(contract.DIAGNOSTICS.qos))
        self.change = self.create_client(ChangeState, '/arm_bridge/change_state')
        self.get_state = self.create_client(GetState, '/arm_bridge/get_state')
        self.create_timer(0.01, self._measure)

    def now_ns(self):
        return self.get_clock().now().nanoseconds

    def _measure(self):
        if not self.measuring:
            return
        stamp = self.now_ns()
        msg = matrix_to_pose_stamped(self.flange, stamp, contract.BASE_FRAME)
        if self.late_pose:  # one pose overtaken by the next: out of order
            self.late_pose = False
            msg = matrix_to_pose_stamped(self.flange, stamp - 5 * 10**8, contract.BASE_FRAME)
        if self.nan_pose:
            msg.pose.position.x = math.nan
        self.pose_pub.publish(msg)
        self.wrench_pub.publish(vector_to_wrench_stamped(self.wrench, stamp,
                                                         contract.FORCE_SENSOR_FRAME))

    def _on_status(self, msg):
        for status in msg.status:
            if status.name == 'arm_bridge':
                self.status = {'message': status.message,
                               **{kv.key: kv.value for kv in status.values}}

    def send_delta(self, dy=0.0, dz=0.0, frame=contract.GRASP_FRAME, stamp_ns=None):
        msg = action_to_commands([0.02, dy, dz, 0.0],
                                 self.now_ns() if stamp_ns is None else stamp_ns)[1]
        msg.header.frame_id = frame
        self.delta_pub.publish(msg)

    def transition(self, transition_id):
        return lifecycle_transition(self, self.change, self.get_state, transition_id)

    def state(self):
        future = self.get_state.call_async(GetState.Request())
        assert spin_until(self, future.done, 20)
        return future.result().current_state.label


def bridge(**parameters):
    # this test's driver publishes the flange pose; the simulated cell's is on /tf as well
    parameters.setdefault('pose_source', 'topic')
    return NodeProcess('arm_bridge', module_command(MODULE, *ros_args(parameters)))


def positions(messages):
    return np.array([pose_stamped_to_matrix(m)[:3, 3] for m in messages])


# s of the bridges' deadman here: the driver double runs in the test's own process, which a
# loaded machine stalls for longer than a real driver is ever silent
DOUBLE_STATE_TIMEOUT_S = 2.0


def test_the_pose_backend_is_gated_by_the_lifecycle_and_the_wrench_limit(rclpy_context):
    process = bridge(max_linear_speed=0.05, rate=100.0, state_timeout=DOUBLE_STATE_TIMEOUT_S)
    driver = Driver(rclpy_context)
    try:
        assert driver.get_state.wait_for_service(30), process.output
        assert driver.state() == 'unconfigured'
        assert spin_until(driver, lambda: driver.status.get('state') == 'unconfigured', 20)
        driver.send_delta(dz=-0.01)
        assert not driver.targets and not driver.grasp

        assert driver.transition(Transition.TRANSITION_CONFIGURE), process.output
        assert spin_until(driver, lambda: len(driver.grasp) > 5, 20), process.output
        grasp = pose_stamped_to_matrix(driver.grasp[-1], contract.BASE_FRAME)
        np.testing.assert_allclose(grasp[:3, 3], [0.0, 0.0, 0.2], atol=1e-9)
        driver.send_delta(dz=-0.01)
        assert spin_until(
            driver, lambda: driver.status.get('count delta refused: inactive') == '1', 20)
        assert not driver.targets  # inactive: nothing commanded

        assert driver.transition(Transition.TRANSITION_ACTIVATE), process.output
        assert spin_until(driver, lambda: len(driver.targets) > 5, 20)
        np.testing.assert_allclose(pose_stamped_to_matrix(driver.targets[-1]), FLANGE,
                                   atol=1e-9)

        # a delta: the target glides to it at the speed limit (0.5 mm a message)
        count = len(driver.targets)
        driver.send_delta(dz=-0.01)
        assert spin_until(driver, lambda: abs(positions(driver.targets[-1:])[0, 2] - 0.39)
                          < 1e-9, 20), driver.status
        path = positions(driver.targets[count:])[:, 2]
        # 0.5 mm a period of the stream; a message this loaded test process missed counts two
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                           for m in driver.targets[count:]])
        periods = np.maximum(1, np.round(np.diff(stamps) / 0.01))
        assert np.all(np.abs(np.diff(path)) <= 0.05 / 100.0 * periods + 1e-9)
        assert np.sum(np.abs(np.diff(path)) > 1e-6) >= 15  # about 20 steps, not a jump

        # bad input is dropped and counted; poses that stay bad are no poses: the deadman
        driver.send_delta(dz=-0.01, stamp_ns=driver.now_ns() - 5 * 10**9)
        assert spin_until(
            driver, lambda: driver.status.get('count delta refused: stale command') == '1', 20)
        driver.late_pose = True
        assert spin_until(
            driver, lambda: driver.status.get('count out-of-order flange pose') == '1', 20)
        driver.send_delta(dz=-0.01, frame=contract.BASE_FRAME)
        driver.nan_pose = True
        assert spin_until(driver, lambda: driver.status.get('count bad cartesian delta') == '1'
                          and int(driver.status.get('count bad flange pose', 0)) > 0
                          and driver.status.get('state') == 'held', 20)
        assert driver.status['message'].startswith('held: deadman: no measured pose')
        driver.nan_pose = False
        count = len(driver.grasp)
        assert spin_until(driver, lambda: len(driver.grasp) > count + 3, 20)  # measured again
        assert driver.transition(Transition.TRANSITION_DEACTIVATE)
        assert driver.transition(Transition.TRANSITION_ACTIVATE), process.output
        assert spin_until(driver, lambda: driver.status.get('state') == 'active', 20)

        # the tool pushed into the table: held at once, at the measured pose, for good
        driver.flange = make_transform(FLANGE[:3, :3], [0.0, 0.0, 0.395])
        # the new pose measured before the wrench trips the limit: the pose and the wrench
        # are two topics, and a wrench that came first would hold the pose measured before
        assert spin_until(driver, lambda: abs(pose_stamped_to_matrix(
            driver.grasp[-1], contract.BASE_FRAME)[2, 3] - 0.195) < 1e-9, 20)
        driver.wrench = np.array([0.0, 0.0, 60.0, 0.0, 0.0, 0.0])
        assert spin_until(driver, lambda: driver.status.get('state') == 'held', 20)
        assert driver.status['message'].startswith('held: wrench limit: force 60.0 N > 25 N')
        count = len(driver.targets)
        driver.wrench = np.zeros(6)
        driver.send_delta(dz=-0.01)
        assert spin_until(driver, lambda: len(driver.targets) > count + 20, 20)
        np.testing.assert_allclose(positions(driver.targets[count:]),
                                   [[0.0, 0.0, 0.395]] * (len(driver.targets) - count),
                                   atol=1e-9)
        assert process.wait_for_line('held: wrench limit', 20), process.output

        assert driver.transition(Transition.TRANSITION_DEACTIVATE)
        stopped = driver.now_ns()
        assert spin_until(driver, lambda: driver.status.get('state') == 'inactive', 20)
        spin_until(driver, lambda: False, 0.5)
        late = [m for m in driver.targets if m.header.stamp.sec * 10**9
                + m.header.stamp.nanosec > stopped]
        assert len(late) <= 1  # at most the hold sent on the way out
    finally:
        driver.destroy_node()
        assert process.stop() == 0, process.output


def test_the_twist_backend_drives_toward_the_equilibrium_and_the_deadman_stops_it(
        rclpy_context):
    # the driver is this test's process, which a loaded machine may stall: a longer deadman
    process = bridge(backend='twist', autostart=True, state_timeout=DOUBLE_STATE_TIMEOUT_S)
    driver = Driver(rclpy_context)
    try:
        assert spin_until(driver, lambda: driver.status.get('state') == 'active', 30), (
            process.output)
        assert spin_until(driver, lambda: len(driver.twists) > 5, 20)
        assert not any(t.twist.linear.z for t in driver.twists)  # at the equilibrium
        driver.send_delta(dy=0.02)
        assert spin_until(driver, lambda: driver.twists[-1].twist.linear.y > 0.03, 20)
        assert driver.twists[-1].header.frame_id == contract.BASE_FRAME
        driver.measuring = False  # the driver goes silent
        assert spin_until(driver, lambda: driver.status.get('state') == 'held', 20)
        assert driver.status['message'].startswith('held: deadman: no measured')  # pose or wrench
        count = len(driver.twists)
        assert spin_until(driver, lambda: len(driver.twists) > count + 5, 20)
        assert not any(t.twist.linear.y for t in driver.twists[count:])
    finally:
        driver.destroy_node()
        assert process.stop() == 0, process.output


def test_activation_without_measurements_fails_in_one_line(rclpy_context):
    process = bridge()
    driver = Driver(rclpy_context)
    driver.measuring = False
    try:
        assert driver.get_state.wait_for_service(30), process.output
        # activate is not a transition of the unconfigured state: refused, the node lives
        assert not driver.transition(Transition.TRANSITION_ACTIVATE)
        assert process.wait_for_line('transition 3 refused: not available from unconfigured',
                                     20), process.output
        assert driver.transition(Transition.TRANSITION_CONFIGURE)
        assert not driver.transition(Transition.TRANSITION_ACTIVATE)
        assert driver.state() == 'inactive'
        assert process.wait_for_line('activate failed: cannot activate: no measured pose never',
                                     20), process.output
    finally:
        driver.destroy_node()
        assert process.stop() == 0, process.output


def test_a_missing_calibration_fails_autostart_in_one_line(tmp_path):
    process = bridge(autostart=True, calibration_file=str(tmp_path / 'none.yaml'))
    assert process.wait(60) == 1
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and errors[0].startswith('error: configure failed: ') and (
        'cannot read calibration' in errors[0]), process.output


def test_pushing_the_simulated_tool_into_the_table_trips_the_wrench_limit(rclpy_context):
    cell = NodeProcess('sim_cell', module_command('bubble_sim.sim_cell_node', *ros_args(
        {'interface': 'driver', 'tool': 'stick_22', 'initial_angle_deg': 0.0,
         'depth_rate': 1.0, 'ir_rate': 0.0, 'board_rate': 0.0})))
    process = bridge(autostart=True, max_force=10.0, state_timeout=SIM_STATE_TIMEOUT_S,
                     pose_source='tf')
    driver = Driver(rclpy_context)
    driver.measuring = False  # the simulated cell measures
    try:
        assert spin_until(driver, lambda: driver.status.get('state') == 'active', 60), (
            process.output + cell.output)
        # a goal 5 mm a step into the table, as a controller gone wrong would send
        for _ in range(40):
            driver.send_delta(dz=-0.005)
            if spin_until(driver, lambda: driver.status.get('state') != 'active', 0.5):
                break
        assert driver.status.get('state') == 'held', (driver.status, process.output)
        assert driver.status['message'].startswith('held: wrench limit: force'), driver.status
        held = len(driver.targets)
        driver.send_delta(dz=-0.005)
        assert spin_until(driver, lambda: len(driver.targets) > held + 50, 20)
        # held, the target is the measured flange: the arm stays, and presses no further
        after = positions(driver.targets[held:])
        assert np.max(np.linalg.norm(after - after[:1], axis=1)) < 0.01
        assert np.all(after[:, 2] >= after[0, 2] - 1e-6)
        assert spin_until(driver, lambda: int(driver.status.get('count delta refused: held', 0))
                          >= 1, 5)
    finally:
        driver.destroy_node()
        assert process.stop() == 0, process.output
        assert cell.stop() == 0, cell.output
