"""Distorted depth as the PicoFlexx drivers publish it: undistortion, the simulated lens, the node.

The simulated lens (`bubble_sim.lens`, inverting the model in numpy) and the perception's
undistortion (`bubble_perception.undistortion`, OpenCV's forward maps) are independent, so
a round trip through both checks each against the other.
"""

import dataclasses
import math

from bubble_experiments.cell_perception import CellPerception
from bubble_msgs_py import contract
from bubble_msgs_py.camera_info import intrinsics_to_camera_info, PICOFLEXX_NOMINAL
from bubble_msgs_py.contract import DEFAULT_QOS, SENSOR_QOS
from bubble_msgs_py.depth_test_pattern_node import dome_depth
from bubble_msgs_py.image import numpy_to_image
from bubble_msgs_py.process_group import module_command, ProcessGroup
from bubble_msgs_py.qos import to_rclpy
from bubble_perception.accuracy import pose_errors
from bubble_perception.undistortion import Undistorter, UndistortionError
from bubble_sim import cell_messages
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.lens import distorted_intrinsics, LensDistortion
from diagnostic_msgs.msg import DiagnosticArray
from helpers import Collector, spin_until
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, Image
import torch

PLUMB_BOB = distorted_intrinsics(PICOFLEXX_NOMINAL, 'plumb_bob')  # k1 -0.15, k2 0.05
RATIONAL = distorted_intrinsics(PICOFLEXX_NOMINAL, 'rational_polynomial',
                                (-0.2, 0.06, 0.001, -0.002, 0.0, 0.03, 0.0, 0.0))
INNER = (slice(20, -20), slice(25, -25))  # away from the border, where corners fall outside


def ramp_depth():
    """Return a (171, 224) float32 depth (m) sloping 0.5 mm per pixel, with invalid holes."""
    v, u = np.mgrid[0:171, 0:224]
    depth = (0.08 + 0.0005 * u + 0.0003 * v).astype(np.float32)
    depth[60:70, 100:110] = 0.0
    depth[100:104, 60:64] = np.nan
    return depth


@pytest.mark.parametrize('intrinsics', [PLUMB_BOB, RATIONAL], ids=['plumb_bob', 'rational'])
def test_distorting_then_undistorting_gives_back_the_image_away_from_the_border(intrinsics):
    ideal = ramp_depth()
    distorted = LensDistortion(intrinsics).apply(ideal)
    assert np.nanmax(np.abs(distorted - ideal)[INNER]) > 0.002  # the lens moves pixels
    back = Undistorter().undistort(distorted, intrinsics)
    assert back.shape == ideal.shape and back.dtype == np.float32
    inner, original = back[INNER], ideal[INNER]
    valid = np.isfinite(original) & (original > 0)
    same = valid & (inner == original)
    # nearest neighbour both ways: most pixels come back exactly, the rest from a neighbour
    assert same.sum() > 0.9 * valid.sum()
    ok = valid & np.isfinite(inner) & (inner > 0)
    assert np.abs(inner - original)[ok].max() <= 0.0008 + 1e-6  # one pixel of the ramp
    # never blended: every output depth is one of the input's
    assert np.isin(back[np.isfinite(back) & (back > 0)], distorted).all()
    # the holes stay invalid (nearest neighbour may move their edge by a pixel)
    assert not np.any(np.isfinite(back[62:68, 102:108]) & (back[62:68, 102:108] > 0))
    assert np.isnan(back[101:103, 61:63]).all()


def test_maps_are_built_once_per_distinct_calibration_and_zero_d_costs_nothing():
    undistorter = Undistorter()
    depth = ramp_depth()
    for _ in range(3):
        undistorter.undistort(depth, PLUMB_BOB)
    # an equal calibration from another message: the same maps
    undistorter.undistort(depth, dataclasses.replace(PLUMB_BOB))
    assert undistorter.counts['maps built'] == 1
    undistorter.undistort(depth, RATIONAL)
    assert undistorter.counts['maps built'] == 2
    assert undistorter.maps(PLUMB_BOB) is undistorter.maps(dataclasses.replace(PLUMB_BOB))
    assert undistorter.undistort(depth, PICOFLEXX_NOMINAL) is depth  # all-zero D
    no_model = dataclasses.replace(PICOFLEXX_NOMINAL, distortion_model='', distortion=())
    assert undistorter.undistort(depth, no_model) is depth
    assert undistorter.counts['maps built'] == 2
    assert undistorter.counts['frames passed through'] == 2


def test_an_unsupported_model_raises_a_clear_error_and_is_counted():
    undistorter = Undistorter()
    equidistant = dataclasses.replace(PICOFLEXX_NOMINAL, distortion_model='equidistant',
                                      distortion=(0.1, 0.01, 0.0, 0.0))
    with pytest.raises(UndistortionError, match="'equidistant' is not supported"):
        undistorter.undistort(ramp_depth(), equidistant)
    short = dataclasses.replace(PICOFLEXX_NOMINAL, distortion=(-0.1, 0.01, 0.0, 0.0))
    with pytest.raises(UndistortionError, match='plumb_bob needs 5 coefficients'):
        undistorter.undistort(ramp_depth(), short)
    assert undistorter.counts['unsupported calibrations'] == 2
    # any model with all-zero D is the identity
    zero = dataclasses.replace(equidistant, distortion=(0.0,) * 4)
    depth = ramp_depth()
    assert undistorter.undistort(depth, zero) is depth


def test_undistorted_points_agree_with_the_maps():
    undistorter = Undistorter()
    ideal = np.array([[40.0, 30.0], [111.5, 85.0], [180.0, 140.0]])
    # where the lens puts these ideal pixels: the map of the undistorted image says
    maps = undistorter.maps(PLUMB_BOB)
    source = maps[0][ideal[:, 1].astype(int), ideal[:, 0].astype(int)].astype(float)
    back = undistorter.undistort_points(source, PLUMB_BOB)
    assert np.abs(back - ideal).max() < 1.0  # the maps' nearest-pixel rounding


def test_the_simulated_cell_publishes_distorted_depth_with_its_d_in_camera_info():
    plain = SimulatedCell(CellConfig(tool_fed_at=1.0), seed=4)
    lens = SimulatedCell(CellConfig(tool_fed_at=1.0, distortion_model='plumb_bob'), seed=4)
    messages = {topic.name: msg for topic, msg in cell_messages.depth_messages(
        lens, lens.render_depth(), 0)}
    info = messages[contract.CAMERA_INFO['left'].name]
    assert info.distortion_model == 'plumb_bob'
    assert list(info.d) == pytest.approx([-0.15, 0.05, 0.0, 0.0, 0.0])
    plain_info = cell_messages.depth_messages(plain, plain.render_depth(), 0)[0][1]
    assert not any(plain_info.d)  # today's ideal images: D all zero
    # the same noise, bent by the lens
    depth, ideal = lens.render_depth()['left'][0], plain.render_depth()['left'][0]
    assert np.array_equal(depth, LensDistortion(lens.intrinsics).apply(ideal))


# A pivoting grasp, tools fed at angles in hand and, for a lens to matter at all, off the
# membranes' centres (the lens model is centred on the principal point): (angle deg, the
# tool's offset across its axis m).
POSES = [(-30, 0.015), (0, -0.015), (20, 0.018), (40, -0.012), (10, 0.02), (-15, -0.02)]
FRAMES = 2


def perceive(distortion, undistort):
    """Return (deformation maps [(2, 140, 175)], pose errors [(deg, m)]) over `POSES`."""
    maps, errors = [], []
    for seed, (angle, across) in enumerate(POSES):
        model, coefficients = ('', ()) if distortion is None else distortion
        cell = SimulatedCell(CellConfig(task='pivoting', initial_angle=math.radians(angle),
                                        distortion_model=model, distortion=coefficients),
                             seed=seed)
        a = math.radians(angle)
        cell.state.rest_offset = np.array([across * math.cos(a), across * math.sin(a)])
        cell.result = cell.mechanics.step(cell.state)
        perception = CellPerception(cell, seed, undistort=undistort)
        cell.run_until_settled()
        for _ in range(FRAMES):
            frame, observation, estimate = perception.observe()
            maps.append(frame.deformation.numpy())
            errors.append(pose_errors(estimate, observation.tool_pose))
    return maps, np.array(errors)


def summary(name, maps, errors, ideal_maps):
    difference = np.mean([np.abs(m - i).mean() for m, i in zip(maps, ideal_maps)])
    line = (f'{name}: deformation {difference * 1e3:.3f} mm (mean) off the ideal frames, '
            f'pose error median {np.median(errors[:, 0]):.2f} deg, '
            f'{np.median(errors[:, 1]) * 1e3:.2f} mm')
    print(line)
    return difference


@pytest.mark.parametrize('lens', [('plumb_bob', (-0.15, 0.05, 0.0, 0.0, 0.0)),
                                  ('rational_polynomial', (-0.45, 0.1, 0.0, 0.0, 0.0,
                                                           0.0, 0.0, 0.0))],
                         ids=['picoflexx_like', 'wide_angle'])
def test_perception_of_distorted_frames_with_undistortion_matches_the_ideal_frames(lens):
    torch.set_num_threads(1)
    ideal_maps, ideal_errors = perceive(None, True)
    maps, errors = perceive(lens, True)
    raw_maps, raw_errors = perceive(lens, False)
    summary('ideal', ideal_maps, ideal_errors, ideal_maps)
    undistorted = summary('undistorted', maps, errors, ideal_maps)
    raw = summary('not undistorted', raw_maps, raw_errors, ideal_maps)
    # within the noise: 1 mm of time-of-flight noise, resampled by nearest neighbour
    assert undistorted < 0.25e-3
    assert raw > 3 * undistorted
    # the same pose errors: the median over the frames, within the ICP's own spread
    assert abs(np.median(errors[:, 0]) - np.median(ideal_errors[:, 0])) < 1.0
    assert abs(np.median(errors[:, 1]) - np.median(ideal_errors[:, 1])) < 0.5e-3


@pytest.mark.ros
def test_the_node_drops_depth_whose_camera_info_disagrees_and_counts_it(rclpy_context):
    """pico_flexx_driver's topics and frames, remapped as docs/cell.md's wiring has it."""
    names = {'left': 'pico_flexx_left', 'right': 'pico_flexx_right'}
    remaps = []
    for side, name in names.items():
        remaps += ['-r', f'{contract.DEPTH_IMAGE[side].name}:=/{name}/image_depth',
                   '-r', f'{contract.CAMERA_INFO[side].name}:=/{name}/camera_info']
    frames = {side: f'{name}_optical_frame' for side, name in names.items()}
    feeder = Collector(rclpy_context, DiagnosticArray, contract.DIAGNOSTICS.name, DEFAULT_QOS,
                       'diagnostics')
    publishers = {(side, kind): feeder.create_publisher(
        msg_class, f'/{names[side]}/{kind}', to_rclpy(SENSOR_QOS))
        for side in contract.SIDES
        for kind, msg_class in (('image_depth', Image), ('camera_info', CameraInfo))}
    depth = dome_depth()
    with ProcessGroup() as group:
        node = group.start('deformation', module_command(
            'bubble_perception.deformation_node', '--ros-args', *remaps,
            '-p', f'left_frame:={frames["left"]}', '-p', f'right_frame:={frames["right"]}'))

        def values():
            for array in reversed(feeder.messages):
                for status in array.status:
                    if status.name == 'deformation':
                        return {kv.key: kv.value for kv in status.values}
            return {}

        def connected():
            return all(p.get_subscription_count() > 0 for p in publishers.values())
        assert spin_until(feeder, lambda: values() and connected(), 60), node.output
        mismatch = 'count right camera_info does not match its depth image'
        wrong_frame = f"count left depth image not in '{frames['left']}'"
        for k in range(40):
            stamp = k * 33_000_000
            left = intrinsics_to_camera_info(PLUMB_BOB, stamp, frames['left'])
            right = intrinsics_to_camera_info(PICOFLEXX_NOMINAL, stamp, frames['right'])
            right.height = 172  # a camera_info of another mode than its image
            publishers['left', 'camera_info'].publish(left)
            publishers['right', 'camera_info'].publish(right)
            publishers['left', 'image_depth'].publish(numpy_to_image(
                depth, '32FC1', stamp, frames['left'] if k % 2 else frames['right']))
            publishers['right', 'image_depth'].publish(numpy_to_image(
                depth, '32FC1', stamp, frames['right']))
            spin_until(feeder, lambda: False, 0.05)
        enough = (lambda: int(values().get(mismatch, 0)) >= 10
                  and int(values().get(wrong_frame, 0)) >= 10)
        assert spin_until(feeder, enough, 20), (values(), node.output)
        counts = values()
        assert counts['undistortion maps built'] == '1', counts  # once, not per frame
        assert int(counts['undistortion frames undistorted']) >= 10, counts
        assert counts['pairs processed'] == '0'  # no right frame ever matched its info
        assert 'does not match its depth image: image 224x171' in node.output
