"""Undistortion of depth images by their camera_info's lens model, without ROS.

The PicoFlexx drivers publish the sensor's distorted image and put the lens calibration in
camera_info: D for `plumb_bob` (k1, k2, p1, p2, k3) or `rational_polynomial` (k1, k2, p1,
p2, k3, k4, k5, k6), K the camera matrix. The perception back-projects every pixel through
the pinhole model of K (`depth_processing.camera_rays`), so a depth image is remapped onto
the distortion-free image of that same K: pixel (u, v) of the output takes the input pixel
where the lens bends the ray of (u, v) (OpenCV's `initUndistortRectifyMap`, R the identity
of a monocular camera, K as the new camera matrix). The rest of the pipeline, and the
controller, which reads only K, keep their geometry.

Depth is remapped with nearest neighbour only: interpolating between a membrane pixel and
an invalid or background one would invent depths that no surface has. Invalid pixels (0 or
NaN) stay invalid, and output pixels whose source lies outside the image are 0 (invalid).

The maps are built once per distinct calibration (size, K, model, D), not per frame: a
driver republishes the same camera_info with every frame.
"""

from collections import Counter, OrderedDict

import cv2
import numpy as np

# distortion model -> number of coefficients in D (REP 104 / image_geometry)
MODELS = {'plumb_bob': 5, 'rational_polynomial': 8}


class UndistortionError(ValueError):
    """A camera_info whose lens model cannot be undistorted; the text says why."""


def is_identity(intrinsics):
    """Return True if the calibration has no distortion: D empty or all zero."""
    return not any(intrinsics.distortion)


def _check(intrinsics):
    """Return D as float64 (N,) after checking the model and coefficient count.

    Raises:
        UndistortionError: an unsupported model (equidistant, fisheye, unknown) or a D of
            the wrong length or with non-finite coefficients.
    """
    model = intrinsics.distortion_model
    if model not in MODELS:
        raise UndistortionError(
            f'distortion model {model!r} is not supported: one of {sorted(MODELS)}, or all-zero '
            'D')
    d = np.asarray(intrinsics.distortion, dtype=np.float64)
    if len(d) != MODELS[model]:
        raise UndistortionError(f'{model} needs {MODELS[model]} coefficients in D, got '
                                f'{len(d)}: {d.tolist()}')
    if not np.all(np.isfinite(d)):
        raise UndistortionError(f'D is not finite: {d.tolist()}')
    return d


def undistortion_maps(intrinsics):
    """Return the nearest-neighbour remap maps of a calibration.

    `intrinsics`: a bubble_msgs_py PinholeIntrinsics (size, K, distortion model and D).
    Returns (map (H, W, 2) int16 source pixel (x, y) per output pixel, None), the fixed-
    point pair `cv2.remap` takes, rounded to the nearest source pixel.

    Raises:
        UndistortionError: see `_check`.
    """
    d = _check(intrinsics)
    k = intrinsics.matrix
    size = (intrinsics.width, intrinsics.height)
    map_x, map_y = cv2.initUndistortRectifyMap(k, d, np.eye(3), k, size, cv2.CV_32FC1)
    # int16 pixel indices: remap then copies pixels, with no per-frame rounding
    return cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=True)


def remap_nearest(image, maps):
    """Return `image` (H, W) remapped by `maps` (from `undistortion_maps`), nearest pixel.

    Output pixels whose source lies outside the image are 0 (invalid depth).
    """
    return cv2.remap(np.asarray(image), maps[0], maps[1], cv2.INTER_NEAREST,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=0)


class Undistorter:
    """Undistorts depth images by their calibration, with the maps cached per calibration.

    Args:
        max_cached: distinct calibrations whose maps are kept (least recently used go).

    `counts` (a Counter): 'maps built', 'frames undistorted', 'frames passed through'
    (all-zero D: no remap), 'unsupported calibrations' (raised `UndistortionError`).
    """

    def __init__(self, max_cached=4):
        self._maps = OrderedDict()
        self._max_cached = max_cached
        self.counts = Counter()

    def maps(self, intrinsics):
        """Return the cached maps of a calibration, building them on its first use.

        Raises:
            UndistortionError: see `undistortion_maps`; counted.
        """
        key = (intrinsics.width, intrinsics.height, intrinsics.fx, intrinsics.fy,
               intrinsics.cx, intrinsics.cy, intrinsics.distortion_model,
               tuple(intrinsics.distortion))
        maps = self._maps.get(key)
        if maps is None:
            try:
                maps = undistortion_maps(intrinsics)
            except UndistortionError:
                self.counts['unsupported calibrations'] += 1
                raise
            self.counts['maps built'] += 1
            self._maps[key] = maps
            while len(self._maps) > self._max_cached:
                self._maps.popitem(last=False)
        self._maps.move_to_end(key)
        return maps

    def undistort(self, depth, intrinsics):
        """Return depth (H, W) m of the distortion-free camera K (see the module).

        With no distortion (D empty or all zero), `depth` itself comes back, not a copy.

        Raises:
            UndistortionError: an unsupported model or D (counted), or a depth image whose
                size is not the calibration's.
        """
        if is_identity(intrinsics):
            self.counts['frames passed through'] += 1
            return depth
        depth = np.asarray(depth)
        if depth.shape != (intrinsics.height, intrinsics.width):
            raise UndistortionError(f'depth image {depth.shape[1]}x{depth.shape[0]}, '
                                    f'calibration {intrinsics.width}x{intrinsics.height}')
        undistorted = remap_nearest(depth, self.maps(intrinsics))
        self.counts['frames undistorted'] += 1
        return undistorted

    def undistort_points(self, pixels, intrinsics):
        """Return pixel positions (N, 2) (x, y) of the distorted image in the ideal image K.

        For a sparse set of pixels (tracked dots) where remapping a whole image would be
        wasted. No distortion: the pixels themselves.
        """
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if is_identity(intrinsics) or len(pixels) == 0:
            return pixels
        d = _check(intrinsics)
        k = intrinsics.matrix
        # iterate to convergence: OpenCV's default 5 steps leave errors toward the corners
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
        points = pixels[:, None, :]
        if hasattr(cv2, 'undistortPointsIter'):  # OpenCV 4
            ideal = cv2.undistortPointsIter(points, k, d, np.eye(3), k, criteria)
        else:  # OpenCV 5 takes the criteria in undistortPoints
            ideal = cv2.undistortPoints(points, k, d, R=np.eye(3), P=k, criteria=criteria)
        return ideal.reshape(-1, 2)
