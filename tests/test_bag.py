"""rosbag2 MCAP bags: writer/reader round trips, other readers, killed and corrupt bags."""

import signal
import sys
import textwrap

from bubble_msgs_py.bag import BagError, BagReader, BagWriter
from bubble_msgs_py.contract import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from bubble_msgs_py.image import image_to_numpy, numpy_to_image
from bubble_msgs_py.pose import vector_to_wrench_stamped, wrench_stamped_to_vector
from bubble_msgs_py.process_group import NodeProcess
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from ruamel.yaml import YAML

T0 = 1_700_000_000_000_000_000
STEP = 100_000_000


def depth_frame(i):
    return np.full((171, 224), 0.05 + 0.001 * i, np.float32)


def write_sample_bag(path, frames=30):
    with BagWriter(path) as writer:
        writer.add_topic('/bubbles/left/depth/image_raw', 'sensor_msgs/msg/Image', [SENSOR_QOS])
        writer.add_topic('/arm/wrench', 'geometry_msgs/msg/WrenchStamped', [COMMAND_QOS])
        writer.add_topic('/tool/model', 'sensor_msgs/msg/PointCloud2', [LATCHED_QOS])
        writer.set_custom_data('episode', '3')
        for i in range(frames):
            stamp = T0 + i * STEP
            writer.write('/bubbles/left/depth/image_raw', stamp, serialize_message(
                numpy_to_image(depth_frame(i), '32FC1', stamp, 'cam')))
            writer.write('/arm/wrench', stamp + 1, serialize_message(
                vector_to_wrench_stamped([i, 0, 0, 0, 0, 0], stamp, 'grasp_frame')))
    return path


def test_round_trip_with_topics_qos_and_time_window(tmp_path):
    bag = write_sample_bag(tmp_path / 'bag')
    with BagReader(bag) as reader:
        assert not reader.recovered and reader.message_count == 60
        info = reader.topics['/bubbles/left/depth/image_raw']
        assert info.msg_type == 'sensor_msgs/msg/Image' and info.count == 30
        assert info.offered_qos == [SENSOR_QOS]
        assert reader.topics['/tool/model'].offered_qos == [LATCHED_QOS]
        window = list(reader.messages(['/bubbles/left/depth/image_raw'],
                                      start_ns=T0 + 10 * STEP, stop_ns=T0 + 20 * STEP))
        assert [m.timestamp_ns for m in window] == [T0 + i * STEP for i in range(10, 20)]
        for i, message in zip(range(10, 20), window):
            np.testing.assert_array_equal(image_to_numpy(message.data), depth_frame(i))
        wrenches = [wrench_stamped_to_vector(m.data)[0] for m in reader.messages(['/arm/wrench'])]
        assert wrenches == list(range(30))
        with pytest.raises(BagError, match='no topic'):
            list(reader.messages(['/nope']))
    metadata = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())
    info = metadata['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['custom_data'] == {'episode': '3'}


def test_compressed_chunks_shrink_a_constant_stream(tmp_path):
    bag = write_sample_bag(tmp_path / 'bag')
    raw_bytes = 30 * 171 * 224 * 4
    assert (bag / 'bag.mcap').stat().st_size < raw_bytes / 10


def test_other_readers_read_the_same_messages(tmp_path):
    bag = write_sample_bag(tmp_path / 'bag')
    with BagReader(bag) as reader:
        ours = [(m.topic, m.timestamp_ns, m.data) for m in reader.messages(raw=True)]
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag], default_typestore=store) as reader:
        theirs = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        frames = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages()
                  if c.topic == '/bubbles/left/depth/image_raw']
    assert sorted(ours) == sorted(theirs)
    np.testing.assert_array_equal(image_to_numpy(frames[5]), depth_frame(5))
    with open(bag / 'bag.mcap', 'rb') as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages())
    assert len(decoded) == 60
    images = [msg for _, channel, _, msg in decoded
              if channel.topic == '/bubbles/left/depth/image_raw']
    np.testing.assert_array_equal(
        np.frombuffer(bytes(images[7].data), np.float32).reshape(171, 224), depth_frame(7))


KILLED_WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from rclpy.serialization import serialize_message
    from bubble_msgs_py.bag import BagWriter
    from bubble_msgs_py.contract import SENSOR_QOS
    from bubble_msgs_py.image import numpy_to_image
    writer = BagWriter(sys.argv[1], flush_period_s=3600)
    writer.add_topic('/d', 'sensor_msgs/msg/Image', [SENSOR_QOS])
    for i in range(40):
        if i == 30:
            writer.flush()
            print('flushed 30', flush=True)
        frame = np.full((171, 224), i, np.float32)
        frame[0, :] = np.arange(224)
        writer.write('/d', 1000 + i, serialize_message(numpy_to_image(frame, '32FC1', i)))
    time.sleep(60)
""")


def test_a_killed_writer_loses_only_the_unflushed_chunk(tmp_path):
    bag = tmp_path / 'killed'
    writer = NodeProcess('writer', [sys.executable, '-c', KILLED_WRITER, str(bag)])
    assert writer.wait_for_line('flushed 30', timeout=60), writer.output
    writer.stop(signum=signal.SIGKILL)
    assert not (bag / 'metadata.yaml').exists()
    with BagReader(bag) as reader:
        assert reader.recovered and reader.warnings
        assert reader.message_count == 30
        values = [image_to_numpy(m.data)[5, 5] for m in reader.messages()]
    assert values == list(range(30))


def test_a_truncated_bag_keeps_its_complete_chunks(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag, flush_period_s=0.0) as writer:  # one chunk per message
        writer.add_topic('/d', 'sensor_msgs/msg/Image', [SENSOR_QOS])
        for i in range(20):
            writer.write('/d', T0 + i, serialize_message(
                numpy_to_image(np.random.default_rng(i).random((171, 224), np.float32),
                               '32FC1')))
    mcap = bag / 'bag.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    with BagReader(bag) as reader:
        assert reader.recovered
        assert 5 <= reader.message_count < 20
        assert 'data ends early' in reader.warnings[0]
        stamps = [m.timestamp_ns for m in reader.messages()]
    assert stamps == [T0 + i for i in range(len(stamps))]


@pytest.mark.parametrize('content', [b'', b'\x89MCAP0\r\n' + bytes(100), bytes(range(256))])
def test_garbage_gives_one_line_naming_the_file(tmp_path, content):
    path = tmp_path / 'junk.mcap'
    path.write_bytes(content)
    with pytest.raises(BagError) as caught:
        BagReader(path)
    assert str(path) in str(caught.value) and '\n' not in str(caught.value)


def test_missing_bag_and_existing_output(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        BagReader(tmp_path / 'absent')
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path / 'taken')


def test_unknown_types_cannot_be_recorded(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        with pytest.raises(BagError, match='not in the ROS 2 Jazzy type store'):
            writer.add_topic('/x', 'my_pkg/msg/Thing')
