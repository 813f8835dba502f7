"""The perception pipeline over a recorded bag, in process, as fast as the CPU allows.

Reads a bag that follows the contract, pairs the two bubbles' depth images as the
`deformation` node does, captures the reference from the first pairs (the gripper must be
empty then, as in the sample bags), and yields for every later pair the membrane
signature, the estimated tool pose and, where the bag has it (bags from the simulated
cell), the ground truth.
"""

from dataclasses import dataclass

from bubble_msgs_py import contract
from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.calibration import load_calibration
from bubble_msgs_py.camera_info import camera_info_to_intrinsics
from bubble_msgs_py.image import depth_image_to_metres
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, wrench_stamped_to_vector
from bubble_msgs_py.resources import config_file
from bubble_msgs_py.stamp import time_to_ns
from bubble_msgs_py.sync import ApproximateTimeSynchronizer
from bubble_perception.pose_estimation import PoseEstimator, PoseEstimatorParams
from bubble_perception.signature import MembraneSignature
import numpy as np
import torch

TOPICS = [contract.DEPTH_IMAGE['left'].name, contract.DEPTH_IMAGE['right'].name,
          contract.CAMERA_INFO['left'].name, contract.CAMERA_INFO['right'].name,
          contract.GRIPPER_WIDTH.name, contract.WRENCH.name, contract.GRASP_POSE.name,
          contract.TOOL_MODEL.name, contract.SIM_TOOL_POSE.name]


@dataclass
class ReplayStep:
    """One processed depth pair and what the bag said at its time.

    stamp (ns), its `SignatureFrame`, the estimate (batch 1), the truth or None, the latest
    wrench (6,), grasp pose (4, 4) and width (m), and the `MembraneSignature` (with the
    bag's reference) that processed it.
    """

    stamp_ns: int
    signature: object
    estimate: object
    truth: np.ndarray
    wrench: np.ndarray = None
    grasp_pose: np.ndarray = None
    width: float = None
    membranes: object = None


def replay(bag_path, reference_frames=10, params=PoseEstimatorParams(), cache_dir=None,
           calibration_file=None):
    """Yield a `ReplayStep` for every depth pair of a bag after the reference frames."""
    calibration = load_calibration(calibration_file or config_file('bubble_msgs_py',
                                                                   'calibration.yaml'))
    with BagReader(bag_path) as reader:
        topics = [t for t in TOPICS if t in reader.topics]
        latest, intrinsics, reference = {}, {}, {'left': [], 'right': []}
        sync = ApproximateTimeSynchronizer(2, 5, 20_000_000)
        signature = estimator = prior = None
        for message in reader.messages(topics):
            topic, msg = message.topic, message.data
            if topic == contract.TOOL_MODEL.name:
                estimator = PoseEstimator(point_cloud_to_xyz(msg), params, cache_dir)
            elif topic in (contract.CAMERA_INFO['left'].name,
                           contract.CAMERA_INFO['right'].name):
                side = 'left' if 'left' in topic else 'right'
                intrinsics[side] = camera_info_to_intrinsics(msg)
            elif topic == contract.GRIPPER_WIDTH.name:
                latest['width'] = float(msg.data)
            elif topic == contract.WRENCH.name:
                latest['wrench'] = wrench_stamped_to_vector(msg)
            elif topic == contract.GRASP_POSE.name:
                latest['grasp'] = pose_stamped_to_matrix(msg)
            elif topic == contract.SIM_TOOL_POSE.name:
                latest['truth'] = pose_stamped_to_matrix(msg)
            else:
                index = 0 if 'left' in topic else 1
                pair = sync.add(index, time_to_ns(msg.header.stamp),
                                (time_to_ns(msg.header.stamp), depth_image_to_metres(msg)))
                if pair is None or len(intrinsics) < 2 or 'width' not in latest:
                    continue
                (stamp, left), (_, right) = pair
                if signature is None:
                    signature = MembraneSignature(intrinsics, calibration)
                if not signature.has_reference:
                    reference['left'].append(np.array(left))
                    reference['right'].append(np.array(right))
                    if len(reference['left']) >= reference_frames:
                        signature.set_reference(reference)
                    continue
                if estimator is None or 'wrench' not in latest or 'grasp' not in latest:
                    continue
                frame = signature.process({'left': left, 'right': right}, latest['width'])
                estimate = estimator.estimate(
                    frame.imprint.points, frame.imprint.mask,
                    torch.as_tensor(latest['wrench'])[None],
                    torch.as_tensor(latest['grasp'])[None], prior_axis=prior)
                if bool(estimate.valid[0]):  # an empty imprint says nothing of the axis
                    prior = estimate.transform[0, :3, 2]
                yield ReplayStep(stamp, frame, estimate, latest.get('truth'),
                                 latest['wrench'], latest['grasp'], latest['width'], signature)
