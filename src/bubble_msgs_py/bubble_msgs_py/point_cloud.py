"""sensor_msgs/PointCloud2 (xyz float32) <-> (N, 3) numpy arrays.

Written here because sensor_msgs_py is not on PyPI. Reading accepts any cloud whose x, y, z
fields are FLOAT32 (other fields and padding are skipped); writing produces a dense,
unorganised cloud of 12-byte points.
"""

import array

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.stamp import make_header
import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

XYZ_FIELDS = ('x', 'y', 'z')


def point_cloud_to_xyz(msg, drop_nonfinite=True):
    """Return the x, y, z of a PointCloud2 as a new float32 array (N, 3), metres.

    Args:
        msg: sensor_msgs/PointCloud2; organised clouds are flattened row by row.
        drop_nonfinite: drop points with a NaN or infinite coordinate (the PointCloud2
            convention for "no return"); otherwise they raise.

    Raises:
        ContractError: missing or non-FLOAT32 x/y/z fields, fields outside the point, or a
            data length that does not match width x height x point_step.
    """
    fields = {f.name: f for f in msg.fields}
    missing = [name for name in XYZ_FIELDS if name not in fields]
    if missing:
        raise ContractError(f'point cloud has no field(s) {missing}')
    point_step, count = int(msg.point_step), int(msg.width) * int(msg.height)
    for name in XYZ_FIELDS:
        f = fields[name]
        if f.datatype != PointField.FLOAT32 or f.count != 1:
            raise ContractError(f'point cloud field {name!r} must be one FLOAT32')
        if f.offset + 4 > point_step:
            raise ContractError(f'point cloud field {name!r} lies outside point_step')
    size = len(msg.data) * getattr(msg.data, 'itemsize', 1)
    if int(msg.row_step) * int(msg.height) != size or point_step * count > size:
        raise ContractError(
            f'point cloud data holds {size} bytes, expected row_step x height = '
            f'{int(msg.row_step) * int(msg.height)} for {count} points of {point_step} bytes')
    if count == 0:
        return np.zeros((0, 3), np.float32)
    order = '>' if msg.is_bigendian else '<'
    dtype = np.dtype({'names': list(XYZ_FIELDS),
                      'formats': [order + 'f4'] * 3,
                      'offsets': [fields[name].offset for name in XYZ_FIELDS],
                      'itemsize': point_step})
    if int(msg.row_step) != point_step * int(msg.width):
        raise ContractError('point cloud rows are padded; only packed rows are supported')
    points = np.frombuffer(msg.data, dtype=dtype, count=count)
    xyz = np.stack([points[name] for name in XYZ_FIELDS], axis=-1).astype(np.float32)
    finite = np.all(np.isfinite(xyz), axis=1)
    if not np.all(finite):
        if not drop_nonfinite:
            raise ContractError(f'point cloud holds {np.count_nonzero(~finite)} non-finite points')
        xyz = xyz[finite]
    return xyz


def xyz_to_point_cloud(xyz, stamp_ns=0, frame_id=''):
    """Return (N, 3) points (metres) as a dense, unorganised PointCloud2 of xyz float32.

    Raises:
        ContractError: the array is not (N, 3) or holds NaN or infinite values.
    """
    xyz = np.asarray(xyz)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ContractError(f'points must be (N, 3), got shape {xyz.shape}')
    if not np.all(np.isfinite(xyz)):
        raise ContractError('points hold NaN or infinite values')
    xyz = np.ascontiguousarray(xyz, dtype='<f4')
    buffer = array.array('B')
    if len(xyz):
        buffer.frombytes(memoryview(xyz).cast('B'))
    fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, name in enumerate(XYZ_FIELDS)]
    return PointCloud2(
        header=make_header(stamp_ns, frame_id), height=1, width=len(xyz), fields=fields,
        is_bigendian=False, point_step=12, row_step=12 * len(xyz), data=buffer,
        is_dense=True)


TOOL_MODEL_POINTS = (10, 200_000)  # fewer cannot be fitted; more is no tool model but a scan


def check_tool_model(xyz):
    """Return a tool model's points (P, 3) if their count is usable, else raise ContractError."""
    low, high = TOOL_MODEL_POINTS
    if not low <= len(xyz) <= high:
        raise ContractError(f'a tool model needs {low} to {high} points, got {len(xyz)}')
    return xyz
