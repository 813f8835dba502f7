"""sim_cell on the real drivers' interfaces: flange targets and twists, sensor wrench, fingers.

The conversions are checked on the core (no ROS) for arbitrary mountings; one DDS test
runs the node with `interface:=driver` against a probe that speaks what the bridges speak.
"""

import math

from bubble_msgs_py import contract
from bubble_msgs_py.calibration import ArmMounting, load_arm_mounting
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.pose import (matrix_to_pose_stamped, pose_stamped_to_matrix,
                                 wrench_stamped_to_vector)
from bubble_msgs_py.process_group import module_command, NodeProcess
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.se3 import (axis_angle_to_matrix, invert_transform, make_transform,
                                rotation_x, transform_wrench)
from bubble_sim import cell_messages
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.driver import DriverInterface, grasp_matrix, planar_target, WORKSPACE
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from helpers import spin_until
from hypothesis import given, strategies as st
import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NOMINAL = load_arm_mounting(config_file('bubble_msgs_py', 'calibration.yaml'))

lengths = st.floats(-0.3, 0.3)
rotation_vectors = st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.asarray)
transforms = st.builds(lambda r, t: make_transform(axis_angle_to_matrix(r), t),
                       rotation_vectors, st.tuples(lengths, lengths, lengths))
mountings = st.builds(ArmMounting, transforms, transforms)
planar_poses = st.tuples(st.floats(-0.4, 0.4), st.floats(0.01, 0.5),
                         st.floats(-3.1, 3.1)).map(np.asarray)
wrenches = st.tuples(*[st.floats(-50.0, 50.0)] * 6).map(np.asarray)


@given(mountings, planar_poses)
def test_a_flange_target_becomes_the_commanded_grasp_and_back(mounting, pose):
    driver = DriverInterface(mounting)
    flange = driver.flange_pose(grasp_matrix(pose))
    target = driver.target_grasp(flange)
    assert target.in_plane and not target.clamped
    np.testing.assert_allclose(target.pose, pose, atol=1e-9)
    np.testing.assert_allclose(driver.flange_pose(grasp_matrix(target.pose)), flange,
                               atol=1e-9)


@given(mountings, planar_poses, st.floats(0.002, 0.1))
def test_a_target_off_the_grasp_plane_is_flagged_and_projected_onto_it(mounting, pose, x):
    driver = DriverInterface(mounting)
    grasp = grasp_matrix(pose)
    grasp[0, 3] = x  # off the plane along the grasp axis
    target = driver.target_grasp(driver.flange_pose(grasp))
    assert not target.in_plane and target.off_plane[0] == pytest.approx(x)
    np.testing.assert_allclose(target.pose, pose, atol=1e-9)
    tilted = grasp_matrix(pose) @ make_transform(rotation_x(0.3) @ axis_angle_to_matrix(
        [0.0, 0.2, 0.0]))
    projected = planar_target(tilted)
    assert not projected.in_plane and projected.off_plane[1] > 0.1
    assert abs(math.remainder(projected.pose[2] - pose[2] - 0.3, 2 * math.pi)) < 0.05


def test_a_grasp_outside_the_workspace_is_clamped_into_it():
    target = planar_target(grasp_matrix([2.0, -0.3, 0.5]))
    assert target.clamped and target.in_plane
    np.testing.assert_allclose(target.pose, [WORKSPACE[1][0], WORKSPACE[0][1], 0.5])


@given(mountings, wrenches)
def test_the_sensor_wrench_re_expressed_at_the_grasp_is_the_grasp_wrench(mounting, wrench):
    driver = DriverInterface(mounting)
    back = transform_wrench(driver.sensor_wrench(wrench),
                            invert_transform(mounting.sensor_to_grasp))
    np.testing.assert_allclose(back, wrench, atol=1e-9)
    np.testing.assert_allclose(driver.grasp_wrench(driver.sensor_wrench(wrench)), wrench,
                               atol=1e-9)


@given(mountings, st.tuples(lengths, lengths, lengths).map(np.asarray),
       st.tuples(*[st.floats(-50.0, 50.0)] * 3).map(np.asarray))
def test_the_sensor_wrench_is_the_same_force_with_its_torque_about_the_sensor(
        mounting, point, force):
    # a force f at a point p of the grasp frame: the sensor feels R f, and the torque of
    # that force about its own origin, whichever way round the mounting is written
    driver = DriverInterface(mounting)
    sensor = driver.sensor_wrench(np.r_[force, np.cross(point, force)])
    rotation = mounting.sensor_to_grasp[:3, :3]
    point_in_sensor = (mounting.sensor_to_grasp @ np.r_[point, 1.0])[:3]
    np.testing.assert_allclose(sensor[:3], rotation @ force, atol=1e-9)
    np.testing.assert_allclose(sensor[3:], np.cross(point_in_sensor, rotation @ force),
                               atol=1e-9)


def test_the_nominal_mounting_hangs_the_grasp_below_the_flange():
    driver = DriverInterface(NOMINAL)
    flange = driver.flange_pose(grasp_matrix([0.0, 0.1, 0.0]))
    np.testing.assert_allclose(flange[:3, 3], [0.0, 0.0, 0.3], atol=1e-12)
    # the flange's z points down, toward the table
    np.testing.assert_allclose(flange[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_the_driver_messages_carry_the_contract_wrench_and_the_flange_of_the_grasp():
    cell = SimulatedCell(CellConfig(tool_id='stick_22', initial_angle=math.radians(30.0)))
    driver = DriverInterface(NOMINAL)
    push_target(cell, driver, -0.008)
    observation = cell.observe()
    contract_msgs = {t.name: m for t, m in cell_messages.state_messages(observation, 0)}
    driver_msgs = {t.name: m for t, m in cell_messages.driver_state_messages(
        observation, 0, driver)}
    grasp_wrench = wrench_stamped_to_vector(contract_msgs[contract.WRENCH.name],
                                            contract.GRASP_FRAME)
    sensor_wrench = wrench_stamped_to_vector(driver_msgs[contract.SENSOR_WRENCH.name],
                                             contract.FORCE_SENSOR_FRAME)
    assert np.linalg.norm(grasp_wrench[:3]) > 5.0
    assert np.linalg.norm(sensor_wrench[3:] - grasp_wrench[3:]) > 0.1  # an offset sensor
    np.testing.assert_allclose(transform_wrench(
        sensor_wrench, invert_transform(NOMINAL.sensor_to_grasp)), grasp_wrench, atol=1e-9)
    grasp = pose_stamped_to_matrix(contract_msgs[contract.GRASP_POSE.name])
    flange = pose_stamped_to_matrix(driver_msgs[contract.FLANGE_POSE.name], contract.BASE_FRAME)
    np.testing.assert_allclose(flange @ NOMINAL.flange_to_grasp, grasp, atol=1e-9)
    joints = driver_msgs[contract.GRIPPER_JOINT_STATES.name]
    assert list(joints.name) == list(driver.finger_joints)
    assert sum(joints.position) == pytest.approx(observation.width)


def push_target(cell, driver, dz):
    """Send the flange target `dz` (m) from the start's along world z; run until settled."""
    start = driver.flange_pose(grasp_matrix(cell.motion.goal))
    start[2, 3] += dz
    cell.command_grasp_pose(driver.target_grasp(start).pose)
    assert cell.run_until_settled()
    return cell.mechanics.wrench(cell.state, cell.result)


def test_a_target_past_the_table_is_reached_without_the_action_space_and_pushes_harder():
    driver = DriverInterface(NOMINAL)
    forces = {}
    for depth in (0.005, 0.020):
        cell = SimulatedCell(CellConfig(tool_id='stick_22', initial_angle=0.0))
        start = cell.motion.goal.copy()
        forces[depth] = np.linalg.norm(push_target(cell, driver, -depth)[:3])
        # one target 20 mm down: four times the pivoting space's step toward the table
        np.testing.assert_allclose(cell.motion.pose, start - [0.0, depth, 0.0], atol=1e-12)
    assert forces[0.005] > 3.0 and forces[0.020] > 3 * forces[0.005], forces


def test_the_force_grows_with_the_push_up_to_the_grips_friction_limit():
    # what a wrench limit in the arm bridge can rely on: about 1.5 N per mm into the table,
    # up to the force the membranes hold by friction; beyond it the tool slides up in hand
    driver = DriverInterface(NOMINAL)
    cell = SimulatedCell(CellConfig(tool_id='stick_22', initial_angle=0.0))
    start_limit = cell.mechanics.grip(cell.state).max_force
    start = driver.flange_pose(grasp_matrix(cell.motion.goal))
    forces, limits = [], []
    for depth_mm in range(5, 45, 5):
        target = start.copy()
        target[2, 3] -= depth_mm / 1e3
        cell.command_grasp_pose(driver.target_grasp(target).pose)
        # a tool sliding at the friction limit keeps slipping by rounding: never settled
        cell.run_until_settled(timeout_s=2.0)
        assert cell.motion.done
        forces.append(np.linalg.norm(cell.mechanics.wrench(cell.state, cell.result)[:3]))
        limits.append(cell.mechanics.grip(cell.state).max_force)
    at_limit = [f == pytest.approx(limit, rel=1e-3) for f, limit in zip(forces, limits)]
    slid = at_limit.index(True)
    assert slid > 0 and all(at_limit[slid:]), (forces, limits)
    assert all(b >= a - 1e-6 for a, b in zip(forces[:slid + 1], forces[1:slid + 1])), forces
    assert 1.2 < forces[0] / 5 < 2.0 and cell.state.in_grasp
    # the slide carries the tool a little across the domes, off their apex: a grip a
    # little weaker than where it started
    assert start_limit * 0.99 < limits[-1] < start_limit, (limits, start_limit)


def test_a_target_turn_takes_the_short_way_round():
    cell = SimulatedCell(CellConfig(tool_id='stick_22', initial_angle=0.0))
    lifted = cell.motion.goal + [0.0, 0.05, 0.0]
    cell.command_grasp_pose(lifted)
    cell.run_until_settled()
    cell.command_grasp_pose(lifted + [0.0, 0.0, math.radians(350.0)])
    np.testing.assert_allclose(cell.motion.goal, lifted - [0.0, 0.0, math.radians(10.0)],
                               atol=1e-12)
    assert cell.run_until_settled(timeout_s=1.0)


def test_a_twist_moves_the_flange_at_its_speed():
    driver = DriverInterface(NOMINAL)
    pose = np.array([0.0, 0.2, 0.0])
    for _ in range(100):
        pose = driver.twist_target(pose, [0.0, 0.01, 0.02], [0.0, 0.0, 0.0], 0.01).pose
    np.testing.assert_allclose(pose, [0.01, 0.22, 0.0], atol=1e-12)
    # turning the flange about x swings the grasp below it: -0.2 m lever about x
    turned = driver.twist_target(np.array([0.0, 0.2, 0.0]), [0.0] * 3, [0.1, 0.0, 0.0], 0.1)
    assert turned.pose[2] == pytest.approx(0.01)
    assert turned.pose[0] == pytest.approx(0.2 * math.sin(0.01), rel=1e-6)
    assert driver.twist_off_plane(pose, [0.01, 0.0, 0.0], [0.0] * 3)[0] == 0.01


def test_a_joint_trajectory_commands_the_sum_of_its_last_finger_positions():
    driver = DriverInterface(NOMINAL, ['a', 'b'])
    msg = JointTrajectory(joint_names=['b', 'other', 'a'], points=[
        JointTrajectoryPoint(positions=[0.0, 0.0, 0.0]),
        JointTrajectoryPoint(positions=[0.007, 1.0, 0.006])])
    assert driver.trajectory_width(msg) == pytest.approx(0.013)
    for bad in (JointTrajectory(joint_names=['a', 'b']),
                JointTrajectory(joint_names=['a'], points=[
                    JointTrajectoryPoint(positions=[0.01])]),
                JointTrajectory(joint_names=['a', 'b'], points=[
                    JointTrajectoryPoint(positions=[0.01, math.nan])])):
        with pytest.raises(ContractError):
            driver.trajectory_width(bad)
    with pytest.raises(ValueError, match='two distinct'):
        DriverInterface(NOMINAL, ['a', 'a'])


class DriverProbe(Node):
    """Speaks to the cell as the arm and gripper bridges do."""

    def __init__(self, context):
        super().__init__('driver_probe', context=context)
        self.last, self.count = {}, {}
        topics = {'flange': (PoseStamped, contract.FLANGE_POSE),
                  'wrench': (WrenchStamped, contract.SENSOR_WRENCH),
                  'joints': (JointState, contract.GRIPPER_JOINT_STATES),
                  'grasp': (PoseStamped, contract.GRASP_POSE),
                  'grasp_wrench': (WrenchStamped, contract.WRENCH),
                  'width': (Float64, contract.GRIPPER_WIDTH),
                  'diagnostics': (DiagnosticArray, contract.DIAGNOSTICS)}
        for key, (msg_type, topic) in topics.items():
            self.create_subscription(msg_type, topic.name, self._keep(key), to_rclpy(topic.qos))
        self.publishers_ = {
            key: self.create_publisher(msg_type, topic.name, to_rclpy(topic.qos))
            for key, (msg_type, topic) in {
                'pose': (PoseStamped, contract.TARGET_POSE),
                'twist': (TwistStamped, contract.TARGET_TWIST),
                'trajectory': (JointTrajectory, contract.GRIPPER_TRAJECTORY)}.items()}

    def _keep(self, key):
        def callback(msg):
            self.last[key] = msg
            self.count[key] = self.count.get(key, 0) + 1
        return callback

    def flange(self):
        return pose_stamped_to_matrix(self.last['flange'], contract.BASE_FRAME)

    def force(self):
        return float(np.linalg.norm(wrench_stamped_to_vector(
            self.last['wrench'], contract.FORCE_SENSOR_FRAME)[:3]))

    def width(self):
        return sum(self.last['joints'].position)

    def diagnostic_value(self, key):
        diagnostics = self.last.get('diagnostics')
        if diagnostics is None:
            return None
        return {kv.key: kv.value for kv in diagnostics.status[0].values}.get(key)

    def send_target(self, flange):
        self.publishers_['pose'].publish(matrix_to_pose_stamped(flange, 0, contract.BASE_FRAME))

    def settle(self, moved_from, timeout=30):
        """Return the flange and the mean force once the arm has moved and stopped.

        Moved: the flange has left `moved_from` (z, m) by 1 mm; stopped: 30 samples (0.3 s)
        within 0.02 mm.
        """
        window, seen, done = [], [self.count['flange']], []

        def settled():
            # latched: spin_until asks once more after the last new sample
            if done or self.count['flange'] == seen[0]:
                return bool(done)
            seen[0] = self.count['flange']
            z = self.flange()[2, 3]
            if not window and abs(z - moved_from) < 1e-3:
                return False
            window.append((z, self.force()))
            del window[:-30]
            zs = [w[0] for w in window]
            if len(window) == 30 and max(zs) - min(zs) < 2e-5:
                done.append(True)
            return bool(done)
        assert spin_until(self, settled, timeout), window[-3:]
        return self.flange(), float(np.mean([w[1] for w in window]))


def start_cell(*settings):
    arguments = ['--ros-args', '-p', 'interface:=driver', '-p', 'tool:=stick_22',
                 '-p', 'initial_angle_deg:=0.0', '-p', 'depth_rate:=5.0', '-p', 'ir_rate:=0.0',
                 '-p', 'board_rate:=0.0']
    for setting in settings:
        arguments += ['-p', setting]
    return NodeProcess('sim_cell', module_command('bubble_sim.sim_cell_node', *arguments))


@pytest.mark.ros
def test_the_driver_interface_over_dds(rclpy_context):
    cell = start_cell()
    probe = DriverProbe(rclpy_context)
    try:
        wanted = {'flange', 'wrench', 'joints', 'diagnostics'}
        assert spin_until(probe, lambda: wanted <= set(probe.last), 60), (
            sorted(probe.last), cell.output)
        assert probe.last['wrench'].header.frame_id == contract.FORCE_SENSOR_FRAME
        assert probe.last['flange'].header.frame_id == contract.BASE_FRAME
        assert list(probe.last['joints'].name) == ['left_finger_joint', 'right_finger_joint']
        for topic in (contract.GRASP_POSE, contract.WRENCH, contract.GRIPPER_WIDTH):
            assert probe.count_publishers(topic.name) == 0, topic.name
        assert not {'grasp', 'grasp_wrench', 'width'} & set(probe.last)

        # the start: the tool just touches the table; lift 30 mm, then come 10 mm down
        contact = probe.flange()
        lifted = contact.copy()
        lifted[2, 3] += 0.030
        probe.send_target(lifted)
        flange, free_force = probe.settle(contact[2, 3])
        assert flange[2, 3] == pytest.approx(lifted[2, 3], abs=1e-4)
        lowered = lifted.copy()
        lowered[2, 3] -= 0.010
        probe.send_target(lowered)
        flange, _ = probe.settle(lifted[2, 3])
        np.testing.assert_allclose(flange, lowered, atol=1e-4)

        # targets past the contact: the arm yields, the force grows
        forces = {}
        for depth in (0.005, 0.020):
            target = contact.copy()
            target[2, 3] -= depth
            before = probe.flange()[2, 3]
            probe.send_target(target)
            flange, forces[depth] = probe.settle(before)
            assert target[2, 3] < flange[2, 3] < contact[2, 3]
        assert forces[0.005] > 20 * free_force + 1.0, (free_force, forces)
        assert forces[0.020] > 2.5 * forces[0.005], forces

        # back up, open the gripper by 4 mm
        probe.send_target(lifted)
        probe.settle(probe.flange()[2, 3])
        width = probe.width()
        probe.publishers_['trajectory'].publish(JointTrajectory(
            joint_names=['right_finger_joint', 'left_finger_joint'],
            points=[JointTrajectoryPoint(positions=[width / 2 + 0.002] * 2)]))
        assert spin_until(probe, lambda: abs(probe.width() - width - 0.004) < 5e-4, 30), (
            probe.width(), width, cell.output)

        # a target with NaN is dropped, counted, never applied; so is one in another frame
        here = probe.flange()
        bad = matrix_to_pose_stamped(here, 0, contract.BASE_FRAME)
        bad.pose.position.z = math.nan
        probe.publishers_['pose'].publish(bad)
        elsewhere = matrix_to_pose_stamped(contact, 0, contract.FLANGE_FRAME)
        probe.publishers_['pose'].publish(elsewhere)
        assert spin_until(probe, lambda: probe.diagnostic_value('count bad target pose') == '2',
                          30), cell.output
        assert 'dropped input: bad target pose' in cell.output
        count = probe.count['flange']
        assert spin_until(probe, lambda: probe.count['flange'] > count + 20, 30)
        np.testing.assert_allclose(probe.flange(), here, atol=1e-6)
    finally:
        probe.destroy_node()
        assert cell.stop() == 0, cell.output


@pytest.mark.ros
def test_the_driver_interface_integrates_twists(rclpy_context):
    cell = start_cell('arm_input:=twist', 'twist_timeout:=0.5')
    probe = DriverProbe(rclpy_context)
    try:
        assert spin_until(probe, lambda: 'flange' in probe.last, 60), cell.output
        start = probe.flange()
        twist = TwistStamped()
        twist.header.frame_id = contract.BASE_FRAME
        twist.twist.linear.z = 0.02

        def rising():
            probe.publishers_['twist'].publish(twist)
            return probe.flange()[2, 3] > start[2, 3] + 0.005
        assert spin_until(probe, rising, 30), cell.output
        # no more twists: the equilibrium stops after the timeout and the flange with it
        flange, _ = probe.settle(start[2, 3])
        assert start[2, 3] + 0.005 < flange[2, 3] < start[2, 3] + 0.05
        np.testing.assert_allclose(flange[:2, 3], start[:2, 3], atol=1e-6)

        twist.twist.linear.z = math.nan
        probe.publishers_['twist'].publish(twist)
        assert spin_until(probe, lambda: probe.diagnostic_value('count bad target twist') == '1',
                          30), cell.output
        count = probe.count['flange']
        assert spin_until(probe, lambda: probe.count['flange'] > count + 20, 30)
        np.testing.assert_allclose(probe.flange(), flange, atol=1e-6)
    finally:
        probe.destroy_node()
        assert cell.stop() == 0, cell.output
