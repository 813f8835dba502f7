"""The gripper bridge: the finger conventions' arithmetic, and the lifecycle node over DDS."""

import math
from pathlib import Path
import subprocess

from bubble_msgs_py import contract
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.gripper_joints import (clamp_grasp_width, FingerConvention,
                                           grasp_width_to_joint_positions, gripper_command_goal,
                                           joint_positions_to_grasp_width, parse_finger_table)
from bubble_msgs_py.process_group import module_command, NodeProcess
from bubble_msgs_py.qos import to_rclpy
from diagnostic_msgs.msg import DiagnosticArray
from helpers import spin_until
from hypothesis import given, strategies as st
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from trajectory_msgs.msg import JointTrajectory

FINGERS = ('left_finger_joint', 'right_finger_joint')
NODE = 'bubble_bringup.gripper_bridge_node'
CONFIG = Path(__file__).resolve().parents[1] / 'src/bubble_bringup/config/gripper_bridge.yaml'

widths = st.floats(0.0, 0.2, allow_nan=False, allow_infinity=False)
offsets = st.floats(-0.05, 0.05, allow_nan=False, allow_infinity=False)


@st.composite
def conventions(draw):
    per_finger = draw(st.booleans())
    count = draw(st.sampled_from([1, 2])) if per_finger else 1
    names = draw(st.lists(st.text('abcdefgh_', min_size=1, max_size=8), min_size=count,
                          max_size=count, unique=True))
    low = draw(st.floats(0.0, 0.05))
    high = draw(st.floats(low, 0.2))
    return FingerConvention(names, per_finger, draw(st.sampled_from(['m', 'mm'])),
                            draw(offsets), low, high)


@given(conventions(), widths, st.randoms(use_true_random=False))
def test_a_grasp_width_round_trips_through_the_joints_in_any_order(convention, width, rng):
    positions = grasp_width_to_joint_positions(width, convention)
    assert len(positions) == len(convention.joint_names)
    # a driver's JointState: fingers in any order among joints of no finger
    joints = list(zip(convention.joint_names, positions)) + [('wrist_joint', -3.0)]
    rng.shuffle(joints)
    names, values = zip(*joints)
    back = joint_positions_to_grasp_width(names, values, convention)
    assert back == pytest.approx(width, abs=1e-9)


@given(conventions(), st.floats(-1.0, 1.0, allow_nan=False))
def test_clamping_keeps_commands_in_the_range_and_says_when_it_moved_one(convention, width):
    result = clamp_grasp_width(width, convention)
    assert convention.min_width <= result.width <= convention.max_width
    inside = convention.min_width <= width <= convention.max_width
    assert result.clamped is not inside
    if inside:
        assert result.width == width


@pytest.mark.parametrize('per_finger, names, unit, offset, expected', [
    (True, FINGERS, 'm', 0.0, [0.015, 0.015]),          # each finger half the gap
    (True, FINGERS[:1], 'mm', 0.0, [15.0]),              # one finger, the other mimics
    (False, ['gap'], 'mm', 0.0, [30.0]),                 # one joint, the whole gap
    (True, FINGERS, 'mm', 0.002, [17.0, 17.0]),          # closed fingers read 2 mm
    (False, ['gap'], 'm', -0.01, [0.02]),
])
def test_the_joint_positions_of_each_convention(per_finger, names, unit, offset, expected):
    convention = FingerConvention(names, per_finger, unit, offset)
    assert grasp_width_to_joint_positions(0.03, convention) == pytest.approx(expected)
    assert joint_positions_to_grasp_width(names, expected, convention) == pytest.approx(0.03)


def test_the_gripper_command_goal_drives_the_first_joint():
    convention = FingerConvention(FINGERS, True, 'mm', 0.001)
    assert gripper_command_goal(0.03, convention, 40.0) == pytest.approx((16.0, 40.0))
    with pytest.raises(ContractError, match='max_effort'):
        gripper_command_goal(0.03, convention, math.nan)


@pytest.mark.parametrize('names, positions, match', [
    (['left_finger_joint', 'wrist_joint'], [0.01, 0.0], 'lacks finger joint'),
    (FINGERS, [0.01, math.nan], 'at nan'),
    (FINGERS, [0.01, math.inf], 'at inf'),
    (FINGERS, [0.010, 0.013], 'fingers disagree'),
    (FINGERS, [0.01], '2 names and 1 positions'),
    ([*FINGERS, 'left_finger_joint'], [0.01, 0.01, 0.01], 'appears twice'),
    (FINGERS, [-0.01, -0.01], 'below zero'),
])
def test_a_bad_joint_state_is_a_contract_error(names, positions, match):
    convention = FingerConvention(FINGERS, True, 'm', 0.0, finger_tolerance=0.002)
    with pytest.raises(ContractError, match=match):
        joint_positions_to_grasp_width(names, positions, convention)


def test_fingers_within_the_tolerance_and_a_hair_below_zero_are_accepted():
    convention = FingerConvention(FINGERS, True, 'mm', 0.0, finger_tolerance=0.002)
    assert joint_positions_to_grasp_width(FINGERS, [10.0, 10.5], convention) == (
        pytest.approx(0.0205))
    assert joint_positions_to_grasp_width(FINGERS, [-0.2, -0.3], convention) == 0.0


def test_clamping_refuses_nan_rather_than_clamping_it():
    with pytest.raises(ContractError):
        clamp_grasp_width(math.nan, FingerConvention(FINGERS))


@pytest.mark.parametrize('kwargs, match', [
    ({'joint_names': ['a', 'b', 'c']}, 'one or two joints'),
    ({'joint_names': FINGERS, 'per_finger': False}, 'exactly one joint'),
    ({'joint_names': []}, 'non-empty'),
    ({'joint_names': ['a', 'a']}, 'repeat'),
    ({'joint_names': FINGERS, 'unit': 'cm'}, 'unit'),
    ({'joint_names': FINGERS, 'min_width': 0.05, 'max_width': 0.04}, 'min_width'),
    ({'joint_names': FINGERS, 'offset': math.nan}, 'finite'),
])
def test_an_impossible_convention_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FingerConvention(**kwargs)


# a Robotiq 2F-85-like knuckle: open at 0 rad, closed at 0.8, the gap curved between
KNUCKLE = '0.0:0.085 0.2:0.07 0.4:0.05 0.6:0.026 0.8:0.0'


def knuckle(**kwargs):
    joints, widths = zip(*parse_finger_table(KNUCKLE))
    return FingerConvention(('finger_joint',), joint_table=joints, width_table=widths,
                            **kwargs)


def test_a_revolute_finger_table_maps_angles_to_widths_both_ways():
    convention = knuckle()
    assert joint_positions_to_grasp_width(['finger_joint'], [0.3], convention) == (
        pytest.approx(0.06))
    assert joint_positions_to_grasp_width(['finger_joint'], [0.8], convention) == 0.0
    assert grasp_width_to_joint_positions(0.038, convention) == pytest.approx([0.5])
    assert grasp_width_to_joint_positions(0.085, convention) == pytest.approx([0.0])
    # a hair past the stop reads as the stop; far past it is refused
    assert joint_positions_to_grasp_width(['finger_joint'], [0.82], convention) == 0.0
    with pytest.raises(ContractError, match='beyond the finger table'):
        joint_positions_to_grasp_width(['finger_joint'], [1.2], convention)
    # the commanded widths stay inside both the calibration's and the table's
    limited = knuckle(min_width=0.005, max_width=0.1)
    assert limited.width_range == (0.005, 0.085)
    assert clamp_grasp_width(0.2, limited).width == 0.085


@given(st.floats(0.0, 0.085))
def test_a_finger_table_round_trips(width):
    convention = knuckle()
    position = grasp_width_to_joint_positions(width, convention)
    assert joint_positions_to_grasp_width(['finger_joint'], position, convention) == (
        pytest.approx(width, abs=1e-12))


@pytest.mark.parametrize('table, match', [
    ('0.0:0.08 0.4:0.09 0.8:0.0', 'width_table .* is not strictly monotonic'),
    ('0.0:0.08 0.0:0.0', 'joint_table .* is not strictly monotonic'),
    ('0.0:0.08', 'two or more'),
    ('0.0-0.08 0.8:0', 'is not joint:width'),
])
def test_a_bad_finger_table_is_refused(table, match):
    with pytest.raises(ValueError, match=match):
        joints, widths = zip(*parse_finger_table(table))
        FingerConvention(('finger_joint',), joint_table=joints, width_table=widths)


class BridgeProbe(Node):
    """Plays the controller and the finger driver around the bridge."""

    def __init__(self, context):
        super().__init__('gripper_probe', context=context)
        self.trajectories, self.widths, self.diagnostics = [], [], None
        self.create_subscription(JointTrajectory, contract.GRIPPER_TRAJECTORY.name,
                                 self.trajectories.append,
                                 to_rclpy(contract.GRIPPER_TRAJECTORY.qos))
        self.create_subscription(Float64, contract.GRIPPER_WIDTH.name, self.widths.append,
                                 to_rclpy(contract.GRIPPER_WIDTH.qos))
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self._on_diag,
                                 to_rclpy(contract.DIAGNOSTICS.qos))
        self.width_pub = self.create_publisher(
            Float64, contract.GRIPPER_WIDTH_CMD.name, to_rclpy(contract.GRIPPER_WIDTH_CMD.qos))
        self.held_pub = self.create_publisher(Bool, contract.ARM_HELD.name,
                                              to_rclpy(contract.ARM_HELD.qos))
        self.joint_pub = self.create_publisher(
            JointState, contract.GRIPPER_JOINT_STATES.name,
            to_rclpy(contract.GRIPPER_JOINT_STATES.qos))
        self.change_state = self.create_client(ChangeState, '/gripper_bridge/change_state')
        self.get_state = self.create_client(GetState, '/gripper_bridge/get_state')

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name == 'gripper_bridge':
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def diagnostic(self, key):
        return None if self.diagnostics is None else self.diagnostics.get(key)

    def call(self, client, request):
        assert client.wait_for_service(30)
        future = client.call_async(request)
        assert spin_until(self, future.done, 30)
        return future.result()

    def state(self):
        return self.call(self.get_state, GetState.Request()).current_state.label

    def transition(self, transition_id):
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return self.call(self.change_state, request).success


@pytest.fixture
def bridge():
    # millimetres and an offset, so that a position is neither the width nor half of it
    # the shipped defaults, so that a file ROS cannot load fails here
    process = NodeProcess('gripper_bridge', module_command(
        NODE, '--ros-args', '--params-file', CONFIG, '-p', 'unit:=mm', '-p', 'offset:=0.001',
        '-p', 'trajectory_time:=0.25', '-p', 'autostart:=false'))
    yield process
    assert process.stop() == 0, process.output


@pytest.mark.ros
def test_the_bridge_commands_only_while_active_and_always_measures(rclpy_context, bridge):
    probe = BridgeProbe(rclpy_context)
    try:
        assert probe.state() == 'unconfigured', bridge.output
        assert spin_until(probe, lambda: probe.width_pub.get_subscription_count() > 0, 30)

        # unconfigured: a command is received, dropped and counted; nothing goes out
        probe.width_pub.publish(Float64(data=0.02))
        assert spin_until(probe, lambda: probe.diagnostic('count inactive') == '1', 30), (
            bridge.output)
        assert probe.trajectories == [] and probe.diagnostic('state') == 'unconfigured'

        # measurement runs in every state: fingers at 11 mm read 1 mm at closed fingers
        joints = JointState(name=['wrist_joint', *FINGERS], position=[0.5, 11.0, 11.0])
        assert spin_until(probe, lambda: probe.joint_pub.publish(joints) or probe.widths,
                          30), bridge.output
        assert probe.widths[-1].data == pytest.approx(0.02)

        assert probe.transition(Transition.TRANSITION_CONFIGURE), bridge.output
        assert probe.state() == 'inactive'
        assert spin_until(probe, lambda: probe.count_publishers(
            contract.GRIPPER_TRAJECTORY.name) > 0, 30)
        probe.width_pub.publish(Float64(data=0.02))
        assert spin_until(probe, lambda: probe.diagnostic('count inactive') == '2', 30)
        assert probe.trajectories == []

        assert probe.transition(Transition.TRANSITION_ACTIVATE), bridge.output
        assert probe.state() == 'active'
        probe.width_pub.publish(Float64(data=0.03))
        assert spin_until(probe, lambda: len(probe.trajectories) == 1, 30), bridge.output
        trajectory = probe.trajectories[0]
        assert list(trajectory.joint_names) == list(FINGERS)
        assert len(trajectory.points) == 1
        assert list(trajectory.points[0].positions) == pytest.approx([16.0, 16.0])
        assert (trajectory.points[0].time_from_start.sec,
                trajectory.points[0].time_from_start.nanosec) == (0, 250_000_000)
        # stamped zero: the controller starts it on receipt, whatever its clock says
        assert (trajectory.header.stamp.sec, trajectory.header.stamp.nanosec) == (0, 0)

        # beyond max_width (0.1 m): clamped, sent, and counted
        probe.width_pub.publish(Float64(data=0.5))
        assert spin_until(probe, lambda: len(probe.trajectories) == 2, 30)
        assert list(probe.trajectories[1].points[0].positions) == pytest.approx([51.0, 51.0])
        assert spin_until(probe, lambda: probe.diagnostic('count width command clamped')
                          == '1', 30)

        # below the calibration's min_width (5 mm): never squeezed shut
        probe.width_pub.publish(Float64(data=0.0))
        assert spin_until(probe, lambda: len(probe.trajectories) == 3, 30)
        assert list(probe.trajectories[2].points[0].positions) == pytest.approx([3.5, 3.5])

        # the arm bridge holds: the fingers stop at the measured width, commands wait
        probe.held_pub.publish(Bool(data=True))
        assert spin_until(probe, lambda: len(probe.trajectories) == 4, 30), bridge.output
        assert list(probe.trajectories[3].points[0].positions) == pytest.approx([11.0, 11.0])
        probe.width_pub.publish(Float64(data=0.03))
        assert spin_until(probe, lambda: probe.diagnostic('count arm held') == '1', 30)
        assert len(probe.trajectories) == 4 and probe.diagnostic('arm held') == 'True'
        probe.held_pub.publish(Bool(data=False))
        assert spin_until(probe, lambda: probe.diagnostic('arm held') == 'False', 30)
        probe.width_pub.publish(Float64(data=0.03))
        assert spin_until(probe, lambda: len(probe.trajectories) == 5, 30)

        # a bad joint state is dropped and counted
        probe.joint_pub.publish(JointState(name=list(FINGERS), position=[11.0, 15.0]))
        assert spin_until(probe, lambda: probe.diagnostic('count bad joint state') == '1',
                          30), bridge.output

        assert probe.transition(Transition.TRANSITION_DEACTIVATE), bridge.output
        assert probe.state() == 'inactive'
        probe.width_pub.publish(Float64(data=0.03))
        assert spin_until(probe, lambda: probe.diagnostic('count inactive') == '3', 30)
        assert len(probe.trajectories) == 5
        assert probe.diagnostic('commands sent') == '4'
        assert 'Traceback' not in bridge.output
    finally:
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('settings, reason', [
    (['per_finger:=false'], 'total gap: exactly one joint'),
    (["finger_table:='0.0:0.08'"], 'a finger table needs two or more'),
])
def test_a_bridge_that_cannot_start_exits_with_one_line(settings, reason):
    args = ['--ros-args', '-p', 'autostart:=true']
    for setting in settings:
        args += ['-p', setting]
    result = subprocess.run(module_command(NODE, *args), capture_output=True, text=True,
                            timeout=60, stdin=subprocess.DEVNULL)
    assert result.returncode == 1, result.stdout + result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith('error:')]
    assert len(errors) == 1 and reason in errors[0], result.stderr
    assert 'Traceback' not in result.stderr
