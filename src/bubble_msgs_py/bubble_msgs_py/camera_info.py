"""sensor_msgs/CameraInfo <-> pinhole intrinsics."""

from dataclasses import dataclass, field

from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.stamp import make_header
import numpy as np
from sensor_msgs.msg import CameraInfo


@dataclass(frozen=True)
class PinholeIntrinsics:
    """Pinhole camera intrinsics: image size (px) and focal lengths and centre (px).

    `distortion_model` and `distortion` are the driver's lens model and coefficients (D);
    the PicoFlexx drivers publish distorted images, which the perception undistorts onto
    the pinhole camera of K before back-projecting (bubble_perception.undistortion).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str = 'plumb_bob'
    distortion: tuple = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @property
    def matrix(self):
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


# A PicoFlexx's nominal intrinsics at 224x171 (62 x 45 degree field of view, square
# pixels); the cell's drivers publish their own calibration, this is for simulation.
PICOFLEXX_NOMINAL = PinholeIntrinsics(224, 171, 210.0, 210.0, 111.5, 85.0)


def camera_info_to_intrinsics(msg):
    """Return a CameraInfo's intrinsics.

    Raises:
        ContractError: zero size, non-positive or non-finite focal length, or a centre
            outside the image.
    """
    width, height = int(msg.width), int(msg.height)
    k = np.asarray(msg.k, dtype=np.float64)
    if width <= 0 or height <= 0:
        raise ContractError(f'camera_info has image size {width}x{height}')
    if k.shape != (9,) or not np.all(np.isfinite(k)):
        raise ContractError(f'camera_info K is not 9 finite numbers: {k.tolist()}')
    fx, fy, cx, cy = k[0], k[4], k[2], k[5]
    if fx <= 0 or fy <= 0:
        raise ContractError(f'camera_info focal lengths must be positive, got {fx}, {fy}')
    if not (0 <= cx <= width and 0 <= cy <= height):
        raise ContractError(f'camera_info centre ({cx}, {cy}) is outside {width}x{height}')
    return PinholeIntrinsics(width, height, float(fx), float(fy), float(cx), float(cy),
                             msg.distortion_model, tuple(float(d) for d in msg.d))


def intrinsics_to_camera_info(intrinsics, stamp_ns=0, frame_id=''):
    """Return pinhole intrinsics as a CameraInfo (no rectification, P = [K | 0])."""
    k = intrinsics.matrix
    p = np.zeros((3, 4))
    p[:, :3] = k
    return CameraInfo(
        header=make_header(stamp_ns, frame_id), width=intrinsics.width,
        height=intrinsics.height, distortion_model=intrinsics.distortion_model,
        d=list(intrinsics.distortion), k=k.ravel().tolist(), r=np.eye(3).ravel().tolist(),
        p=p.ravel().tolist())
