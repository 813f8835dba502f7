"""Bags recorded on a cell: the drivers' topics, /tf, the sensor's wrench, sqlite3 storage.

The sample bag `bags/cell_pivoting_marker_20` is an episode of the simulated cell recorded
as a cell records it; its twin, the same episode on the contract's topics, is recorded
here. Replay and the dataset builder must make the same of both.
"""

import json
import math
from pathlib import Path

from bubble_dynamics.dataset import transitions_from_bag
from bubble_mppi.replay import main as replay
from bubble_msgs_py import contract
from bubble_msgs_py.bag import BagError, BagReader, CellBag, CellBagSettings
from bubble_msgs_py.bag.cell_bag import add_arguments, settings_from_arguments
from bubble_msgs_py.bag.typestore import jazzy_typestore, tf_message_cdr, tf_message_transforms
from bubble_msgs_py.bag_record_node import main as bag_record
from bubble_msgs_py.drivers import record_preset
from bubble_msgs_py.se3 import make_transform, rotation_x
from bubble_msgs_py.transform_tree import TransformTree
from bubble_perception.accuracy import main as perception_accuracy
from bubble_sim.sample_bags import contract_twin, EPISODES, record
import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

CELL_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'cell_pivoting_marker_20'
PICO_FLEXX = CellBagSettings(camera='pico_flexx')


@pytest.fixture(scope='module')
def twin(tmp_path_factory):
    """Record the sample cell bag's episode on the contract's topics."""
    folder = tmp_path_factory.mktemp('twin')
    record(folder, 'twin', contract_twin(EPISODES['cell_pivoting_marker_20']))
    return folder / 'twin'


def edge(angle, x, y, z):
    return make_transform(rotation_x(angle), [x, y, z])


def test_the_tree_composes_a_chain_and_its_inverse_and_knows_what_is_not_connected():
    tree = TransformTree()
    a, b, c = edge(0.3, 0.1, 0, 0.5), edge(-0.7, 0, 0.2, 0.1), edge(1.1, 0.05, 0, -0.3)
    tree.add('world', 'base_link', a, 0)
    tree.add('/base_link', 'link_1', b, 1)  # tf2's old leading slash names the same frame
    tree.add('link_1', 'tool0', c, 2)
    assert np.allclose(tree.lookup('base_link', 'tool0'), b @ c)
    assert np.allclose(tree.lookup('tool0', 'base_link'), np.linalg.inv(b @ c))
    assert np.allclose(tree.lookup('world', '/tool0'), a @ b @ c)
    tree.add('link_1', 'tool0', a, 3)  # the latest edge counts
    assert np.allclose(tree.lookup('base_link', 'tool0'), b @ a)
    tree.add('camera_mount', 'camera', a, 4)
    assert tree.lookup('base_link', 'camera') is None
    tree.add('tool0', 'world', a, 5)  # a loop of edges is no tree
    assert tree.lookup('base_link', 'tool0') is None


def test_a_tf_message_round_trips_through_cdr():
    transforms = [('base_link', 'tool0', edge(0.4, 0.1, -0.2, 0.3), 1_700_000_000_123_456_789),
                  ('tool0', 'ft_sensor', edge(-1.0, 0, 0, 0.05), 5)]
    back = tf_message_transforms(tf_message_cdr(transforms))
    for (parent, child, matrix, stamp), (p, c, m, s) in zip(transforms, back):
        assert (p, c, s) == (parent, child, stamp)
        assert np.allclose(m, matrix, atol=1e-12)
    with pytest.raises(BagError, match='not a valid tf2_msgs/msg/TFMessage'):
        tf_message_transforms(b'\x00\x01\x00\x00\x07')


def test_the_cell_bag_is_in_the_cells_shape():
    with BagReader(CELL_BAG) as reader:
        topics = set(reader.topics)
        assert {'/pico_flexx_left/image_depth', '/pico_flexx_right/camera_info', '/tf',
                '/tf_static', contract.SENSOR_WRENCH.name,
                contract.GRIPPER_JOINT_STATES.name} <= topics
        assert not topics & {contract.GRASP_POSE.name, contract.WRENCH.name,
                             contract.GRIPPER_WIDTH.name, contract.SIM_TOOL_POSE.name}
        info = next(reader.messages(['/pico_flexx_left/camera_info'])).data
        assert info.distortion_model == 'plumb_bob' and any(info.d)  # distorted depth
        wrench = next(reader.messages([contract.SENSOR_WRENCH.name])).data
        assert wrench.header.frame_id == contract.FORCE_SENSOR_FRAME
    with CellBag(CELL_BAG, PICO_FLEXX) as bag:
        assert not bag.ground_truth
        assert set(bag.derived) == {contract.GRASP_POSE.name, contract.WRENCH.name,
                                    contract.GRIPPER_WIDTH.name}
        assert contract.DEPTH_IMAGE['left'].name in bag.topics


def report(tmp_path, name, bag, *options):
    out = tmp_path / name
    assert replay([str(bag), '--out', str(out), '--samples', '20', '--no-figures',
                   *options]) == 0
    return json.loads((out / 'report.json').read_text())


def assert_same_replay(first, second):
    assert len(first['transitions']) == len(second['transitions']) == 5
    for a, b in zip(first['transitions'], second['transitions']):
        assert np.allclose(a['controller_action'], b['controller_action'], atol=1e-6)
        assert np.allclose(a['predicted_tactile'], b['predicted_tactile'], atol=1e-7)
        assert a['wrench_error_n'] == pytest.approx(b['wrench_error_n'], abs=1e-6)
        assert a['grasp_error_mm'] == pytest.approx(b['grasp_error_mm'], abs=1e-6)
    assert [e['angle_deg'] for e in first['estimates']] == pytest.approx(
        [e['angle_deg'] for e in second['estimates']], abs=1e-4)


def test_replay_makes_the_same_of_the_cell_bag_as_of_its_contract_twin(
        tmp_path, twin, capsys):
    cell = report(tmp_path, 'cell', CELL_BAG)  # its camera family found from its topics
    assert cell['camera'] == 'pico_flexx'
    out = capsys.readouterr().out
    assert 'no ground truth in this bag' in out and 'spread while still' in out
    assert '/arm/grasp_pose: derived from /tf base_link -> tool0' in out
    contract_report = report(tmp_path, 'contract', twin)
    assert_same_replay(cell, contract_report)
    assert contract_report['camera'] == 'contract'
    assert_same_replay(cell, report(tmp_path, 'named', CELL_BAG, '--camera', 'pico_flexx'))
    assert not cell['ground_truth'] and contract_report['ground_truth']
    assert not cell['pose_errors'] and contract_report['pose_errors']
    assert cell['summary']['estimate_spread_deg'] is not None


def test_the_dataset_builder_makes_the_same_transitions_of_both(twin):
    cell = transitions_from_bag(CELL_BAG, settings=PICO_FLEXX)
    contract_data = transitions_from_bag(twin)
    assert len(cell) == len(contract_data) == 5
    assert cell.tool_names == contract_data.tool_names == ['marker_20']
    for name in ('tactile', 'wrench', 'grasp_pose', 'action', 'next_tactile', 'next_wrench',
                 'next_grasp_pose'):
        assert np.allclose(getattr(cell, name), getattr(contract_data, name), atol=1e-6), name
    assert cell.tactile.abs().max() > 1e-3  # the membranes were pressed: a real comparison
    assert cell.tool_pose.isnan().all()  # no ground truth on a cell


def test_the_cell_bag_read_with_another_camera_map_fails_in_one_line(tmp_path, capsys):
    assert replay([str(CELL_BAG), '--out', str(tmp_path / 'r'), '--no-figures',
                   '--camera', 'contract']) == 1
    assert capsys.readouterr().err.strip() == (
        f'error: {CELL_BAG}: no depth pairs after the reference')


def test_a_bag_of_unknown_camera_topics_names_them_and_the_options(tmp_path, capsys):
    cameras = {f'/pico_flexx_{side}/{kind}': f'/my_{side}_camera/{kind}'
               for side in contract.SIDES for kind in ('image_depth', 'camera_info')}
    to_sqlite3(CELL_BAG, tmp_path / 'unknown', rename=cameras)
    assert replay([str(tmp_path / 'unknown'), '--out', str(tmp_path / 'r'),
                   '--no-figures']) == 1
    error = capsys.readouterr().err.strip()
    assert error.startswith(f'error: {tmp_path / "unknown"}: no depth images of both bubbles')
    assert '/my_left_camera/image_depth' in error and '--camera (contract, pico_flexx' in error
    assert '--remap RECORDED:=CONTRACT for /bubbles/left/depth/image_raw' in error
    assert len(error.splitlines()) == 1
    # with the remaps it says, the bag reads as the cell bag does
    remaps = [f'--remap=/my_{side}_camera/{kind}:={contract_topics[side].name}'
              for side in contract.SIDES
              for kind, contract_topics in (('image_depth', contract.DEPTH_IMAGE),
                                            ('camera_info', contract.CAMERA_INFO))]
    with CellBag(tmp_path / 'unknown', settings_from_arguments(parse_bag_options(remaps))) as bag:
        assert bag.camera == 'contract' and contract.DEPTH_IMAGE['right'].name in bag.topics


def parse_bag_options(argv):
    import argparse
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(argv)


def test_a_remap_renames_a_recorded_topic_and_bad_remaps_are_refused(tmp_path):
    settings = settings_from_arguments(parse_bag_options(
        ['--camera', 'pico_flexx', '--remap', '/arm/sensor_wrench:=/ft/wrench']))
    with CellBag(CELL_BAG, settings) as bag:
        assert '/ft/wrench' in bag.topics and contract.WRENCH.name not in bag.derived
    with pytest.raises(ValueError, match="--remap '/ft': expected RECORDED:=CONTRACT"):
        settings_from_arguments(parse_bag_options(['--remap', '/ft']))
    clash = CellBagSettings('pico_flexx', {'/tf_static': '/tf'})
    with pytest.raises(BagError, match='both /tf and /tf_static would be read as /tf'):
        CellBag(CELL_BAG, clash)
    missing = CellBagSettings('pico_flexx', calibration_file=str(tmp_path / 'none.yaml'))
    with pytest.raises(BagError, match='none.yaml: cannot read calibration'):
        CellBag(CELL_BAG, missing)


def to_sqlite3(source, target, rename=None):
    """Copy a bag into rosbags' sqlite3 storage, as an older `ros2 bag record` wrote it.

    `rename`: {topic: the name it is copied as}.
    """
    rename = rename or {}
    with Reader(source) as reader, Writer(target, version=8,
                                          storage_plugin=StoragePlugin.SQLITE3) as writer:
        connections = {}
        for connection in reader.connections:
            connections[connection.id] = writer.add_connection(
                rename.get(connection.topic, connection.topic), connection.msgtype,
                typestore=jazzy_typestore())
        for connection, stamp, data in reader.messages():
            writer.write(connections[connection.id], stamp, data)


def test_a_sqlite3_bag_replays_as_its_mcap_original(tmp_path, twin):
    to_sqlite3(twin, tmp_path / 'sqlite')
    assert list((tmp_path / 'sqlite').glob('*.db3'))
    with BagReader(tmp_path / 'sqlite') as reader:
        assert not reader.recovered and reader.topics[contract.GRASP_POSE.name].count > 0
    assert_same_replay(report(tmp_path, 'sqlite_report', tmp_path / 'sqlite'),
                       report(tmp_path, 'mcap_report', twin))


def test_perception_accuracy_says_a_cell_bag_has_no_ground_truth(capsys):
    assert perception_accuracy([str(CELL_BAG)]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith('marker_20') and 'no ground truth in the bag(s)' in line
    count = int(line.split(': ')[1].split()[0])
    assert count > 0 and not math.isnan(count)


def test_the_presets_record_what_replay_and_training_read(twin, capsys):
    with BagReader(CELL_BAG) as reader:
        assert set(reader.topics) <= set(record_preset('cell'))
    with BagReader(twin) as reader:
        read = {name for name, info in reader.topics.items() if info.count}
    assert read - set(record_preset('sim')) <= {contract.SIM_BOARD_IMAGE.name}
    assert bag_record(['bag_record', '--preset', 'cell', '--camera', 'pmd_royale',
                       '--list']) == 0
    listed = capsys.readouterr().out.split()
    assert listed == record_preset('cell', 'pmd_royale') and '/pmd_left/depth_image_0' in listed
    with pytest.raises(ValueError, match="preset 'teleop' is not one of cell, sim"):
        record_preset('teleop')
