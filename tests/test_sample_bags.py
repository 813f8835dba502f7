"""The sample bags: what they hold, and that one command regenerates them."""

import dataclasses
from pathlib import Path

from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.bag.typestore import jazzy_typestore
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_sim.sample_bags import EPISODES, main as make_sample_bags
import numpy as np
from rosbags.rosbag2 import Reader
import yaml

BAGS = Path(__file__).resolve().parents[1] / 'bags'
NAMES = ('pivoting_marker_20', 'drawing_marker_15')


def test_sample_bags_hold_ten_or_more_actions_of_each_task():
    tasks = set()
    for name in NAMES:
        with BagReader(BAGS / name) as reader:
            assert not reader.recovered
            assert reader.topics['/gripper/width_cmd'].count >= 10
            assert reader.topics['/arm/cartesian_delta_cmd'].count >= 10
            assert reader.topics['/bubbles/left/depth/image_raw'].count >= 20
            assert reader.topics['/tool/model'].count == 1
            angles = [tool_angle(pose_stamped_to_matrix(m.data))
                      for m in reader.messages(['/sim/tool_pose'])]
        tasks.add(name.split('_')[0])
        if name.startswith('pivoting'):
            assert np.degrees(abs(angles[-1] - angles[0])) > 5  # the tool pivoted
    assert tasks == {'pivoting', 'drawing'}
    assert sum(f.stat().st_size for f in BAGS.rglob('*') if f.is_file()) < 25e6


# The element type of a message's `data` bytes: images by their encoding, point clouds of
# FLOAT32 fields (PointField datatype 7) as float32.
PIXELS = {'32FC1': np.float32, '16UC1': np.uint16, 'mono16': np.uint16, 'rgb8': np.uint8}
FLOAT32 = 7
# Bags written on two CPUs can differ in the last bits of torch's and OpenCV's kernels: floats
# agree to this relative and absolute tolerance (SI units), pixel counts to one count, and
# everything else (stamps, sizes, names) exactly.
TOLERANCE = 1e-3


def data_type(message):
    """Return the element type of a message's `data` bytes, or None (bytes as they are)."""
    if hasattr(message, 'encoding'):
        return PIXELS.get(message.encoding)
    if hasattr(message, 'point_step') and all(f.datatype == FLOAT32 for f in message.fields):
        return np.float32
    return None


def flatten(message):
    """Return (floats (N,), counts (M,), [every other field]) of a deserialized message."""
    floats, counts, others = [np.zeros(0)], [np.zeros(0)], []

    def walk(value, dtype=None):
        if dataclasses.is_dataclass(value):
            own = data_type(value)
            for field in dataclasses.fields(value):
                walk(getattr(value, field.name), own)
        elif isinstance(value, np.ndarray):
            if value.dtype == np.uint8 and dtype is not None:
                value = value.view(dtype)
            (floats if value.dtype.kind == 'f' else counts).append(
                value.astype(np.float64).ravel())
        elif isinstance(value, (list, tuple)):
            for item in value:
                walk(item)
        elif isinstance(value, float):
            floats.append(np.array([value]))
        else:
            others.append(value)

    walk(message)
    return np.concatenate(floats), np.concatenate(counts), others


def bag_messages(folder):
    """Return [(topic, stamp ns, floats, counts, others)] of every message, in bag order."""
    store = jazzy_typestore()
    with Reader(folder) as reader:
        return [(connection.topic, stamp, *flatten(store.deserialize_cdr(data,
                                                                         connection.msgtype)))
                for connection, stamp, data in reader.messages()]


def test_one_command_regenerates_the_bags(tmp_path):
    assert make_sample_bags([str(tmp_path)]) == 0
    assert set(NAMES) < set(EPISODES)  # the cell-shaped bag too (tests/test_cell_bags.py)
    for name in EPISODES:
        files = sorted(f.name for f in (BAGS / name).iterdir())
        assert files == sorted(f.name for f in (tmp_path / name).iterdir())
        assert (yaml.safe_load((BAGS / name / 'metadata.yaml').read_text())
                == yaml.safe_load((tmp_path / name / 'metadata.yaml').read_text()))
        shipped, regenerated = bag_messages(BAGS / name), bag_messages(tmp_path / name)
        assert len(shipped) == len(regenerated), name
        for (topic, stamp, floats, counts, others), again in zip(shipped, regenerated):
            where = (name, topic, stamp)
            assert (topic, stamp, others) == (again[0], again[1], again[4]), where
            assert floats.shape == again[2].shape and counts.shape == again[3].shape, where
            assert np.allclose(floats, again[2], rtol=TOLERANCE, atol=TOLERANCE,
                               equal_nan=True), where
            assert np.abs(counts - again[3]).max(initial=0) <= 1, where
