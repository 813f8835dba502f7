"""sensor_msgs/Image <-> numpy arrays, validated, zero-copy on read.

Arrays are (height, width) for one channel and (height, width, channels) otherwise, in the
encoding's own dtype. Reading returns a view on the message buffer, honouring `step` (row
padding); big-endian data is byte-swapped into a native copy, since torch and most of
numpy's fast paths need native byte order. Writing copies the array into the message with
one memcpy, never element by element.
"""

import array

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.stamp import make_header
import numpy as np
from sensor_msgs.msg import Image

# encoding -> (numpy dtype, channels)
ENCODINGS = {
    '32FC1': (np.float32, 1),
    '32FC2': (np.float32, 2),
    '32FC3': (np.float32, 3),
    '64FC1': (np.float64, 1),
    '16UC1': (np.uint16, 1),
    'mono16': (np.uint16, 1),
    '8UC1': (np.uint8, 1),
    'mono8': (np.uint8, 1),
    'rgb8': (np.uint8, 3),
    'bgr8': (np.uint8, 3),
}
MM_PER_M = 1000.0


def _layout(encoding):
    try:
        return ENCODINGS[encoding]
    except KeyError:
        raise ContractError(
            f'unsupported image encoding {encoding!r}; supported: {sorted(ENCODINGS)}'
        ) from None


def image_to_numpy(msg, expect_encoding=None, expect_size=None):
    """Return the pixels of a sensor_msgs/Image as a numpy array (a view, no copy).

    Args:
        msg: sensor_msgs/Image (or any object with its fields, e.g. a rosbags message).
        expect_encoding: an encoding, or a tuple of accepted encodings, to enforce.
        expect_size: (width, height) to enforce.

    Returns:
        array (H, W) or (H, W, C) in the encoding's dtype, sharing memory with `msg.data`.

    Raises:
        ContractError: unknown or unexpected encoding, wrong size, empty image, or a
            `step`/data length that does not match the declared geometry.
    """
    encoding = msg.encoding
    if expect_encoding is not None:
        accepted = (expect_encoding,) if isinstance(expect_encoding, str) else expect_encoding
        if encoding not in accepted:
            raise ContractError(f'image encoding {encoding!r}, expected one of {accepted}')
    dtype, channels = _layout(encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height == 0 or width == 0:
        raise ContractError(f'empty image ({width}x{height})')
    if expect_size is not None and (width, height) != tuple(expect_size):
        raise ContractError(
            f'image is {width}x{height}, expected {expect_size[0]}x{expect_size[1]}')
    itemsize = np.dtype(dtype).itemsize
    row_bytes = width * channels * itemsize
    if step < row_bytes:
        raise ContractError(f'image step {step} is below width x pixel size = {row_bytes}')
    data = msg.data
    size = len(data) * getattr(data, 'itemsize', 1)
    if size != step * height:
        raise ContractError(
            f'image data holds {size} bytes, expected step x height = {step * height}')
    big = bool(msg.is_bigendian) and itemsize > 1
    pixel_dtype = np.dtype(dtype).newbyteorder('>' if big else '<')
    shape = (height, width) if channels == 1 else (height, width, channels)
    strides = (step, itemsize) if channels == 1 else (step, channels * itemsize, itemsize)
    pixels = np.ndarray(shape, dtype=pixel_dtype, buffer=data, strides=strides)
    if big:
        return pixels.astype(np.dtype(dtype).newbyteorder('='))
    return pixels


def numpy_to_image(pixels, encoding, stamp_ns=0, frame_id=''):
    """Return a sensor_msgs/Image holding `pixels`, copied with one memcpy.

    Args:
        pixels: array (H, W) or (H, W, C) whose dtype and channels match `encoding`.
        encoding: one of `ENCODINGS`.
        stamp_ns: header stamp, integer nanoseconds.
        frame_id: header frame id.

    Raises:
        ContractError: the array does not match the encoding.
    """
    dtype, channels = _layout(encoding)
    pixels = np.asarray(pixels)
    if pixels.dtype != dtype:
        raise ContractError(
            f'{encoding} needs dtype {np.dtype(dtype).name}, got {pixels.dtype.name}')
    got_channels = 1 if pixels.ndim == 2 else (pixels.shape[2] if pixels.ndim == 3 else -1)
    if got_channels != channels:
        raise ContractError(f'{encoding} needs {channels} channel(s), got shape {pixels.shape}')
    if pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise ContractError(f'empty image, shape {pixels.shape}')
    pixels = np.ascontiguousarray(pixels, dtype=np.dtype(dtype).newbyteorder('<'))
    buffer = array.array('B')
    buffer.frombytes(memoryview(pixels).cast('B'))
    height, width = pixels.shape[:2]
    return Image(
        header=make_header(stamp_ns, frame_id), height=height, width=width,
        encoding=encoding, is_bigendian=0, step=width * pixels.itemsize * channels,
        data=buffer)


def depth_image_to_metres(msg, expect_size=None):
    """Return a depth image in metres as float32 (H, W); 0 or NaN marks invalid pixels.

    `32FC1` (metres) is returned as a zero-copy view; `16UC1` (millimetres, the
    REP 118 convention) is converted into a new float32 array.

    Raises:
        ContractError: any other encoding, or a malformed image.
    """
    pixels = image_to_numpy(msg, expect_encoding=('32FC1', '16UC1'), expect_size=expect_size)
    if msg.encoding == '16UC1':
        return pixels.astype(np.float32) / np.float32(MM_PER_M)
    return pixels


def metres_to_depth_image(depth_m, encoding='32FC1', stamp_ns=0, frame_id=''):
    """Return a depth image message from float metres (H, W).

    With `16UC1`, metres are rounded to whole millimetres; NaN and negative depths become
    0 (invalid), depths beyond 65.535 m are clipped.
    """
    depth_m = np.asarray(depth_m)
    if encoding == '32FC1':
        return numpy_to_image(depth_m.astype(np.float32, copy=False), encoding, stamp_ns,
                              frame_id)
    if encoding == '16UC1':
        mm = np.nan_to_num(depth_m * MM_PER_M, nan=0.0, posinf=0.0, neginf=0.0)
        mm = np.clip(np.rint(mm), 0, np.iinfo(np.uint16).max).astype(np.uint16)
        return numpy_to_image(mm, encoding, stamp_ns, frame_id)
    raise ContractError(f'depth images are 32FC1 or 16UC1, not {encoding!r}')
