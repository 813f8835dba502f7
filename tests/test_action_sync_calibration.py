"""Action <-> commands, the approximate-time synchroniser, and the calibration file."""

from bubble_msgs_py.action import action_to_commands, action_to_delta_matrix, commands_to_action
from bubble_msgs_py.calibration import CalibrationError, load_calibration
from bubble_msgs_py.contract import ContractError, GRASP_FRAME
from bubble_msgs_py.pose import matrix_to_transform_stamped
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.se3 import axis_angle_to_matrix, make_transform
from bubble_msgs_py.stamp import StampGuard
from bubble_msgs_py.sync import ApproximateTimeSynchronizer
import numpy as np
import pytest


def test_action_round_trip_through_the_command_messages():
    action = np.array([0.02, -0.015, 0.004, np.pi / 7])
    width, delta = action_to_commands(action, stamp_ns=11)
    assert width.data == pytest.approx(0.02)
    assert delta.header.frame_id == GRASP_FRAME
    np.testing.assert_allclose(commands_to_action(width, delta), action, atol=1e-12)


def test_action_delta_moves_in_the_grasp_plane():
    delta = action_to_delta_matrix([0.02, 0.01, -0.02, np.pi / 2])
    np.testing.assert_allclose(delta[:3, 3], [0.0, 0.01, -0.02])
    np.testing.assert_allclose(delta[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_actions_out_of_the_grasp_plane_or_invalid_are_rejected():
    width, _ = action_to_commands([0.02, 0, 0, 0])
    off_plane = matrix_to_transform_stamped(
        make_transform(axis_angle_to_matrix([0, 0.1, 0])), frame_id=GRASP_FRAME)
    with pytest.raises(ContractError, match='leaves the grasp plane'):
        commands_to_action(width, off_plane)
    shifted = matrix_to_transform_stamped(make_transform(translation=[0.01, 0, 0]),
                                          frame_id=GRASP_FRAME)
    with pytest.raises(ContractError, match='leaves the grasp plane'):
        commands_to_action(width, shifted)
    with pytest.raises(ContractError, match='NaN'):
        action_to_commands([0.02, np.nan, 0, 0])
    with pytest.raises(ContractError, match='negative'):
        action_to_commands([-0.01, 0, 0, 0])
    _, delta = action_to_commands([0.02, 0, 0, 0], frame_id='base_link')
    with pytest.raises(ContractError, match="expected 'grasp_frame'"):
        commands_to_action(width, delta)


MS = 1_000_000


def test_sync_emits_sets_within_the_slop():
    sync = ApproximateTimeSynchronizer(3, queue_size=5, slop_ns=10 * MS)
    assert sync.add(0, 100 * MS, 'a0') is None
    assert sync.add(1, 104 * MS, 'b0') is None
    assert sync.add(2, 108 * MS, 'c0') == ('a0', 'b0', 'c0')
    assert sync.add(0, 200 * MS, 'a1') is None
    assert sync.add(1, 215 * MS, 'b1') is None  # 15 ms from a1: too far
    assert sync.add(2, 214 * MS, 'c1') is None
    assert sync.add(0, 212 * MS, 'a2') == ('a2', 'b1', 'c1')
    assert sync.stats.emitted == 2


def test_sync_picks_the_nearest_partner():
    sync = ApproximateTimeSynchronizer(2, queue_size=10, slop_ns=20 * MS)
    for stamp in (90, 100, 110):
        sync.add(0, stamp * MS, stamp)
    assert sync.add(1, 103 * MS, 'b') == (100, 'b')
    # 90 and 100 are gone with the emitted set; 110 waits for a partner.
    assert sync.add(1, 111 * MS, 'b2') == (110, 'b2')


def test_sync_drops_out_of_order_and_overflowing_messages():
    sync = ApproximateTimeSynchronizer(2, queue_size=2, slop_ns=5 * MS)
    sync.add(0, 100 * MS, 'a')
    assert sync.add(1, 101 * MS, 'b') == ('a', 'b')
    assert sync.add(0, 99 * MS, 'late') is None
    assert sync.add(0, 100 * MS, 'duplicate') is None
    assert sync.stats.dropped_out_of_order == 2
    for stamp in (200, 300, 400):
        sync.add(0, stamp * MS, stamp)
    assert sync.stats.dropped_queue_full == 1
    assert sync.add(1, 201 * MS, 'b') is None  # 200 fell out of the full queue
    assert sync.add(1, 301 * MS, 'b') == (300, 'b')


def test_sync_follows_a_clock_that_jumps_back():
    sync = ApproximateTimeSynchronizer(2, slop_ns=5 * MS)
    sync.add(0, 3600_000 * MS, 'bogus future')
    assert sync.add(1, 3600_000 * MS, 'bogus future') is not None
    groups = [(sync.add(0, t * MS, t), sync.add(1, t * MS, t)) for t in (100, 200, 300, 400)]
    assert groups[:2] == [(None, None)] * 2 and sync.stats.dropped_out_of_order == 4
    assert groups[2] == (None, (300, 300)) and sync.stats.clock_jumps == 1
    assert groups[3] == (None, (400, 400))
    for t in (399, 400, 399):  # reordered and duplicated, but not a jump
        sync.add(0, t * MS, t)
    assert sync.stats.clock_jumps == 1


def test_stamp_guard_keeps_the_newest_and_follows_a_jump_back():
    guard = StampGuard(max_age_ns=1000 * MS)
    assert [guard.check(t * MS) for t in (100, 200, 200, 150)] == ['new', 'new', 'new', 'old']
    assert guard.check(3600_000 * MS) == 'new'  # a bogus future stamp is taken...
    assert [guard.check(t * MS) for t in (300, 400, 500)] == ['old', 'old', 'jump']
    assert guard.check(600 * MS) == 'new'  # ...and the stream goes on after the jump


def test_sync_rejects_bad_arguments():
    with pytest.raises(ValueError):
        ApproximateTimeSynchronizer(0)
    with pytest.raises(IndexError):
        ApproximateTimeSynchronizer(2).add(2, 0, 'x')


def test_nominal_calibration_puts_each_camera_behind_its_membrane_looking_inward():
    calibration = load_calibration(config_file('bubble_msgs_py', 'calibration.yaml'))
    width = 0.03
    for side, sign in (('left', -1), ('right', 1)):
        camera = calibration[side].grasp_to_camera(width)
        assert camera[0, 3] == pytest.approx(sign * (width / 2 + 0.10))
        optical_axis = camera[:3, 2]
        np.testing.assert_allclose(optical_axis, [-sign, 0, 0], atol=1e-12)
        np.testing.assert_allclose(camera[:3, 1], [0, 0, -1], atol=1e-12)  # image down


@pytest.mark.parametrize('text, words', [
    ('bubbles: [1, 2', 'not valid YAML'),
    ('bubbles: {left: {}}', "missing or malformed entry 'camera_frame'"),
    ('bubbles:\n  left: {camera_frame: c, apex_to_camera: {translation: [0, 0], rotation: '
     '[0, 0, 0, 1]}}\n  right: {}', 'needs 3 finite translation'),
    ('bubbles:\n  left: {camera_frame: c, apex_to_camera: {translation: [0, 0, 0], rotation: '
     '[0, 0, 0, 2]}}\n  right: {}', 'norm 2'),
])
def test_bad_calibration_files_give_one_line_naming_the_file(tmp_path, text, words):
    path = tmp_path / 'calibration.yaml'
    path.write_text(text)
    with pytest.raises(CalibrationError, match=words) as caught:
        load_calibration(path)
    assert str(path) in str(caught.value) and '\n' not in str(caught.value)


def test_missing_calibration_file(tmp_path):
    with pytest.raises(CalibrationError, match='cannot read calibration'):
        load_calibration(tmp_path / 'nope.yaml')
