"""deformation and pose_estimator as separate processes, fed by bag_play from a sample bag."""

import math
from pathlib import Path

from bubble_msgs_py import contract
from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.contract import DEFAULT_QOS, SENSOR_QOS
from bubble_msgs_py.image import image_to_numpy, numpy_to_image
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_msgs_py.process_group import module_command, ProcessGroup
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import time_to_ns
from bubble_perception.closest_point_field import ClosestPointField
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from helpers import Collector, spin_until
import numpy as np
import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import Bool

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'pivoting_marker_20'


def test_perception_nodes_estimate_the_tool_pose_from_a_replayed_bag(rclpy_context, tmp_path):
    poses = Collector(rclpy_context, PoseStamped, contract.TOOL_POSE.name, SENSOR_QOS,
                      'poses')
    truth = Collector(rclpy_context, PoseStamped, contract.SIM_TOOL_POSE.name, SENSOR_QOS,
                      'truth')
    tactile = Collector(rclpy_context, Image, contract.TACTILE.name, SENSOR_QOS, 'tactile')
    contact = Collector(rclpy_context, Bool, contract.TOOL_IN_CONTACT.name, SENSOR_QOS,
                        'contact')
    # The tool's closest-point field is built once per geometry and cached; build it here
    # so the node starts as on a second use instead of spending seconds on it.
    with BagReader(BAG) as reader:
        model = point_cloud_to_xyz(next(reader.messages([contract.TOOL_MODEL.name])).data)
    ClosestPointField(model, cache_dir=tmp_path)
    env = {'BUBBLE_CELL_CACHE': str(tmp_path)}
    with ProcessGroup(env=env) as group:
        deformation = group.start('deformation', module_command(
            'bubble_perception.deformation_node'))
        estimator = group.start('pose_estimator', module_command(
            'bubble_perception.pose_estimator_node'))
        diagnostics = Collector(rclpy_context, DiagnosticArray, contract.DIAGNOSTICS.name,
                                DEFAULT_QOS, 'diagnostics')

        def up(name):
            return any(s.name == name for a in diagnostics.messages for s in a.status)
        # the bag's first two seconds (empty membranes) must reach a running deformation
        # node: wait for both nodes, and give the player's topics time to be discovered
        assert spin_until(diagnostics, lambda: up('deformation') and up('pose_estimator'), 60)
        player = group.start('bag_play', module_command(
            'bubble_msgs_py.bag_play_node', BAG, '-d', '3.0'))
        nodes = [poses, truth, tactile, contact, diagnostics]
        spin_until(nodes, lambda: player.process.poll() is not None, 120)
        spin_until(nodes, lambda: False, 1.0)  # the last estimates
        assert player.wait(10) == 0, player.output
    assert 'reference captured' in deformation.output, deformation.output
    assert 'tool model of 2048 points ready' in estimator.output, estimator.output
    assert len(poses.messages) >= 20, (deformation.output, estimator.output)
    assert any(msg.data for msg in contact.messages)
    tactile_map = image_to_numpy(tactile.messages[-1])
    assert tactile_map.shape == (20, 25, 2) and tactile_map.max() > 0.002
    truth_by_stamp = {time_to_ns(m.header.stamp): m for m in truth.messages}
    errors = []
    for msg in poses.messages:
        stamp = time_to_ns(msg.header.stamp)
        nearest = min(truth_by_stamp, key=lambda t: abs(t - stamp))
        if abs(nearest - stamp) < 30_000_000:
            difference = math.degrees(tool_angle(pose_stamped_to_matrix(msg)) - tool_angle(
                pose_stamped_to_matrix(truth_by_stamp[nearest])))
            errors.append(abs((difference + 180) % 360 - 180))
    assert len(errors) >= 10 and np.median(errors) < 8.0, errors


def test_the_deformation_node_drops_bad_depth_and_says_so(rclpy_context):
    diagnostics = Collector(rclpy_context, DiagnosticArray, contract.DIAGNOSTICS.name,
                            DEFAULT_QOS, 'diagnostics')
    publisher = diagnostics.create_publisher(Image, contract.DEPTH_IMAGE['left'].name,
                                             to_rclpy(SENSOR_QOS))
    with ProcessGroup() as group:
        node = group.start('deformation', module_command('bubble_perception.deformation_node'))

        def counted():
            for array in diagnostics.messages:
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.name == 'deformation' and values.get(
                            'count bad left depth image', '0') != '0':
                        return True
            publisher.publish(numpy_to_image(np.zeros((10, 10), np.float32), '32FC1'))
            return False
        assert spin_until(diagnostics, counted, 30), node.output
        assert 'dropped input: bad left depth image: image is 10x10, expected 224x171' in (
            node.output)
