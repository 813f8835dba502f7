"""Benchmark: sensor_msgs/Image <-> numpy for one 224x171 32FC1 depth frame.

Prints microseconds per conversion for our conversions and, measured in the same run, for
the straightforward alternatives they replace, with the ratio between them. Aim: a read
under 50 us. `--smoke`: a hundredth of the calls, 2 repeats (a check that it runs; its
numbers are not the benchmark's).

    make bench        # or: .venv/bin/python benchmarks/conversions.py [--smoke]
"""

import argparse
import statistics
import timeit

from bubble_msgs_py.contract import DEPTH_SIZE
from bubble_msgs_py.image import image_to_numpy, numpy_to_image
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image

REPEATS = 7


def per_call_us(function, number, repeats=REPEATS):
    """Return the median over `repeats` of the time per call of `function`, microseconds."""
    times = timeit.repeat(function, number=number, repeat=repeats)
    return statistics.median(times) / number * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--smoke', action='store_true', help='few calls and repeats')
    smoke = parser.parse_args().smoke
    repeats = 2 if smoke else REPEATS
    scale = 100 if smoke else 1

    def per_call(function, number):
        return per_call_us(function, max(1, number // scale), repeats)
    width, height = DEPTH_SIZE
    depth = np.random.default_rng(0).uniform(0.05, 0.1, (height, width)).astype(np.float32)
    # A message as a subscriber receives it: deserialized by rclpy.
    received = deserialize_message(serialize_message(numpy_to_image(depth, '32FC1')), Image)

    rows = [
        ('read  (ours, zero-copy view)', per_call(lambda: image_to_numpy(received), 20000),
         None),
        ('read  baseline: copy via bytes()', per_call(
            lambda: np.frombuffer(bytes(received.data), np.float32).reshape(height, width),
            2000), 'read  (ours, zero-copy view)'),
        ('read  baseline: via a Python list', per_call(
            lambda: np.array(list(received.data), np.uint8).view(np.float32).reshape(
                height, width), 20), 'read  (ours, zero-copy view)'),
        ('write (ours, one memcpy)', per_call(lambda: numpy_to_image(depth, '32FC1'), 2000),
         None),
        ('write baseline: Image(data=tobytes())', per_call(
            lambda: Image(height=height, width=width, encoding='32FC1', step=width * 4,
                          data=depth.tobytes()), 5), 'write (ours, one memcpy)'),
    ]
    ours = {name: us for name, us, base in rows if base is None}
    print(f'Image <-> numpy, {width}x{height} 32FC1 ({depth.nbytes} bytes), median of '
          f'{repeats} repeats' + (' (smoke)' if smoke else ''))
    print(f'{"conversion":40s} {"us/call":>10s} {"x ours":>8s}')
    for name, us, base in rows:
        ratio = '' if base is None else f'{us / ours[base]:8.1f}'
        print(f'{name:40s} {us:10.2f} {ratio:>8s}')
    read_us = ours['read  (ours, zero-copy view)']
    print(f'read aim < 50 us: {"met" if read_us < 50 else "NOT met"} ({read_us:.2f} us)')


if __name__ == '__main__':
    main()
