"""One decoder per contract topic: message -> numpy value, with the contract's checks.

Every node that reads a contract topic decodes it through `DECODERS`, so that a message is
held to the same frame, size and finiteness checks wherever it arrives. A decoder raises
ContractError (a ValueError) for a message that breaks the contract; the node drops it.

    tactile signature (2, 20, 25) float32 m, channel 0 left; depth (171, 224) m;
    wrench (6,) N, N m; poses (4, 4); width float m; point clouds (N, 3) m;
    camera_info a `PinholeIntrinsics`.
"""

import math

from bubble_msgs_py import contract
from bubble_msgs_py.camera_info import camera_info_to_intrinsics
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.image import depth_image_to_metres, image_to_numpy
from bubble_msgs_py.point_cloud import check_tool_model, point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, wrench_stamped_to_vector
import numpy as np


def _expect_frame(msg, frame, what):
    if msg.header.frame_id != frame:
        raise ContractError(f'{what} in frame {msg.header.frame_id!r}, expected {frame!r}')


def tactile_signature(msg):
    """Return the 25x20 32FC2 tactile signature as (2, 20, 25) float32 (m), grasp frame."""
    _expect_frame(msg, contract.GRASP_FRAME, 'tactile signature')
    tactile = image_to_numpy(msg)
    if tactile.shape != (20, 25, 2) or not np.all(np.isfinite(tactile)):
        raise ContractError(f'tactile signature must be finite 25x20 32FC2, got '
                            f'{tactile.shape}')
    return np.moveaxis(tactile, -1, 0).astype(np.float32)


def gripper_width(msg):
    """Return a measured grasp width (m): finite and not negative."""
    if not math.isfinite(msg.data) or msg.data < 0:
        raise ContractError(f'width {msg.data}')
    return float(msg.data)


def imprint(msg):
    """Return the imprint cloud's points (N, 3) in the grasp frame (m)."""
    _expect_frame(msg, contract.GRASP_FRAME, 'imprint')
    return point_cloud_to_xyz(msg)


def tool_model(msg):
    """Return the tool model's points (P, 3), tool frame (m), of a usable count."""
    return check_tool_model(point_cloud_to_xyz(msg))


def depth_image(msg):
    """Return a 224x171 depth image as (171, 224) float32 metres."""
    return depth_image_to_metres(msg, expect_size=contract.DEPTH_SIZE)


def grasp_frame_pose(msg):
    """Return a PoseStamped in the grasp frame as T_grasp_x (4, 4)."""
    return pose_stamped_to_matrix(msg, contract.GRASP_FRAME)


DECODERS = {
    contract.TACTILE.name: tactile_signature,
    contract.WRENCH.name: lambda msg: wrench_stamped_to_vector(msg, contract.GRASP_FRAME),
    contract.GRASP_POSE.name: lambda msg: pose_stamped_to_matrix(msg, contract.BASE_FRAME),
    contract.GRIPPER_WIDTH.name: gripper_width,
    contract.TOOL_POSE.name: grasp_frame_pose,
    contract.SIM_TOOL_POSE.name: grasp_frame_pose,
    contract.TOOL_MODEL.name: tool_model,
    contract.IMPRINT.name: imprint,
    # a goal's frame is not checked: its angle about the grasp axis is all that is read
    contract.CONTROLLER_GOAL.name: pose_stamped_to_matrix,
}
for _side in contract.SIDES:
    DECODERS[contract.DEPTH_IMAGE[_side].name] = depth_image
    DECODERS[contract.REFERENCE_DEPTH[_side].name] = depth_image
    DECODERS[contract.CAMERA_INFO[_side].name] = camera_info_to_intrinsics


def decode(topic, msg):
    """Return the value of a message of a contract `Topic` (see `DECODERS`).

    Raises:
        ContractError: the message breaks the contract.
        KeyError: the topic has no decoder.
    """
    return DECODERS[topic.name](msg)
