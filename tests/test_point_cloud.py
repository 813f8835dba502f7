"""PointCloud2 (xyz float32) <-> (N, 3): round trips, foreign layouts, bad clouds."""

import array

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.point_cloud import point_cloud_to_xyz, xyz_to_point_cloud
import numpy as np
import pytest
from sensor_msgs.msg import PointCloud2, PointField

RNG = np.random.default_rng(2)


def test_round_trip():
    xyz = RNG.normal(size=(500, 3)).astype(np.float32)
    msg = xyz_to_point_cloud(xyz, 9, 'grasp_frame')
    assert (msg.width, msg.height, msg.point_step, msg.is_dense) == (500, 1, 12, True)
    np.testing.assert_array_equal(point_cloud_to_xyz(msg), xyz)


def test_empty_cloud_round_trip():
    assert point_cloud_to_xyz(xyz_to_point_cloud(np.zeros((0, 3)))).shape == (0, 3)


def _cloud(points, point_step=16, big=False, height=1):
    """Return a cloud laid out as x, y, z, intensity (+ padding), as many drivers send it."""
    n = len(points)
    order = '>' if big else '<'
    dtype = np.dtype({'names': ['x', 'y', 'z', 'intensity'], 'formats': [order + 'f4'] * 4,
                      'offsets': [0, 4, 8, 12], 'itemsize': point_step})
    records = np.zeros(n, dtype)
    for i, name in enumerate('xyz'):
        records[name] = points[:, i]
    fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, name in enumerate(['x', 'y', 'z', 'intensity'])]
    width = n // height
    return PointCloud2(height=height, width=width, fields=fields, is_bigendian=big,
                       point_step=point_step, row_step=point_step * width,
                       data=array.array('B', records.tobytes()), is_dense=True)


@pytest.mark.parametrize('point_step, big, height', [(16, False, 1), (20, True, 1),
                                                     (16, False, 4)])
def test_foreign_layouts_are_read(point_step, big, height):
    points = RNG.normal(size=(40, 3)).astype(np.float32)
    np.testing.assert_array_equal(point_cloud_to_xyz(_cloud(points, point_step, big, height)),
                                  points)


def test_nonfinite_points_are_dropped_or_rejected():
    points = RNG.normal(size=(10, 3)).astype(np.float32)
    points[3, 1] = np.nan
    msg = _cloud(points)
    assert len(point_cloud_to_xyz(msg)) == 9
    with pytest.raises(ContractError, match='1 non-finite'):
        point_cloud_to_xyz(msg, drop_nonfinite=False)


def test_malformed_clouds_are_rejected():
    msg = _cloud(RNG.normal(size=(5, 3)))
    msg.fields = msg.fields[:2]
    with pytest.raises(ContractError, match=r"no field\(s\) \['z'\]"):
        point_cloud_to_xyz(msg)
    msg = _cloud(RNG.normal(size=(5, 3)))
    msg.fields[0].datatype = PointField.FLOAT64
    with pytest.raises(ContractError, match='FLOAT32'):
        point_cloud_to_xyz(msg)
    msg = _cloud(RNG.normal(size=(5, 3)))
    msg.width = 6
    with pytest.raises(ContractError, match='expected row_step'):
        point_cloud_to_xyz(msg)
    msg = _cloud(RNG.normal(size=(5, 3)))
    msg.fields[2].offset = 14
    with pytest.raises(ContractError, match='outside point_step'):
        point_cloud_to_xyz(msg)


def test_writing_rejects_bad_arrays():
    with pytest.raises(ContractError, match=r'\(N, 3\)'):
        xyz_to_point_cloud(np.zeros((4, 2)))
    with pytest.raises(ContractError, match='NaN'):
        xyz_to_point_cloud(np.full((4, 3), np.nan))
