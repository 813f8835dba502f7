"""The arm bridge's core: frames, the equilibrium a delta moves, and the safety gate."""

from dataclasses import replace
import math

from bubble_bringup.arm_gate import (ArmGate, bound_delta, GateError, GateLimits, Refused,
                                     rotation_error, step_toward)
from bubble_msgs_py.calibration import load_arm_mounting
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.se3 import (axis_angle_to_matrix, invert_transform, make_transform,
                                rotation_x, transform_wrench)
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

MOUNTING = load_arm_mounting(config_file('bubble_msgs_py', 'calibration.yaml'))
finite = st.floats(-1.0, 1.0, allow_nan=False)
vectors = st.tuples(finite, finite, finite).map(np.array)


def pose(rotvec, translation):
    return make_transform(axis_angle_to_matrix(np.asarray(rotvec) * 3.0), translation)


poses = st.builds(pose, vectors, vectors)
wrenches = st.tuples(*[st.floats(-100.0, 100.0, allow_nan=False)] * 6).map(np.array)


@given(poses, wrenches)
def test_a_wrench_moved_to_another_frame_and_back_is_unchanged(transform, wrench):
    there = transform_wrench(wrench, transform)
    back = transform_wrench(there, invert_transform(transform))
    np.testing.assert_allclose(back, wrench, atol=1e-9)
    # the force's size and the power of a twist are frame-free
    assert np.linalg.norm(there[:3]) == pytest.approx(np.linalg.norm(wrench[:3]), abs=1e-9)


@given(poses)
def test_flange_and_grasp_poses_round_trip(flange):
    gate = ArmGate(GateLimits(), MOUNTING)
    np.testing.assert_allclose(gate.flange_pose(gate.grasp_pose(flange)), flange, atol=1e-12)


def test_a_push_on_the_tool_tip_reads_as_a_torque_at_the_sensor_and_not_at_the_grasp():
    gate = ArmGate(GateLimits(), MOUNTING)
    # 10 N along the grasp's y, applied at the grasp's origin: in the sensor frame it is a
    # force along -y and, 0.15 m away, a torque
    at_sensor = transform_wrench([0, 10.0, 0, 0, 0, 0], MOUNTING.sensor_to_grasp)
    assert np.linalg.norm(at_sensor[3:]) == pytest.approx(1.5)
    np.testing.assert_allclose(gate.measure_wrench(at_sensor, 0.0), [0, 10.0, 0, 0, 0, 0],
                               atol=1e-12)


def flange_at(z=0.4, y=0.0):
    """Return the flange pointing down at the table: its z is the grasp's -z."""
    return make_transform(np.diag([1.0, -1.0, -1.0]), [0.5, y, z])


def active_gate(limits=GateLimits(), measured=None):
    gate = ArmGate(limits, MOUNTING)
    gate.measure_pose(flange_at() if measured is None else measured, 0.0, 0.0)
    gate.measure_wrench(np.zeros(6), 0.0)
    gate.activate(0.0)
    return gate


def delta(dy=0.0, dz=0.0, dphi=0.0):
    return make_transform(rotation_x(dphi), [0.0, dy, dz])


def test_activation_needs_fresh_measurements():
    gate = ArmGate(GateLimits(), MOUNTING)
    with pytest.raises(GateError, match='no measured pose never'):
        gate.activate(0.0)
    gate.measure_pose(flange_at(), 0.0, 0.0)
    gate.measure_wrench(np.zeros(6), 0.0)
    with pytest.raises(GateError, match='no measured pose for 1.00 s'):
        gate.activate(1.0)
    with pytest.raises(Refused, match='inactive'):
        gate.command(delta(dz=0.01), 0.0)
    assert gate.tick(0.0, 0.01) is None


def test_deltas_move_the_commanded_equilibrium_not_the_measured_pose():
    gate = active_gate()
    start = gate.grasp_pose(gate.equilibrium)
    for step in range(5):
        # under contact the arm lags its equilibrium: measured stays 5 mm above the start
        gate.measure_pose(flange_at(z=0.405), 0.01 * (step + 1), 0.01 * (step + 1))
        gate.command(delta(dz=-0.002), 0.0)
    np.testing.assert_allclose(gate.grasp_pose(gate.equilibrium),
                               start @ delta(dz=-0.010), atol=1e-12)


def test_the_step_bound_shortens_a_delta_and_keeps_its_direction():
    limits = replace(GateLimits(), max_step=0.01, max_step_rotation=0.1)
    bounded, scaled = bound_delta(delta(dy=0.03, dz=0.04, dphi=0.05), 0.01, 0.1)
    assert scaled and np.linalg.norm(bounded[:3, 3]) == pytest.approx(0.01)
    np.testing.assert_allclose(bounded[:3, 3] / 0.01, [0, 0.6, 0.8], atol=1e-12)
    assert math.atan2(bounded[2, 1], bounded[1, 1]) == pytest.approx(0.05 * 0.2)
    gate = active_gate(limits)
    assert gate.command(delta(dphi=0.5), 0.0) == ['step bound']
    assert np.linalg.norm(rotation_error(gate.equilibrium, gate.measured)) == pytest.approx(0.1)


def test_the_workspace_box_clamps_every_equilibrium():
    gate = active_gate(replace(GateLimits(), workspace_z=0.03))
    start = gate.grasp_pose(gate.equilibrium)[:3, 3]
    notes = [gate.command(delta(dz=-0.02), 0.0) for _ in range(3)]
    assert notes == [[], ['workspace'], ['workspace']]
    assert gate.grasp_pose(gate.equilibrium)[2, 3] == pytest.approx(start[2] - 0.03)


def test_the_wrench_limit_holds_within_one_message_until_a_new_activation():
    gate = active_gate()
    gate.command(delta(dz=-0.02), 0.0)
    target, _ = gate.tick(0.01, 0.01)
    assert not np.allclose(target, gate.measured)
    gate.measure_pose(flange_at(z=0.399), 0.02, 0.02)
    gate.measure_wrench([0, 0, 45.0, 0, 0, 0], 0.02)
    assert gate.hold_cause.startswith('wrench limit: force 45.0 N > 25 N')
    # the very next command holds where the arm is, and stays there
    for step in range(3):
        target, twist = gate.tick(0.02 + 0.01 * step, 0.01)
        np.testing.assert_array_equal(target, flange_at(z=0.399))
        assert not np.any(twist)
    with pytest.raises(Refused, match='held'):
        gate.command(delta(dz=0.01), 0.0)
    gate.measure_wrench(np.zeros(6), 0.05)
    assert gate.hold_cause is not None  # a calm wrench does not release the hold
    gate.deactivate()
    gate.activate(0.05)
    assert gate.hold_cause is None and gate.command(delta(dz=0.01), 0.0) == []


def test_a_torque_beyond_its_limit_holds_too():
    gate = active_gate()
    gate.measure_wrench(transform_wrench([0, 0, 0, 5.0, 0, 0], MOUNTING.sensor_to_grasp), 0.0)
    assert gate.hold_cause.startswith('wrench limit: torque 5.00 N m')


def test_the_deadman_holds_when_the_measurements_stop():
    gate = active_gate()
    gate.measure_wrench(np.zeros(6), 0.3)
    assert gate.tick(0.2, 0.01)[0] is not None and gate.hold_cause is None
    gate.command(delta(dz=-0.02), 0.0)
    target, twist = gate.tick(0.3, 0.01)
    assert gate.hold_cause == 'deadman: no measured pose for 0.30 s'
    np.testing.assert_array_equal(target, gate.measured)
    assert not np.any(twist)


@settings(deadline=None, max_examples=20)
@given(vectors, vectors)
def test_the_target_moves_within_the_speed_limits_and_reaches_the_equilibrium(offset, turn):
    limits = GateLimits()
    start = flange_at()
    goal = make_transform(axis_angle_to_matrix(turn) @ start[:3, :3],
                          start[:3, 3] + 0.2 * offset)
    current, dt = start, 0.01
    for _ in range(400):
        following = step_toward(current, goal, limits.max_linear_speed * dt,
                                limits.max_angular_speed * dt)
        moved = np.linalg.norm(following[:3, 3] - current[:3, 3])
        turned = np.linalg.norm(rotation_error(following, current))
        assert moved <= limits.max_linear_speed * dt + 1e-12
        assert turned <= limits.max_angular_speed * dt + 1e-9
        current = following
    np.testing.assert_allclose(current, goal, atol=1e-9)


def test_the_twist_points_at_the_equilibrium_within_the_speed_limits():
    gate = active_gate()
    gate.command(delta(dy=0.01), 0.0)
    _, twist = gate.tick(0.01, 0.01)
    np.testing.assert_allclose(twist, [0, GateLimits().twist_gain * 0.01, 0, 0, 0, 0],
                               atol=1e-12)
    gate.command(delta(dy=0.04), 0.0)
    _, twist = gate.tick(0.01, 0.01)
    assert np.linalg.norm(twist[:3]) == pytest.approx(GateLimits().max_linear_speed)
    np.testing.assert_allclose(twist[:3] / np.linalg.norm(twist[:3]), [0, 1, 0], atol=1e-12)
    assert not np.any(twist[3:])


def test_settled_means_still_and_at_the_equilibrium():
    gate = active_gate()
    assert not gate.settled(0.0)  # one pose: no speed yet
    gate.measure_pose(flange_at(), 0.01, 0.01)
    assert gate.settled(0.01)
    gate.command(delta(dz=0.01), 0.0)
    assert not gate.settled(0.01)
    gate.measure_pose(flange_at(z=0.41), 0.02, 0.02)
    assert not gate.settled(0.02)  # at the equilibrium, but moving 1 m/s
    gate.measure_pose(flange_at(z=0.41), 0.03, 0.03)
    assert gate.settled(0.03)
