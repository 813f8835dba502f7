"""The gripper bridge: the finger conventions' arithmetic."""

import math

from bubble_bringup.gripper import (clamp_grasp_width, FingerConvention,
                                    grasp_width_to_joint_positions, gripper_command_goal,
                                    joint_positions_to_grasp_width)
from bubble_msgs_py.contract import ContractError
from hypothesis import given, strategies as st
import pytest

FINGERS = ('left_finger_joint', 'right_finger_joint')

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
