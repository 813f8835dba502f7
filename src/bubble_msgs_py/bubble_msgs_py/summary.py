"""One-line human summaries of the contract's messages, for echo tools and demos."""

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.image import image_to_numpy
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.se3 import quaternion_to_axis_angle
from bubble_msgs_py.stamp import time_to_ns
import numpy as np

MAX_PLAIN_CHARS = 200


def _stats(values):
    finite = values[np.isfinite(values) & (values != 0)]
    if finite.size == 0:
        return 'no valid values'
    return (f'valid {finite.size}/{values.size} min {finite.min():.4g} '
            f'max {finite.max():.4g} mean {finite.mean():.4g}')


def _header(msg):
    header = getattr(msg, 'header', None)
    if header is None:
        return ''
    return f'[{header.frame_id or "-"} @ {time_to_ns(header.stamp) / 1e9:.3f} s] '


def summarize(msg):
    """Return a one-line summary of a message: geometry and value ranges, not raw data."""
    kind = type(msg).__name__
    try:
        if kind == 'Image':
            pixels = image_to_numpy(msg)
            return (f'{_header(msg)}Image {msg.width}x{msg.height} {msg.encoding}: '
                    f'{_stats(pixels.astype(np.float64))}')
        if kind == 'PointCloud2':
            xyz = point_cloud_to_xyz(msg)
            span = 'empty'
            if len(xyz):
                low, high = np.round(xyz.min(0), 4).tolist(), np.round(xyz.max(0), 4).tolist()
                span = f'min {low} max {high}'
            return f'{_header(msg)}PointCloud2 {len(xyz)} points: {span}'
    except ContractError as err:
        return f'{_header(msg)}{kind} (invalid: {err})'
    if kind == 'PoseStamped':
        p, q = msg.pose.position, msg.pose.orientation
        rotvec = quaternion_to_axis_angle([q.x, q.y, q.z, q.w])
        return (f'{_header(msg)}PoseStamped position [{p.x:.4f}, {p.y:.4f}, {p.z:.4f}] m '
                f'axis-angle {np.round(rotvec, 4).tolist()} rad')
    if kind == 'WrenchStamped':
        f, t = msg.wrench.force, msg.wrench.torque
        return (f'{_header(msg)}WrenchStamped force [{f.x:.3f}, {f.y:.3f}, {f.z:.3f}] N '
                f'torque [{t.x:.4f}, {t.y:.4f}, {t.z:.4f}] N m')
    if kind == 'DiagnosticArray':
        levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
        parts = []
        for status in msg.status:
            level = levels.get(int.from_bytes(bytes(status.level), 'little')
                               if isinstance(status.level, bytes) else int(status.level), '?')
            values = ', '.join(f'{kv.key}={kv.value}' for kv in status.values)
            parts.append(f'{status.name} [{level}] {status.message}: {values}')
        return f'{_header(msg)}DiagnosticArray ' + ' | '.join(parts)
    text = f'{_header(msg)}{msg}'
    return text if len(text) <= MAX_PLAIN_CHARS else text[:MAX_PLAIN_CHARS - 3] + '...'
