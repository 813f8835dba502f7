"""The arm bridge's core: frames, the equilibrium a delta moves, and the safety gate."""

from dataclasses import replace
import math

from bubble_bringup.arm_gate import (ArmGate, bound_delta, FUTURE_TOLERANCE_S, GateError,
                                     GateLimits, Refused, rotation_error, step_toward)
from bubble_bringup.arm_limits import ArmEnvelope
from bubble_bringup.wrench_compensation import GRAVITY
from bubble_msgs_py.calibration import load_arm_mounting
from bubble_msgs_py.cell_limits import load_arm_limits, Payload
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.se3 import (axis_angle_to_matrix, invert_transform, make_transform,
                                rotation_x, transform_wrench)
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

CALIBRATION = config_file('bubble_msgs_py', 'calibration.yaml')
MOUNTING = load_arm_mounting(CALIBRATION)
LIMITS, SURFACE = load_arm_limits(CALIBRATION)
ENVELOPE = ArmEnvelope(LIMITS, SURFACE, MOUNTING)
NO_PAYLOAD = Payload(0.0, np.zeros(3))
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
    gate = new_gate()
    np.testing.assert_allclose(gate.flange_pose(gate.grasp_pose(flange)), flange, atol=1e-12)


def test_a_push_on_the_tool_tip_reads_as_a_torque_at_the_sensor_and_not_at_the_grasp():
    gate = new_gate()
    # 10 N along the grasp's y, applied at the grasp's origin: in the sensor frame it is a
    # force along -y and, 0.15 m away, a torque
    at_sensor = transform_wrench([0, 10.0, 0, 0, 0, 0], MOUNTING.sensor_to_grasp)
    assert np.linalg.norm(at_sensor[3:]) == pytest.approx(1.5)
    np.testing.assert_allclose(gate.measure_wrench(at_sensor, 0.0), [0, 10.0, 0, 0, 0, 0],
                               atol=1e-12)


def flange_at(z=0.4, y=0.0):
    """Return the flange pointing down at the table: its z is the grasp's -z."""
    return make_transform(np.diag([1.0, -1.0, -1.0]), [0.0, y, z])


def new_gate(limits=GateLimits(), envelope=ENVELOPE, payload=NO_PAYLOAD):
    return ArmGate(limits, MOUNTING, envelope, payload)


def active_gate(limits=GateLimits(), measured=None, envelope=ENVELOPE):
    gate = new_gate(limits, envelope)
    gate.measure_pose(flange_at() if measured is None else measured, 0.0, 0.0)
    gate.measure_wrench(np.zeros(6), 0.0)
    gate.activate(0.0)
    return gate


def delta(dy=0.0, dz=0.0, dphi=0.0):
    return make_transform(rotation_x(dphi), [0.0, dy, dz])


def test_activation_needs_fresh_measurements():
    gate = new_gate()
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


def test_the_grasp_box_is_absolute_and_not_re_centred_at_activation():
    gate = active_gate()
    floor = LIMITS.grasp_box[1][2]
    for cycle in range(3):  # each cycle starts from the last measured pose, higher up
        for _ in range(20):
            notes = gate.command(delta(dz=0.05), 0.0)
        assert notes and notes[-1].startswith('limits: grasp z')
        top = gate.equilibrium.copy()
        assert gate.grasp_pose(top)[2, 3] == pytest.approx(floor)
        gate.deactivate()
        gate.measure_pose(top, 1.0 + cycle, 0.0)  # the arm went there
        gate.measure_wrench(np.zeros(6), 0.0)
        gate.activate(0.0)
    assert gate.grasp_pose(gate.equilibrium)[2, 3] == pytest.approx(floor)


def test_rotations_cannot_swing_the_flange_out_or_tilt_the_grasp_past_its_limit():
    gate = active_gate()
    for _ in range(6):  # six 0.6 rad turns: 206 degrees asked for
        notes = gate.command(delta(dphi=0.6), 0.0)
    grasp = gate.grasp_pose(gate.equilibrium)
    assert notes and 'tilt' in notes[-1]
    assert ENVELOPE.tilt(grasp) == pytest.approx(LIMITS.max_tilt, abs=1e-6)
    assert not ENVELOPE.violations(grasp)


def test_no_gripper_point_goes_below_the_surface_and_a_sideways_delta_slides_along_it():
    gate = active_gate(measured=flange_at(z=0.3))
    for _ in range(10):
        notes = gate.command(delta(dz=-0.05), 0.0)
    assert notes[-1].startswith('limits: ') and 'gripper' in notes[-1]
    grasp = gate.grasp_pose(gate.equilibrium)
    lowest = np.min(SURFACE.height(ENVELOPE.gripper_points(grasp)))
    assert lowest == pytest.approx(LIMITS.surface_margin, abs=1e-9)
    gate.command(delta(dy=0.02, dz=-0.02), 0.0)  # down and along: along, at the margin
    slid = gate.grasp_pose(gate.equilibrium)
    assert slid[1, 3] == pytest.approx(grasp[1, 3] + 0.02)
    assert slid[2, 3] == pytest.approx(grasp[2, 3])


@settings(deadline=None, max_examples=40)
@given(st.lists(st.tuples(*[st.floats(-0.5, 0.5, allow_nan=False)] * 6), min_size=1,
                max_size=25))
def test_no_sequence_of_deltas_leaves_the_limits(deltas):
    gate = active_gate(replace(GateLimits(), max_step=0.5, max_step_rotation=3.1))
    for values in deltas:
        step = make_transform(axis_angle_to_matrix(np.array(values[3:]) * 6.0),
                              np.array(values[:3]))
        gate.command(step, 0.0)
        assert ENVELOPE.violations(gate.grasp_pose(gate.equilibrium)) == []


def test_activation_outside_the_limits_is_refused_with_what_is_out():
    gate = new_gate()
    gate.measure_pose(flange_at(z=0.9), 0.0, 0.0)
    gate.measure_wrench(np.zeros(6), 0.0)
    with pytest.raises(GateError, match='outside the limits: grasp z 0.700 m outside its box'):
        gate.activate(0.0)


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
    assert target is None and not np.any(twist)  # no stale pose: the driver keeps its last
    np.testing.assert_array_equal(gate.equilibrium, gate.measured)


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


def test_a_held_gate_follows_the_measured_pose_and_never_snaps_back():
    gate = active_gate()
    gate.command(delta(dz=0.02), 0.0)
    gate.tick(0.01, 0.01)
    gate.measure_wrench([0, 0, 1000.0, 0, 0, 0], 0.01)
    assert gate.hold_cause.startswith('wrench limit')
    # a person guides the held arm 200 mm along y: the target goes with it
    for step in range(1, 21):
        gate.measure_pose(flange_at(y=0.01 * step), 0.01 + 0.01 * step, 0.01 + 0.01 * step)
        gate.measure_wrench(np.zeros(6), 0.01 + 0.01 * step)
        target, twist = gate.tick(0.01 + 0.01 * step, 0.01)
        np.testing.assert_array_equal(target, flange_at(y=0.01 * step))
        assert not np.any(twist)
    # the measurements stop: nothing is sent rather than a stale pose
    assert gate.tick(1.0, 0.01)[0] is None


def test_a_jump_of_the_measured_pose_holds_and_re_syncs():
    gate = active_gate()
    gate.command(delta(dz=0.02), 0.0)
    gate.measure_pose(flange_at(y=0.2), 0.01, 0.01)  # the driver restarted elsewhere
    assert gate.hold_cause.startswith('pose jump: the measured flange moved 200 mm')
    np.testing.assert_array_equal(gate.tick(0.01, 0.01)[0], flange_at(y=0.2))
    with pytest.raises(Refused, match='held'):
        gate.command(delta(dz=0.01), 0.0)


def test_the_tracking_watchdog_holds_when_the_arm_does_not_follow():
    limits = GateLimits()
    gate = active_gate()
    gate.command(delta(dz=0.05), 0.0)
    now = 0.0
    while gate.hold_cause is None and now < 5.0:  # the arm is stuck at its start
        now += 0.01
        gate.measure_pose(flange_at(), now, now)
        gate.measure_wrench(np.zeros(6), now)
        gate.command(delta(dz=0.05), 0.0)
        gate.tick(now, 0.01)
    assert gate.hold_cause.startswith('tracking error: the target and the measured flange')
    # apart beyond the bound from about 0.5 s (0.1 m/s): held tracking_timeout later
    assert now == pytest.approx(limits.max_tracking_error / limits.max_linear_speed
                                + limits.tracking_timeout, abs=0.03)


def test_an_over_limit_wrench_holds_out_of_order_and_in_a_wrong_frame():
    gate = active_gate()
    gate.measure_wrench([0, 0, 60.0, 0, 0, 0], 0.0, in_order=False)
    assert gate.hold_cause == 'wrench limit: force 60.0 N > 25 N (out of order)'
    assert np.all(gate.wrench == 0)  # the measurement is still the one in order
    gate = active_gate()
    gate.check_unframed_wrench([0, 0, 0, 0, 0, 3.0], 'tool0')
    assert gate.hold_cause == "wrench limit: torque 3.00 N m > 2.5 N m (a wrench in frame 'tool0')"


def test_a_future_stamped_delta_is_refused():
    gate = active_gate()
    with pytest.raises(Refused, match='future-stamped command'):
        gate.command(delta(dz=0.01), -2 * FUTURE_TOLERANCE_S)
    assert gate.command(delta(dz=0.01), -FUTURE_TOLERANCE_S / 2) == []


def test_the_payload_weight_and_the_sensor_offset_do_not_read_as_contact():
    payload = Payload(1.5, np.array([0.0, 0.0, 0.12]))
    gate = new_gate(payload=payload)
    offset = np.array([0.8, -0.3, 2.0, 0.01, 0.02, -0.05])
    sensor_rotation = MOUNTING.flange_to_grasp @ invert_transform(MOUNTING.sensor_to_grasp)

    def reading(flange):
        """Return what the sensor reads with nothing in contact: its offset and the weight."""
        to_sensor = (flange[:3, :3] @ sensor_rotation[:3, :3]).T
        force = to_sensor @ [0, 0, -1.5 * GRAVITY]
        return offset + np.r_[force, np.cross(payload.centre_of_mass, force)]

    down = flange_at()
    gate.measure_pose(down, 0.0, 0.0)
    gate.tare([(reading(down), down)])
    np.testing.assert_allclose(gate.compensation.offset, offset, atol=1e-12)
    # the wrist turned 80 degrees: the weight turns with it, and is no contact
    turned = down @ make_transform(rotation_x(np.radians(80.0)))
    gate.measure_pose(turned, 0.1, 0.1)
    np.testing.assert_allclose(gate.measure_wrench(reading(turned), 0.1), np.zeros(6),
                               atol=1e-9)
    uncompensated = new_gate()
    uncompensated.measure_pose(turned, 0.1, 0.1)
    assert np.linalg.norm(uncompensated.measure_wrench(reading(turned), 0.1)[:3]) > 14.0
    # taring while commanding the arm is refused: a contact would become the offset
    gate.measure_wrench(reading(turned), 0.1)
    gate.activate(0.1)
    with pytest.raises(GateError, match='cannot tare while commanding'):
        gate.tare([(reading(turned), turned)])
