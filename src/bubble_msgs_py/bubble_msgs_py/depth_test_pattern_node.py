"""`depth_test_pattern`: publish a synthetic depth frame pair, to check wiring end to end.

Publishes, on both bubbles' depth and camera_info topics, a 224x171 `32FC1` image of an
undeformed dome-shaped membrane (invalid pixels, 0, beyond its rim) at `--rate` Hz, like a
test card. The simulated cell (bubble_sim) publishes the real thing.
"""

import argparse

from bubble_msgs_py.camera_info import intrinsics_to_camera_info, PICOFLEXX_NOMINAL
from bubble_msgs_py.contract import CAMERA_FRAMES, CAMERA_INFO, DEPTH_IMAGE, SIDES
from bubble_msgs_py.image import metres_to_depth_image
from bubble_msgs_py.node_runner import cli_args, spin_node
from bubble_msgs_py.qos import to_rclpy
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

# Dome: distance from camera to membrane at its apex and at its rim (m); the membrane
# bulges away from the camera, toward the grasp centre.
APEX_DEPTH_M = 0.10
RIM_DEPTH_M = 0.075


def dome_depth(intrinsics=PICOFLEXX_NOMINAL):
    """Return a (H, W) float32 depth image (m) of an undeformed dome, 0 outside its rim."""
    v, u = np.mgrid[0:intrinsics.height, 0:intrinsics.width]
    r2 = ((u - intrinsics.cx) / (0.45 * intrinsics.width)) ** 2 + (
        (v - intrinsics.cy) / (0.45 * intrinsics.height)) ** 2
    depth = APEX_DEPTH_M + (RIM_DEPTH_M - APEX_DEPTH_M) * r2
    return np.where(r2 < 1.0, depth, 0.0).astype(np.float32)


class DepthTestPattern(Node):
    """Publishes the dome pattern and camera_info for both bubbles."""

    def __init__(self, rate_hz):
        super().__init__('depth_test_pattern')
        self._depth = dome_depth()
        self._image_pubs = {s: self.create_publisher(
            Image, DEPTH_IMAGE[s].name, to_rclpy(DEPTH_IMAGE[s].qos)) for s in SIDES}
        self._info_pubs = {s: self.create_publisher(
            CameraInfo, CAMERA_INFO[s].name, to_rclpy(CAMERA_INFO[s].qos))
            for s in SIDES}
        self.create_timer(1.0 / rate_hz, self._publish)

    def _publish(self):
        stamp = self.get_clock().now().nanoseconds
        for side in SIDES:
            frame = CAMERA_FRAMES[side]
            self._info_pubs[side].publish(
                intrinsics_to_camera_info(PICOFLEXX_NOMINAL, stamp, frame))
            self._image_pubs[side].publish(metres_to_depth_image(self._depth, '32FC1', stamp,
                                                                 frame))


def main(argv=None):
    parser = argparse.ArgumentParser(prog='depth_test_pattern', description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, default=10.0, help='frames per second')
    args = parser.parse_args(cli_args(argv))
    if args.rate <= 0:
        parser.error('--rate must be positive')
    return spin_node(lambda: DepthTestPattern(args.rate))


if __name__ == '__main__':
    raise SystemExit(main())
