"""Rotations, poses, transforms, wrenches and camera intrinsics: round trips and bad input."""

from bubble_msgs_py.camera_info import (camera_info_to_intrinsics, intrinsics_to_camera_info,
                                        PICOFLEXX_NOMINAL)
from bubble_msgs_py.contract import ContractError, GRASP_FRAME
from bubble_msgs_py.pose import (matrix_to_pose_stamped, matrix_to_transform_stamped,
                                 pose6_to_pose_stamped, pose_stamped_to_matrix,
                                 pose_stamped_to_pose6, transform_stamped_to_matrix,
                                 vector_to_wrench_stamped, wrench_stamped_to_vector)
from bubble_msgs_py.se3 import (axis_angle_to_matrix, is_rotation, matrix_to_axis_angle,
                                matrix_to_pose6, matrix_to_quaternion, pose6_to_matrix,
                                quaternion_to_matrix)
from bubble_msgs_py.stamp import time_to_ns
from geometry_msgs.msg import PoseStamped, TransformStamped
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo

RNG = np.random.default_rng(1)


def random_axis_angles(n):
    axes = RNG.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([RNG.uniform(0, np.pi, n - 4), [0.0, 1e-9, np.pi - 1e-7, np.pi]])
    return axes * angles[:, None]


def test_axis_angle_matrix_round_trip_including_zero_and_pi():
    vectors = random_axis_angles(200)
    matrices = axis_angle_to_matrix(vectors)
    assert np.all(is_rotation(matrices))
    back = axis_angle_to_matrix(matrix_to_axis_angle(matrices))
    np.testing.assert_allclose(back, matrices, atol=1e-6)
    small = np.linalg.norm(vectors, axis=1) < np.pi - 1e-3
    np.testing.assert_allclose(matrix_to_axis_angle(matrices)[small], vectors[small], atol=1e-9)


def test_quaternion_matrix_round_trip_and_sign_convention():
    q = RNG.normal(size=(100, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    back = matrix_to_quaternion(quaternion_to_matrix(q))
    assert np.all(back[:, 3] >= 0)
    np.testing.assert_allclose(back, q * np.sign(q[:, 3:4]), atol=1e-9)


def test_rotation_about_z_by_90_degrees():
    rotation = axis_angle_to_matrix([0, 0, np.pi / 2])
    np.testing.assert_allclose(rotation @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_pose6_round_trip():
    poses = np.concatenate([RNG.normal(size=(50, 3)), random_axis_angles(50)], axis=1)
    np.testing.assert_allclose(pose6_to_matrix(matrix_to_pose6(pose6_to_matrix(poses))),
                               pose6_to_matrix(poses), atol=1e-9)


def test_pose_stamped_round_trips():
    transform = pose6_to_matrix([0.01, -0.02, 0.3, 0.1, 0.2, -0.3])
    msg = matrix_to_pose_stamped(transform, 42, GRASP_FRAME)
    assert isinstance(msg, PoseStamped) and time_to_ns(msg.header.stamp) == 42
    np.testing.assert_allclose(pose_stamped_to_matrix(msg, GRASP_FRAME), transform, atol=1e-12)
    pose6 = [0.01, -0.02, 0.3, 0.1, 0.2, -0.3]
    np.testing.assert_allclose(pose_stamped_to_pose6(pose6_to_pose_stamped(pose6)), pose6,
                               atol=1e-12)


def test_transform_stamped_round_trip():
    transform = pose6_to_matrix([0.0, 0.01, -0.005, 0.2, 0.0, 0.0])
    msg = matrix_to_transform_stamped(transform, 7, GRASP_FRAME, 'next')
    assert isinstance(msg, TransformStamped) and msg.child_frame_id == 'next'
    np.testing.assert_allclose(transform_stamped_to_matrix(msg), transform, atol=1e-12)


def test_slightly_unnormalised_quaternion_is_repaired_and_bad_ones_rejected():
    msg = matrix_to_pose_stamped(np.eye(4))
    msg.pose.orientation.w = 1.005
    np.testing.assert_allclose(pose_stamped_to_matrix(msg), np.eye(4), atol=1e-12)
    for w in (0.0, 2.0, float('nan')):
        msg.pose.orientation.w = w
        with pytest.raises(ContractError, match='orientation'):
            pose_stamped_to_matrix(msg)


def test_pose_rejects_nan_position_wrong_frame_and_non_rigid_matrix():
    msg = matrix_to_pose_stamped(np.eye(4), frame_id='base_link')
    with pytest.raises(ContractError, match="expected 'grasp_frame'"):
        pose_stamped_to_matrix(msg, GRASP_FRAME)
    msg.pose.position.x = float('nan')
    with pytest.raises(ContractError, match='NaN'):
        pose_stamped_to_matrix(msg)
    with pytest.raises(ContractError, match='proper rotation'):
        matrix_to_pose_stamped(np.diag([1.0, 1.0, -1.0, 1.0]))


def test_wrench_round_trip_and_nan_rejection():
    wrench = np.array([1.0, -2.0, 3.5, 0.1, -0.2, 0.3])
    msg = vector_to_wrench_stamped(wrench, 5, GRASP_FRAME)
    np.testing.assert_array_equal(wrench_stamped_to_vector(msg, GRASP_FRAME), wrench)
    msg.wrench.torque.y = float('nan')
    with pytest.raises(ContractError, match='wrench holds NaN'):
        wrench_stamped_to_vector(msg)
    with pytest.raises(ContractError, match='6-vector'):
        vector_to_wrench_stamped([1.0, 2.0])


def test_camera_info_round_trip():
    msg = intrinsics_to_camera_info(PICOFLEXX_NOMINAL, 3, 'cam')
    assert isinstance(msg, CameraInfo) and msg.header.frame_id == 'cam'
    assert camera_info_to_intrinsics(msg) == PICOFLEXX_NOMINAL
    np.testing.assert_array_equal(PICOFLEXX_NOMINAL.matrix, np.asarray(msg.k).reshape(3, 3))


@pytest.mark.parametrize('change, words', [
    ({'width': 0}, 'image size'),
    ({'k': [0.0] * 9}, 'focal lengths must be positive'),
    ({'k': [210.0, 0, 111.5, 0, float('nan'), 85, 0, 0, 1]}, 'finite'),
    ({'k': [210.0, 0, 500.0, 0, 210.0, 85, 0, 0, 1]}, 'outside'),
])
def test_camera_info_rejects_bad_intrinsics(change, words):
    msg = intrinsics_to_camera_info(PICOFLEXX_NOMINAL)
    for key, value in change.items():
        setattr(msg, key, value)
    with pytest.raises(ContractError, match=words):
        camera_info_to_intrinsics(msg)
