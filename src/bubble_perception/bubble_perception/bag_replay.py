"""The perception pipeline over a recorded bag, in process, as fast as the CPU allows.

Reads a bag that follows the contract, or one recorded on a cell through `CellBag`, pairs
the two bubbles' depth images as the `deformation` node does, undistorts them by the bag's
camera_info as it does, captures the reference from the first pairs (the gripper must be
empty then, as in the sample bags), and yields for every later pair the membrane signature,
the estimated tool pose and, where the bag has it (bags from the simulated cell), the
ground truth.

The depth pairs are processed in batches: `batch` consecutive pairs go through the
signature and ICP at once (one ICP of a batch of imprints costs little more than one of a
single imprint). Each pair's ICP still takes its prior tool axis, which picks the sign of the
imprint's main axis (and is the start of an imprint with none, `icp.start_axis`), from the
latest estimate before it, as the `pose_estimator` node does: the batch is fitted with
the prior from before it, and where a pair's start would have come out otherwise from
the estimates before it in the batch (the tool turned by more than about 90 degrees
within it, or an imprint with no main axis), the batch is fitted again from that pair on,
each pair with the random start it drew the first time: the batch size changes no estimate.
"""

from contextlib import nullcontext
from dataclasses import dataclass

from bubble_msgs_py import contract
from bubble_msgs_py.bag import BagReader, CellBag
from bubble_msgs_py.calibration import calibration_path, load_calibration
from bubble_msgs_py.camera_info import camera_info_to_intrinsics
from bubble_msgs_py.image import depth_image_to_metres
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, wrench_stamped_to_vector
from bubble_msgs_py.stamp import time_to_ns
from bubble_msgs_py.sync import ApproximateTimeSynchronizer
from bubble_perception.icp import DOWN, principal_axes, start_of_axes, start_turns
from bubble_perception.pose_estimation import (AxisPrior, PoseEstimate, PoseEstimator,
                                               PoseEstimatorParams)
from bubble_perception.signature import MembraneSignature
from bubble_perception.undistortion import Undistorter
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


BATCH = 16  # larger batches need more fresh memory than their fewer fits save
GRIPPER_WIDTH, WRENCH = contract.GRIPPER_WIDTH.name, contract.WRENCH.name
GRASP_POSE, SIM_TOOL_POSE = contract.GRASP_POSE.name, contract.SIM_TOOL_POSE.name
# the arm's state streams (20 Hz in the sample bags) and how each message becomes a value
STATE = {GRIPPER_WIDTH: lambda msg: float(msg.data), WRENCH: wrench_stamped_to_vector,
         GRASP_POSE: pose_stamped_to_matrix, SIM_TOOL_POSE: pose_stamped_to_matrix}
CAMERA_INFO_SIDES = {contract.CAMERA_INFO[side].name: side for side in ('left', 'right')}


class _Latest:
    """The latest message of each state stream, decoded only when a depth pair needs it.

    Most state messages are superseded before the next depth pair, so deserializing and
    converting each one would be wasted work.
    """

    def __init__(self, reader):
        self._reader, self._raw, self._values = reader, {}, {}

    def put(self, topic, message):
        self._raw[topic] = message
        self._values.pop(topic, None)

    def __contains__(self, topic):
        return topic in self._raw

    def get(self, topic):
        """Return the topic's latest value, or None if it has none yet."""
        if topic not in self._raw:
            return None
        if topic not in self._values:
            self._values[topic] = STATE[topic](self._reader.decode(self._raw[topic]))
        return self._values[topic]


def replay(bag, reference_frames=10, params=PoseEstimatorParams(), cache_dir=None,
           calibration_file=None, batch=BATCH, passthrough=()):
    """Yield a `ReplayStep` for every depth pair of a bag after the reference frames.

    `bag`: a bag path (read as the contract: `CellBag`), or an open `BagReader` or
    `CellBag` (left open; a `CellBag` reads a bag recorded on a cell). The messages of the
    `passthrough` topics are yielded too, as raw `BagMessage`s, in bag order among
    themselves (a step comes out after its batch is complete): one pass over the bag for
    a caller that needs more of it, such as the replay's recorded commands and tool model
    (a passthrough topic that the replay reads too is yielded and read).
    """
    calibration = load_calibration(calibration_path(calibration_file))
    with (nullcontext(bag) if isinstance(bag, (BagReader, CellBag)) else CellBag(bag)) as reader:
        passthrough = [t for t in passthrough if t in reader.topics]
        own = [t for t in TOPICS if t in reader.topics]
        topics = own + [t for t in passthrough if t not in own]
        passthrough, own = set(passthrough), set(own)
        latest, intrinsics, reference = _Latest(reader), {}, {'left': [], 'right': []}
        sync = ApproximateTimeSynchronizer(2, 5, 20_000_000)
        signature = estimator = None
        undistorter = Undistorter()
        pending, prior = [], AxisPrior()  # steps waiting for their batch's estimate
        for message in reader.messages(topics, raw=True):
            topic = message.topic
            if topic in passthrough:
                yield message
                if topic not in own:
                    continue
            if topic in STATE:
                latest.put(topic, message)
            elif topic == contract.TOOL_MODEL.name:
                estimator = PoseEstimator(point_cloud_to_xyz(reader.decode(message)), params,
                                          cache_dir)
            elif topic in CAMERA_INFO_SIDES:
                side = CAMERA_INFO_SIDES[topic]
                if side not in intrinsics:  # the signature keeps the first ones
                    intrinsics[side] = camera_info_to_intrinsics(reader.decode(message))
            else:
                msg = reader.decode(message)
                index = 0 if 'left' in topic else 1
                pair = sync.add(index, time_to_ns(msg.header.stamp),
                                (time_to_ns(msg.header.stamp), depth_image_to_metres(msg)))
                if pair is None or len(intrinsics) < 2 or GRIPPER_WIDTH not in latest:
                    continue
                (stamp, left), (_, right) = pair
                left = undistorter.undistort(left, intrinsics['left'])
                right = undistorter.undistort(right, intrinsics['right'])
                if signature is None:
                    signature = MembraneSignature(intrinsics, calibration)
                if not signature.has_reference:
                    reference['left'].append(np.array(left))
                    reference['right'].append(np.array(right))
                    if len(reference['left']) >= reference_frames:
                        signature.set_reference(reference)
                    continue
                if estimator is None or WRENCH not in latest or GRASP_POSE not in latest:
                    continue
                width = latest.get(GRIPPER_WIDTH)
                pending.append((ReplayStep(stamp, None, None, latest.get(SIM_TOOL_POSE),
                                           latest.get(WRENCH), latest.get(GRASP_POSE), width,
                                           signature), left, right))
                if len(pending) == batch:
                    _perceive(signature, estimator, pending, prior)
                    yield from (step for step, _, _ in pending)
                    pending = []
        if pending:
            _perceive(signature, estimator, pending, prior)
            yield from (step for step, _, _ in pending)


def _perceive(signature, estimator, pending, prior):
    """Fill in the signature frames and pose estimates of pending (step, left, right).

    `prior` (an `AxisPrior`) goes on to the next batch (see `_estimate`).
    """
    steps = [step for step, _, _ in pending]
    frames = signature.process_batch({'left': np.stack([left for _, left, _ in pending]),
                                      'right': np.stack([right for _, _, right in pending])},
                                     [step.width for step in steps])
    for step, frame in zip(steps, frames):
        step.signature = frame
    _estimate(estimator, steps, prior)


def _estimate(estimator, steps, prior):
    """Estimate the steps' poses in one batch (each `estimate` of batch 1).

    `prior`: the `AxisPrior` before the batch. Each step's prior is the axis of the latest
    valid estimate before it (see the module); `prior` is left at the batch's last one.
    """
    imprints = [step.signature.imprint for step in steps]  # one batch's: all the same size
    points = torch.cat([imprint.points for imprint in imprints])
    mask = torch.cat([imprint.mask for imprint in imprints])
    wrench = torch.as_tensor(np.stack([s.wrench for s in steps]))
    grasp_pose = torch.as_tensor(np.stack([s.grasp_pose for s in steps]))
    priors = torch.as_tensor(DOWN if prior.axis is None else prior.axis,
                             dtype=torch.float32).expand(len(steps), 3).clone()
    variances, vectors, _ = principal_axes(points, mask)  # once: the refits' checks read them
    fields = ('transform', 'in_contact', 'rmse', 'valid')
    estimate, start = None, 0
    drawn = estimator.generator.get_state()
    while start is not None:
        if start:  # a refit: the pairs before it keep the random starts they drew
            estimator.generator.set_state(drawn)
            start_turns(start, estimator.params.icp, estimator.generator, estimator.device)
        again = estimator.estimate(points[start:], mask[start:], wrench[start:],
                                   grasp_pose[start:], prior_axis=priors[start:])
        estimate = again if estimate is None else PoseEstimate(*(
            torch.cat([getattr(estimate, name)[:start], getattr(again, name)])
            for name in fields))
        start, prior.axis = _first_wrong_start((variances, vectors), priors, estimate, start,
                                               estimator.params.icp.min_axis_ratio)
    for k, step in enumerate(steps):
        step.estimate = PoseEstimate(*(getattr(estimate, name)[k:k + 1] for name in fields))


def _first_wrong_start(axes, priors, estimate, start, min_axis_ratio):
    """Return the first step from `start` whose own prior would change its start; the prior.

    axes: the imprints' `icp.principal_axes` (variances (B, 2), directions (B, 2, 2));
    priors (B, 3): the ones the fit used, whose rows from the step found on are set to its
    own prior (the latest valid estimate's axis); the start: `icp.start_axis`. Returns
    (None, the prior after the batch) when every start holds.
    """
    current = AxisPrior(priors[start])
    variances, vectors = axes
    for k in range(start, len(variances)):
        own, used = (start_of_axes(variances[k:k + 1], vectors[k:k + 1], axis, min_axis_ratio)
                     for axis in (current.axis, priors[k]))
        if not torch.equal(own, used):
            priors[k:] = current.axis
            return k, current.axis
        current.update(estimate, k)
    return None, current.axis
