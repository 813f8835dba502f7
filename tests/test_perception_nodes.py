"""deformation and pose_estimator as separate processes, fed over DDS from a sample bag."""

import math
from pathlib import Path

from bubble_msgs_py import contract
from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.contract import DEFAULT_QOS, SENSOR_QOS
from bubble_msgs_py.image import image_to_numpy, numpy_to_image
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_msgs_py.process_group import module_command, ProcessGroup
from bubble_msgs_py.qos import adapt_to_offers, to_rclpy
from bubble_msgs_py.stamp import time_to_ns
from bubble_perception.closest_point_field import ClosestPointField
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from helpers import Collector, spin_until
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import Bool

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'pivoting_marker_20'


class BagFeeder(Node):
    """Publishes a bag's messages as recorded bytes, on publishers with its offered QoS."""

    def __init__(self, context, reader):
        super().__init__('bag_feeder', context=context)
        self.publishers_by_topic = {
            topic: self.create_publisher(message_class(info.msg_type), topic,
                                         to_rclpy(adapt_to_offers(info.offered_qos)))
            for topic, info in reader.topics.items() if info.count}

    def publish(self, message):
        self.publishers_by_topic[message.topic].publish(message.data)


def latest_values(diagnostics, name):
    """Return the {key: value} of the latest status `name` in the collected arrays, or {}."""
    for array in reversed(diagnostics.messages):
        for status in array.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values}
    return {}


def test_perception_nodes_estimate_the_tool_pose_from_a_replayed_bag(rclpy_context, tmp_path):
    poses = Collector(rclpy_context, PoseStamped, contract.TOOL_POSE.name, SENSOR_QOS,
                      'poses')
    tactile = Collector(rclpy_context, Image, contract.TACTILE.name, SENSOR_QOS, 'tactile')
    contact = Collector(rclpy_context, Bool, contract.TOOL_IN_CONTACT.name, SENSOR_QOS,
                        'contact')
    with BagReader(BAG) as reader:
        model = point_cloud_to_xyz(next(reader.messages([contract.TOOL_MODEL.name])).data)
        truth = list(reader.messages([contract.SIM_TOOL_POSE.name]))
        recorded = list(reader.messages(raw=True))
        assert len(recorded) == reader.message_count
        pair_count = reader.topics[contract.DEPTH_IMAGE['right'].name].count
        feeder = BagFeeder(rclpy_context, reader)
    # The tool's closest-point field is built once per geometry and cached; build it here
    # so the node starts as on a second use instead of spending seconds on it.
    ClosestPointField(model, cache_dir=tmp_path)
    env = {'BUBBLE_CELL_CACHE': str(tmp_path)}
    with ProcessGroup(env=env) as group:
        deformation = group.start('deformation', module_command(
            'bubble_perception.deformation_node'))
        estimator = group.start('pose_estimator', module_command(
            'bubble_perception.pose_estimator_node'))
        diagnostics = Collector(rclpy_context, DiagnosticArray, contract.DIAGNOSTICS.name,
                                DEFAULT_QOS, 'diagnostics')
        nodes = [poses, tactile, contact, diagnostics, feeder]

        def handled():  # imprints the pose estimator has estimated from or counted
            values = latest_values(diagnostics, 'pose_estimator')
            return int(values.get('estimates', 0)) + sum(
                int(v) for k, v in values.items() if k.startswith('count '))

        def up(name):
            return any(s.name == name for a in diagnostics.messages for s in a.status)

        def connected():  # both ways: the nodes' inputs and what the test collects
            inputs = [*contract.DEPTH_IMAGE.values(), *contract.CAMERA_INFO.values(),
                      contract.GRIPPER_WIDTH, contract.WRENCH, contract.GRASP_POSE,
                      contract.TOOL_MODEL]
            return (all(feeder.publishers_by_topic[t.name].get_subscription_count() > 0
                        for t in inputs)
                    and all(c.subscription.get_publisher_count() > 0
                            for c in (poses, tactile, contact)))
        assert spin_until(nodes, lambda: up('deformation') and up('pose_estimator')
                          and connected(), 60)
        # The bag plays message by message, each depth pair once the one before has gone
        # through both nodes (its tactile map and pose, or its count on /diagnostics), so
        # that the nodes see every message of the bag, however slowly they run.
        pairs = imprints = 0
        for message in recorded:
            feeder.publish(message)
            if message.topic == contract.TOOL_MODEL.name:
                assert spin_until(nodes, lambda: 'points ready' in estimator.output, 60), (
                    estimator.output)
            if message.topic != contract.DEPTH_IMAGE['right'].name:
                continue
            pairs += 1
            stamp = time_to_ns(deserialize_message(message.data, Image).header.stamp)

            def stamped(collector):
                return any(time_to_ns(m.header.stamp) == stamp for m in collector.messages)

            def paired():
                return stamped(tactile) or int(latest_values(
                    diagnostics, 'deformation').get('sync emitted', 0)) >= pairs
            spin_until(nodes, paired, 30)
            if not stamped(tactile):
                continue  # a reference frame, or one without camera_info or width yet
            imprints += 1
            if not spin_until(nodes, lambda: stamped(poses) or handled() >= imprints, 20):
                imprints = handled()  # an imprint it never got: pace on what it counts
    assert pairs == pair_count  # every depth pair went out
    assert 'reference captured' in deformation.output, deformation.output
    assert 'tool model of 2048 points ready' in estimator.output, estimator.output
    assert len(poses.messages) >= 20, (deformation.output, estimator.output)
    assert any(msg.data for msg in contact.messages)
    tactile_map = image_to_numpy(tactile.messages[-1])
    assert tactile_map.shape == (20, 25, 2) and tactile_map.max() > 0.002
    truth_by_stamp = {time_to_ns(m.data.header.stamp): m.data for m in truth}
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
