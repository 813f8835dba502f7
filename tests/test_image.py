"""sensor_msgs/Image <-> numpy: round trips, zero-copy reads, and invalid input."""

import array

from bubble_msgs_py.contract import ContractError, DEPTH_SIZE
from bubble_msgs_py.image import (depth_image_to_metres, image_to_numpy, metres_to_depth_image,
                                  numpy_to_image)
from bubble_msgs_py.stamp import time_to_ns
import numpy as np
import pytest
from sensor_msgs.msg import Image

RNG = np.random.default_rng(0)


@pytest.mark.parametrize('encoding, shape, dtype', [
    ('32FC1', (171, 224), np.float32),
    ('32FC2', (20, 25, 2), np.float32),
    ('16UC1', (171, 224), np.uint16),
    ('mono16', (171, 224), np.uint16),
    ('rgb8', (48, 64, 3), np.uint8),
])
def test_round_trip(encoding, shape, dtype):
    if np.issubdtype(dtype, np.floating):
        pixels = RNG.normal(size=shape).astype(dtype)
    else:
        pixels = RNG.integers(0, np.iinfo(dtype).max, size=shape, dtype=dtype)
    msg = numpy_to_image(pixels, encoding, stamp_ns=1_500_000_001, frame_id='cam')
    assert (msg.width, msg.height, msg.encoding) == (shape[1], shape[0], encoding)
    assert msg.header.frame_id == 'cam' and time_to_ns(msg.header.stamp) == 1_500_000_001
    back = image_to_numpy(msg)
    assert back.dtype == dtype and back.shape == shape
    np.testing.assert_array_equal(back, pixels)


def test_read_is_zero_copy():
    msg = numpy_to_image(np.ones((171, 224), np.float32), '32FC1')
    view = image_to_numpy(msg)
    assert np.shares_memory(view, np.frombuffer(msg.data, np.uint8))


def test_write_keeps_a_byte_array_in_the_message():
    msg = numpy_to_image(np.zeros((4, 5), np.float32), '32FC1')
    assert isinstance(msg.data, array.array) and msg.data.typecode == 'B'
    assert len(msg.data) == msg.step * msg.height == 4 * 5 * 4


def test_step_with_row_padding_is_honoured():
    pixels = np.arange(12, dtype=np.float32).reshape(3, 4)
    padded = np.zeros((3, 6), np.float32)
    padded[:, :4] = pixels
    msg = Image(height=3, width=4, encoding='32FC1', step=24,
                data=array.array('B', padded.tobytes()))
    np.testing.assert_array_equal(image_to_numpy(msg), pixels)


def test_big_endian_is_converted_to_native():
    pixels = np.linspace(0.1, 0.2, 12, dtype=np.float32).reshape(3, 4)
    msg = Image(height=3, width=4, encoding='32FC1', step=16, is_bigendian=1,
                data=array.array('B', pixels.astype('>f4').tobytes()))
    back = image_to_numpy(msg)
    assert back.dtype.isnative
    np.testing.assert_array_equal(back, pixels)


def test_16uc1_millimetres_read_as_metres_and_zero_stays_invalid():
    mm = np.array([[0, 1000], [65, 250]], np.uint16)
    metres = depth_image_to_metres(numpy_to_image(mm, '16UC1'))
    assert metres.dtype == np.float32
    np.testing.assert_allclose(metres, [[0.0, 1.0], [0.065, 0.25]])


def test_metres_to_16uc1_rounds_and_marks_nan_invalid():
    msg = metres_to_depth_image(np.array([[0.0704, np.nan], [-1.0, 0.1]]), '16UC1')
    np.testing.assert_array_equal(image_to_numpy(msg), [[70, 0], [0, 100]])


def test_depth_32fc1_keeps_nan_as_invalid():
    depth = np.full((171, 224), 0.08, np.float32)
    depth[0, 0] = np.nan
    back = depth_image_to_metres(metres_to_depth_image(depth), expect_size=DEPTH_SIZE)
    assert np.isnan(back[0, 0]) and back[1, 1] == np.float32(0.08)


def _image(**fields):
    base = {'height': 2, 'width': 2, 'encoding': '32FC1', 'step': 8,
            'data': array.array('B', bytes(16))}
    base.update(fields)
    return Image(**base)


@pytest.mark.parametrize('fields, words', [
    ({'encoding': 'yuv422'}, 'unsupported image encoding'),
    ({'height': 0, 'step': 8, 'data': array.array('B')}, 'empty image'),
    ({'step': 4}, 'step 4 is below'),
    ({'data': array.array('B', bytes(15))}, 'holds 15 bytes'),
    ({'data': array.array('B', bytes(32))}, 'holds 32 bytes'),
])
def test_malformed_images_are_rejected(fields, words):
    with pytest.raises(ContractError, match=words):
        image_to_numpy(_image(**fields))


def test_expectations_are_enforced():
    msg = _image()
    with pytest.raises(ContractError, match='expected 224x171'):
        image_to_numpy(msg, expect_size=DEPTH_SIZE)
    with pytest.raises(ContractError, match='expected one of'):
        depth_image_to_metres(numpy_to_image(np.zeros((2, 2), np.uint8), 'mono8'))


@pytest.mark.parametrize('pixels, encoding, words', [
    (np.zeros((2, 2), np.float64), '32FC1', 'needs dtype float32'),
    (np.zeros((2, 2), np.float32), '32FC2', 'needs 2 channel'),
    (np.zeros((0, 2), np.float32), '32FC1', 'empty image'),
    (np.zeros((2, 2), np.float32), 'bayer', 'unsupported'),
])
def test_writing_rejects_arrays_that_do_not_match(pixels, encoding, words):
    with pytest.raises(ContractError, match=words):
        numpy_to_image(pixels, encoding)
