"""Bad messages of every kind docs/design.md names, into the running closed loop.

For 20 rounds, half a second apart, a vandal publishes, on every input of deformation,
pose_estimator and controller, messages with the wrong encoding or size, NaN, zeros, empty,
undecodable bytes, stamps an hour stale or in the future, and the wrong frame. Every node
must live on, count what it dropped on /diagnostics, send only valid commands, and keep the
loop going afterwards.
"""

import math
import time

from bubble_experiments.closed_loop import ClosedLoop, NODES
from bubble_msgs_py import contract
from bubble_msgs_py.action_space import pivoting_space
from bubble_msgs_py.camera_info import intrinsics_to_camera_info, PICOFLEXX_NOMINAL
from bubble_msgs_py.depth_test_pattern_node import dome_depth
from bubble_msgs_py.image import numpy_to_image
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.point_cloud import xyz_to_point_cloud
from bubble_msgs_py.pose import matrix_to_pose_stamped, vector_to_wrench_stamped
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import make_header
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros

HOUR_NS = 3600 * 10**9
ROUNDS = 20  # of every bad message, half a second apart
SIM = {'task': 'pivoting', 'tool': 'marker_20', 'seed': 3, 'initial_angle_deg': 20.0,
       'initial_grasp_angle_deg': 25.0}
CONTROLLER = {'task': 'pivoting', 'model': 'jacobian', 'goal_angle_deg': 20.0, 'seed': 0,
              'goal_tolerance_deg': 0.0}  # the goal is the feed angle: never hold


def nan_cloud(count, frame=contract.GRASP_FRAME):
    msg = xyz_to_point_cloud(np.zeros((count, 3)), 0, frame)
    msg.data = np.full((count, 3), np.nan, '<f4').tobytes()
    return msg


def nan_pose(frame):
    msg = PoseStamped(header=make_header(0, frame))
    msg.pose.position.x = math.nan
    return msg


def bad_messages(now_ns):
    """Return [(topic, message or bytes)]: one round of every kind of bad input."""
    future, stale = now_ns + HOUR_NS, now_ns - HOUR_NS
    dome = dome_depth()
    depth = []
    for side in contract.SIDES:
        topic = contract.DEPTH_IMAGE[side]
        frame = contract.CAMERA_FRAMES[side]
        depth += [(topic, numpy_to_image(np.zeros((171, 224, 3), np.uint8), 'rgb8', now_ns,
                                         frame)),
                  (topic, numpy_to_image(np.zeros((10, 10), np.float32), '32FC1', now_ns)),
                  (topic, numpy_to_image(np.full((171, 224), np.nan, np.float32), '32FC1',
                                         now_ns, frame)),
                  (topic, numpy_to_image(np.zeros((171, 224), np.float32), '32FC1', now_ns,
                                         frame)),
                  (topic, Image(header=make_header(now_ns, frame), encoding='32FC1')),
                  (topic, b'\x00\x01\x00\x00\xff\xff'),
                  (topic, numpy_to_image(dome, '32FC1', future, frame)),  # a future pair
                  (topic, numpy_to_image(dome, '32FC1', stale, frame))]
        info = intrinsics_to_camera_info(PICOFLEXX_NOMINAL, now_ns, frame)
        info.k = [0.0] * 9
        depth += [(contract.CAMERA_INFO[side], info),
                  (contract.CAMERA_INFO[side], b'\x00\x01\x00\x00')]
    nan_wrench = WrenchStamped(header=make_header(now_ns, contract.GRASP_FRAME))
    nan_wrench.wrench.force.z = math.nan
    zero_quaternion = matrix_to_pose_stamped(np.eye(4), now_ns, contract.BASE_FRAME)
    zero_quaternion.pose.orientation.w = 0.0
    tactile = contract.TACTILE
    return depth + [
        (contract.GRIPPER_WIDTH, Float64(data=math.nan)),
        (contract.GRIPPER_WIDTH, Float64(data=-0.01)),
        (contract.WRENCH, nan_wrench),
        (contract.WRENCH, vector_to_wrench_stamped(np.zeros(6), now_ns, contract.BASE_FRAME)),
        (contract.WRENCH, b'\x00\x01'),
        (contract.GRASP_POSE, zero_quaternion),
        (contract.GRASP_POSE, nan_pose(contract.BASE_FRAME)),
        (contract.GRASP_POSE, matrix_to_pose_stamped(np.eye(4), stale, contract.BASE_FRAME)),
        (contract.IMPRINT, nan_cloud(50)),
        (contract.IMPRINT, xyz_to_point_cloud(np.zeros((0, 3)), now_ns, contract.GRASP_FRAME)),
        (contract.IMPRINT, xyz_to_point_cloud(np.zeros((50, 3)), now_ns, 'base_link')),
        (contract.TOOL_MODEL, xyz_to_point_cloud(np.zeros((3, 3)), now_ns, contract.TOOL_FRAME)),
        (contract.TOOL_MODEL, xyz_to_point_cloud(np.zeros((300_000, 3)), now_ns,
                                                 contract.TOOL_FRAME)),  # 3.6 MB
        (contract.TOOL_POSE, nan_pose(contract.GRASP_FRAME)),
        (contract.TOOL_POSE, matrix_to_pose_stamped(np.eye(4), now_ns, 'base_link')),
        (contract.TOOL_POSE, matrix_to_pose_stamped(np.eye(4), stale, contract.GRASP_FRAME)),
        (tactile, numpy_to_image(np.zeros((20, 25), np.float32), '32FC1', now_ns,
                                 contract.GRASP_FRAME)),
        (tactile, numpy_to_image(np.full((20, 25, 2), np.nan, np.float32), '32FC2', now_ns,
                                 contract.GRASP_FRAME)),
        (tactile, numpy_to_image(np.zeros((20, 25, 2), np.float32), '32FC2', now_ns, 'x')),
        (contract.CONTROLLER_GOAL, nan_pose(contract.GRASP_FRAME)),
        (contract.REFERENCE_DEPTH['left'], numpy_to_image(np.zeros((5, 5), np.float32),
                                                          '32FC1', now_ns)),
    ]


# the causes each node must have counted
EXPECTED = {
    'deformation': ['bad left depth image', 'bad right depth image',
                    'bad left camera_info', 'undecodable /bubbles/left/depth/image_raw',
                    'undecodable /bubbles/left/depth/camera_info',
                    'bad gripper width'],
    'pose_estimator': ['bad wrench', 'bad grasp', 'bad imprint', 'bad tool model',
                       'undecodable /arm/wrench'],
    'controller': ['bad tactile', 'bad wrench', 'bad grasp_pose', 'bad tool_pose',
                   'bad width', 'bad tool model', 'bad goal', 'bad left reference',
                   'out-of-order tool_pose', 'out-of-order grasp_pose'],
}


def missing_causes(diagnostics):
    """Return {node: [expected causes it has not counted yet]} for the nodes missing some."""
    missing = {name: [c for c in causes
                      if int(diagnostics.get(name, {}).get(f'count {c}', 0)) == 0]
               for name, causes in EXPECTED.items()}
    return {name: causes for name, causes in missing.items() if causes}


def test_bad_messages_of_every_kind_are_dropped_counted_and_survived():
    with ClosedLoop(SIM, CONTROLLER) as loop:
        watcher = loop.watcher
        publishers = {}
        for topic, _ in bad_messages(2 * HOUR_NS):
            if topic.name not in publishers:
                publishers[topic.name] = watcher.create_publisher(
                    message_class(topic.msg_type), topic.name, to_rclpy(topic.qos))
        assert loop.start_with_empty_membranes(), watcher.reporting
        assert loop.spin_until(lambda: len(watcher.steps) >= 2, 120), \
            loop.processes['controller'].output[-3000:]
        sent = 0
        for _ in range(ROUNDS):
            for topic, msg in bad_messages(watcher.get_clock().now().nanoseconds):
                publishers[topic.name].publish(msg)
                sent += 1
            loop.spin(0.5)
        after = time.monotonic()
        # its diagnostics say why a stalled controller holds (a stale input, say)
        assert loop.spin_until(lambda: [s for s in watcher.steps if s['arrival_s'] > after],
                               90), (f"no step since the bad messages; the controller's report "
                                     f"{watcher.diagnostics.get('controller')}, the tool in "
                                     f'the grasp: {watcher.in_grasp}, its output:\n'
                                     + loop.processes['controller'].output[-3000:])
        # every node's diagnostics, once they count every cause (each node reports every second)
        loop.spin_until(lambda: not missing_causes(watcher.diagnostics) and int(
            watcher.diagnostics['deformation'].get('sync clock_jumps', 0)) >= 1, 60)
        assert all(loop.alive().values()), loop.alive()
        space = pivoting_space()
        for _, action in watcher.commands:
            assert np.all(np.isfinite(action)) and space.contains(action, tol=1e-6), action
        counts = {name: {k: int(v) for k, v in watcher.diagnostics[name].items()
                         if k.startswith('count ')} for name in NODES}
        for name, causes in EXPECTED.items():
            missing = [c for c in causes if counts[name].get(f'count {c}', 0) == 0]
            assert not missing, (name, missing, counts[name])
        assert int(watcher.diagnostics['deformation']['sync clock_jumps']) >= 1
        assert sent > 400
