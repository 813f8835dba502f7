"""Real rclpy over DDS between processes: depth images, bag_record, bag_play."""

from pathlib import Path
import signal
import sys

from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.camera_info import camera_info_to_intrinsics, PICOFLEXX_NOMINAL
from bubble_msgs_py.contract import CAMERA_INFO, DEPTH_IMAGE, QosSpec, SENSOR_QOS
from bubble_msgs_py.depth_test_pattern_node import dome_depth
from bubble_msgs_py.image import image_to_numpy
from bubble_msgs_py.process_group import (module_command, NODE_ENVIRONMENT, node_environment,
                                          NodeProcess)
from helpers import Collector, spin_until
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import CameraInfo, Image

DEPTH = DEPTH_IMAGE['left'].name
INFO = CAMERA_INFO['left'].name
BAGS = Path(__file__).resolve().parents[1] / 'bags'


@pytest.fixture
def pattern():
    """Run the depth test pattern, publishing in its own process at 10 Hz."""
    process = NodeProcess('pattern', module_command('bubble_msgs_py.depth_test_pattern_node',
                                                    '--rate', 10))
    yield process
    assert process.stop() == 0, process.output


@pytest.mark.ros
def test_depth_image_arrives_intact_in_another_process(rclpy_context, pattern):
    images = Collector(rclpy_context, Image, DEPTH, SENSOR_QOS)
    infos = Collector(rclpy_context, CameraInfo, INFO, SENSOR_QOS, name='info_collector')
    assert spin_until(images, lambda: len(images.messages) >= 3, timeout=30), pattern.output
    spin_until(infos, lambda: infos.messages, timeout=10)
    expected = dome_depth()
    for msg in images.messages:
        assert (msg.width, msg.height, msg.encoding) == (224, 171, '32FC1')
        np.testing.assert_array_equal(image_to_numpy(msg), expected)
    assert camera_info_to_intrinsics(infos.messages[0]) == PICOFLEXX_NOMINAL


def record(output, *args):
    return NodeProcess('bag_record', module_command(
        'bubble_msgs_py.bag_record_node', '-o', output, '--flush-interval', '0.2', *args))


@pytest.mark.ros
def test_bag_record_then_bag_play_into_a_live_subscriber(rclpy_context, pattern, tmp_path):
    bag = tmp_path / 'recorded'
    recorder = record(bag, DEPTH, INFO)
    assert recorder.wait_for_line(f'subscribed to {DEPTH}', 30), recorder.output
    assert recorder.wait_for_line(f'subscribed to {INFO}', 30), recorder.output
    probe = Collector(rclpy_context, Image, DEPTH, SENSOR_QOS, name='probe')
    spin_until(probe, lambda: len(probe.messages) >= 15, timeout=30)
    assert recorder.stop() == 0, recorder.output
    assert 'wrote' in recorder.output

    with BagReader(bag) as reader:
        assert not reader.recovered
        offered = reader.topics[DEPTH].offered_qos
        assert [(q.reliability, q.durability) for q in offered] == [('best_effort', 'volatile')]
        ours = [(m.timestamp_ns, image_to_numpy(m.data).copy()) for m in reader.messages([DEPTH])]
    assert len(ours) >= 5
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        theirs = [(t, reader.deserialize(d, c.msgtype)) for c, t, d in reader.messages()
                  if c.topic == DEPTH]
    assert [t for t, _ in ours] == [t for t, _ in theirs]
    for (_, mine), (_, msg) in zip(ours, theirs):
        np.testing.assert_array_equal(mine, dome_depth())
        np.testing.assert_array_equal(image_to_numpy(msg), mine)

    pattern.stop()  # only the player publishes from here on
    # Reliable both ways, with room for every frame, so that every frame must arrive: a
    # best-effort one is dropped whenever this process falls behind. -d: frames sent before
    # discovery completes are lost even so. The recorded QoS has its own test.
    replayed = Collector(rclpy_context, Image, DEPTH, QosSpec('reliable', 'volatile', 100),
                         name='replayed')
    player = NodeProcess('bag_play', module_command(
        'bubble_msgs_py.bag_play_node', bag, '--rate', '2.0', '-d', '5.0', '--reliable'))
    spin_until(replayed, lambda: len(replayed.messages) >= len(ours), timeout=60)
    assert player.wait(30) == 0, player.output
    assert f'published {len(ours) + reader_count(bag, INFO)} messages' in player.output
    assert len(replayed.messages) == len(ours), player.output
    for msg in replayed.messages:
        np.testing.assert_array_equal(image_to_numpy(msg), dome_depth())


@pytest.mark.ros
@pytest.mark.parametrize('extra, reliability', [((), ReliabilityPolicy.BEST_EFFORT),
                                                (('--reliable',), ReliabilityPolicy.RELIABLE)])
def test_bag_play_offers_the_recorded_qos_unless_told_reliable(
        rclpy_context, extra, reliability):
    bag = BAGS / 'pivoting_marker_20'
    with BagReader(bag) as reader:
        assert reader.topics[DEPTH].offered_qos == [SENSOR_QOS]
    player = NodeProcess('bag_play', module_command(
        'bubble_msgs_py.bag_play_node', bag, '--topics', DEPTH, '--loop', *extra))
    probe = Node('qos_probe', context=rclpy_context)
    try:
        def offers():
            return [info.qos_profile.reliability
                    for info in probe.get_publishers_info_by_topic(DEPTH)
                    if info.node_name == 'bag_player']
        assert spin_until(probe, offers, timeout=30), player.output
        assert offers() == [reliability]
    finally:
        probe.destroy_node()
        assert player.stop() == 0, player.output


def reader_count(bag, topic):
    with BagReader(bag) as reader:
        return reader.topics[topic].count


@pytest.mark.ros
def test_record_all_skips_ros_bookkeeping_and_survives_sigkill(pattern, tmp_path):
    bag = tmp_path / 'all'
    recorder = record(bag, '--all')
    assert recorder.wait_for_line(f'subscribed to {DEPTH}', 30), recorder.output
    # 100 or more messages on the pattern's four topics, however slowly they come
    assert recorder.wait_for_line(r'\d{3,} messages on \d+ topics so far', 60), recorder.output
    recorder.stop(signum=signal.SIGKILL)
    with BagReader(bag) as reader:
        assert reader.recovered
        assert '/rosout' not in reader.topics and '/parameter_events' not in reader.topics
        frames = list(reader.messages([DEPTH]))
    assert len(frames) >= 10  # about 25, less at most the last 0.2 s chunk
    for message in frames:
        np.testing.assert_array_equal(image_to_numpy(message.data), dome_depth())


def test_bag_play_reports_a_corrupt_bag_in_one_line(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not a bag at all')
    player = NodeProcess('bag_play', module_command('bubble_msgs_py.bag_play_node', junk))
    assert player.wait(60) == 1
    errors = [line for line in player.lines if line.startswith('error:')]
    assert len(errors) == 1 and str(junk) in errors[0], player.output


def test_bag_record_needs_topics():
    recorder = NodeProcess('bag_record', module_command('bubble_msgs_py.bag_record_node'))
    assert recorder.wait(60) == 2
    assert 'name topics to record' in recorder.output


def test_a_node_process_waits_passively_unless_its_caller_says_otherwise(monkeypatch):
    show = [sys.executable, '-c', "import os; print('policy', os.environ.get('OMP_WAIT_POLICY'))"]
    monkeypatch.delenv('OMP_WAIT_POLICY', raising=False)
    assert node_environment() == NODE_ENVIRONMENT == {'OMP_WAIT_POLICY': 'PASSIVE'}
    process = NodeProcess('policy', show)
    assert process.wait(30) == 0 and 'policy PASSIVE' in process.output
    monkeypatch.setenv('OMP_WAIT_POLICY', 'ACTIVE')  # a shell's own choice stands
    assert node_environment() == {}
    process = NodeProcess('policy', show)
    assert process.wait(30) == 0 and 'policy ACTIVE' in process.output
