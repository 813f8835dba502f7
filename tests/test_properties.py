"""Property tests (hypothesis): conversions, the synchroniser and the bag reader.

Conversions round-trip, the synchroniser keeps its promises, and no bytes, however
arbitrary, crash the bag reader.
"""

import math

from bubble_msgs_py.bag import BagError, BagReader, BagWriter
from bubble_msgs_py.contract import ContractError, SENSOR_QOS
from bubble_msgs_py.image import (depth_image_to_metres, image_to_numpy,
                                  metres_to_depth_image, numpy_to_image)
from bubble_msgs_py.point_cloud import point_cloud_to_xyz, xyz_to_point_cloud
from bubble_msgs_py.pose import (matrix_to_pose_stamped, pose_stamped_to_matrix,
                                 vector_to_wrench_stamped, wrench_stamped_to_vector)
from bubble_msgs_py.se3 import (axis_angle_to_matrix, is_rotation, matrix_to_pose6,
                                matrix_to_quaternion, pose6_to_matrix, quaternion_to_matrix)
from bubble_msgs_py.sync import ApproximateTimeSynchronizer
from hypothesis import example, given, HealthCheck, settings, strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

T0 = 1_700_000_000_000_000_000
FUNCTION_TMP = [HealthCheck.function_scoped_fixture]

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
unit_quaternions = st.tuples(*[st.floats(-1, 1)] * 4).filter(
    lambda q: np.linalg.norm(q) > 1e-3).map(lambda q: np.asarray(q) / np.linalg.norm(q))
rotation_vectors = st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.asarray)


@given(unit_quaternions)
def test_quaternion_to_matrix_and_back_is_the_same_rotation(q):
    matrix = quaternion_to_matrix(q)
    assert is_rotation(matrix)
    back = matrix_to_quaternion(matrix)
    assert abs(abs(float(np.dot(back, q))) - 1.0) < 1e-6  # q and -q: one rotation


@given(rotation_vectors, st.tuples(finite, finite, finite))
def test_pose6_and_pose_stamped_round_trip(axis_angle, translation):
    transform = np.eye(4)
    transform[:3, :3] = axis_angle_to_matrix(axis_angle)
    transform[:3, 3] = translation
    np.testing.assert_allclose(pose6_to_matrix(matrix_to_pose6(transform)), transform,
                               atol=1e-6)
    msg = matrix_to_pose_stamped(transform, stamp_ns=T0, frame_id='grasp_frame')
    np.testing.assert_allclose(pose_stamped_to_matrix(msg, expect_frame='grasp_frame'),
                               transform, atol=1e-6)


@given(st.lists(finite, min_size=6, max_size=6))
def test_wrench_round_trip(values):
    vector = wrench_stamped_to_vector(vector_to_wrench_stamped(values, T0, 'g'))
    np.testing.assert_array_equal(vector, values)


@given(st.lists(st.floats(allow_infinity=True), min_size=6, max_size=6))
def test_a_wrench_is_read_or_refused_never_passed_on_nonfinite(values):
    try:
        vector = wrench_stamped_to_vector(vector_to_wrench_stamped(values, T0, 'g'))
    except ContractError:
        assert not all(math.isfinite(v) for v in values)
    else:
        assert np.all(np.isfinite(vector))


@given(arrays(np.float32, st.tuples(st.integers(1, 12), st.integers(1, 12)),
              elements=st.floats(0.0, 60.0, width=32)))
def test_depth_images_round_trip_in_both_encodings(depth):
    as_float = depth_image_to_metres(metres_to_depth_image(depth, '32FC1'))
    np.testing.assert_array_equal(as_float, depth)
    millimetres = depth_image_to_metres(metres_to_depth_image(depth, '16UC1'))
    valid = depth >= 0.0005  # 16UC1 has 1 mm steps; 0 means no reading
    np.testing.assert_allclose(millimetres[valid], depth[valid], atol=0.0005 + 1e-6)


@given(arrays(np.uint8, st.tuples(st.integers(1, 8), st.integers(1, 8), st.just(3))),
       st.sampled_from(['rgb8', 'bgr8']))
def test_colour_images_round_trip(pixels, encoding):
    np.testing.assert_array_equal(image_to_numpy(numpy_to_image(pixels, encoding)), pixels)


@given(arrays(np.float32, st.tuples(st.integers(0, 50), st.just(3)),
              elements=st.floats(-10, 10, width=32)))
def test_point_clouds_round_trip(xyz):
    np.testing.assert_array_equal(point_cloud_to_xyz(xyz_to_point_cloud(xyz)), xyz)


events = st.lists(st.tuples(st.integers(0, 2), st.integers(0, 10**9)), max_size=80)


@given(events, st.integers(1, 5), st.integers(0, 10**8))
@example(added=[(0, 0), (0, 0), (1, 0), (1, 0), (2, 0), (2, 1)], queue=2, slop=1)  # repeats
def test_the_synchroniser_emits_sets_within_the_slop_in_time_order(added, queue, slop):
    sync = ApproximateTimeSynchronizer(3, queue_size=queue, slop_ns=slop)
    last = [-1] * 3
    for index, stamp in added:
        group = sync.add(index, stamp, (index, stamp))
        assert all(len(s) <= queue for s in sync._stamps)
        if group is None:
            continue
        assert [item[0] for item in group] == [0, 1, 2]
        stamps = [item[1] for item in group]
        assert max(stamps) - min(stamps) <= slop
        assert all(s > previous for s, previous in zip(stamps, last))  # never goes back
        last = stamps
    stats = sync.stats
    assert stats.emitted * 3 + stats.dropped_out_of_order <= len(added)


@settings(max_examples=200, deadline=None, suppress_health_check=FUNCTION_TMP)
@given(st.binary(max_size=2000), st.booleans())
def test_arbitrary_bytes_never_crash_the_bag_reader(tmp_path, content, with_magic):
    path = tmp_path / 'random.mcap'
    path.write_bytes((b'\x89MCAP0\r\n' if with_magic else b'') + content)
    try:
        with BagReader(path) as reader:
            list(reader.messages())
    except BagError as err:
        assert str(path) in str(err) and '\n' not in str(err)


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    """Return the .mcap file of a bag of 12 String messages, one chunk each."""
    bag = tmp_path_factory.mktemp('bag') / 'bag'
    with BagWriter(bag, flush_period_s=0.0) as writer:
        writer.add_topic('/text', 'std_msgs/msg/String', [SENSOR_QOS])
        for i in range(12):
            writer.write('/text', T0 + i, serialize_message(String(data=f'message {i}')))
    return bag / 'bag.mcap'


@settings(max_examples=60, deadline=None, suppress_health_check=FUNCTION_TMP)
@given(st.data())
def test_a_cut_bag_gives_a_prefix_of_its_messages_and_a_damaged_one_no_crash(
        tmp_path, small_bag, data):
    content = bytearray(small_bag.read_bytes())
    cut = data.draw(st.integers(0, len(content)), label='cut')
    content = content[:cut]
    flipped = bool(content) and data.draw(st.booleans(), label='flip a byte')
    if flipped:
        content[data.draw(st.integers(0, len(content) - 1))] ^= 0xFF
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(bytes(content))
    try:
        with BagReader(path) as reader:
            texts = [m.data.data for m in reader.messages()]
    except BagError as err:
        assert str(path) in str(err) and '\n' not in str(err)
        return
    if not flipped:  # a cut keeps every complete chunk before it
        assert texts == [f'message {i}' for i in range(len(texts))]
    # a flipped byte: read or refused, never a crash. (What is read may be altered: rosbags
    # writes chunks without a CRC, so damage inside compressed data can go unnoticed.)


ROS_TEXT = st.text(st.characters(codec='utf-8', exclude_characters='\x00'), max_size=40)


@given(st.lists(ROS_TEXT, max_size=20))  # ROS strings end at a NUL, so none inside
def test_bag_round_trip_of_arbitrary_text(tmp_path_factory, texts):
    bag = tmp_path_factory.mktemp('text') / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/text', 'std_msgs/msg/String', [SENSOR_QOS])
        for i, text in enumerate(texts):
            writer.write('/text', T0 + i, serialize_message(String(data=text)))
    with BagReader(bag) as reader:
        assert [m.data.data for m in reader.messages()] == texts
