"""The sample bags: what they hold, and that one command regenerates them byte for byte."""

import filecmp
from pathlib import Path

from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_sim.sample_bags import EPISODES, main as make_sample_bags
import numpy as np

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


def test_one_command_regenerates_the_bags_byte_for_byte(tmp_path):
    assert make_sample_bags([str(tmp_path)]) == 0
    assert set(NAMES) < set(EPISODES)  # the cell-shaped bag too (tests/test_cell_bags.py)
    for name in EPISODES:
        comparison = filecmp.dircmp(BAGS / name, tmp_path / name)
        assert not comparison.left_only and not comparison.right_only
        for file in comparison.common_files:
            assert filecmp.cmp(BAGS / name / file, tmp_path / name / file, shallow=False), file
