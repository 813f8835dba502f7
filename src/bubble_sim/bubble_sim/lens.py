"""The membrane cameras' lens distortion, applied to rendered images as a driver sees them.

The renderer casts pinhole rays (the ideal image of K); a real PicoFlexx driver publishes
the lens's distorted image and the coefficients in camera_info. Distorting is the inverse
of what the perception's undistortion does: each output (distorted) pixel takes the ideal
image at the point the lens model maps it from, found by inverting the model by fixed-point
iteration here, in numpy. The perception builds its maps with OpenCV's forward model
(`initUndistortRectifyMap`), so the two are independent code paths. Nearest neighbour: a
depth is never blended across the membrane's edge.
"""

import dataclasses

import numpy as np

# distortion model -> number of coefficients (REP 104)
MODELS = {'plumb_bob': 5, 'rational_polynomial': 8}
# A PicoFlexx-like lens (its wide-angle optics barrel-distort): k1, k2, p1, p2, k3.
PICOFLEXX_DISTORTION = (-0.15, 0.05, 0.0, 0.0, 0.0)


def _radial_tangential(x, y, d):
    """Return (radial factor, tangential dx, dy) of ideal normalized coordinates, D of 8."""
    k1, k2, p1, p2, k3, k4, k5, k6 = d
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    return radial, 2 * p1 * x * y + p2 * (r2 + 2 * x * x), p1 * (r2 + 2 * y * y) + 2 * p2 * x * y


def ideal_from_distorted(xd, yd, d, iterations=100, tolerance=1e-10):
    """Return the ideal normalized coordinates (x, y) that the lens maps to (xd, yd).

    Arrays of any shape; D (5 or 8 coefficients) padded to 8. Iterates x <- (xd - dx(x)) /
    radial(x) from x = xd; where that has not converged to `tolerance` (beyond the range
    where the lens model is one-to-one), NaN.
    """
    d = np.pad(np.asarray(d, dtype=np.float64), (0, 8 - len(d)))
    xd, yd = np.asarray(xd, dtype=np.float64), np.asarray(yd, dtype=np.float64)
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        radial, dx, dy = _radial_tangential(x, y, d)
        x, y = (xd - dx) / radial, (yd - dy) / radial
    radial, dx, dy = _radial_tangential(x, y, d)
    converged = np.hypot(x * radial + dx - xd, y * radial + dy - yd) < tolerance
    return np.where(converged, x, np.nan), np.where(converged, y, np.nan)


def distorted_intrinsics(intrinsics, model, coefficients=PICOFLEXX_DISTORTION):
    """Return `intrinsics` with a distortion model and its D, as camera_info carries them.

    `model` '' is no distortion (the intrinsics as they are); `coefficients` shorter than
    the model's count are padded with zeros.

    Raises:
        ValueError: an unknown model, or more coefficients than it has.
    """
    if model == '':
        return intrinsics
    if model not in MODELS:
        raise ValueError(f'distortion_model {model!r}: one of {sorted(MODELS)} or empty')
    coefficients = [float(c) for c in coefficients]
    if len(coefficients) > MODELS[model]:
        raise ValueError(f'{model} takes at most {MODELS[model]} coefficients, got '
                         f'{len(coefficients)}')
    coefficients += [0.0] * (MODELS[model] - len(coefficients))
    return dataclasses.replace(intrinsics, distortion_model=model,
                               distortion=tuple(coefficients))


class LensDistortion:
    """Distorts ideal (pinhole) images by a calibration's lens model.

    Args:
        intrinsics: a bubble_msgs_py PinholeIntrinsics with the model and D to apply.
    """

    def __init__(self, intrinsics):
        self.intrinsics = intrinsics
        i = intrinsics
        v, u = np.mgrid[0:i.height, 0:i.width].astype(np.float64)
        x, y = ideal_from_distorted((u - i.cx) / i.fx, (v - i.cy) / i.fy, i.distortion)
        # (H, W, 2) ideal-image source pixel of each distorted pixel, rounded: the nearest;
        # -1 (no source) where the model does not invert
        source = np.rint(np.stack([x * i.fx + i.cx, y * i.fy + i.cy], -1))
        self.source = np.nan_to_num(source, nan=-1).astype(int)
        inside = ((self.source[..., 0] >= 0) & (self.source[..., 0] < intrinsics.width)
                  & (self.source[..., 1] >= 0) & (self.source[..., 1] < intrinsics.height))
        self.inside = inside
        self._flat = np.where(inside, self.source[..., 1] * i.width + self.source[..., 0], 0)

    def apply(self, image):
        """Return the distorted image (H, W) of an ideal one (H, W); 0 where it has no source."""
        image = np.asarray(image)
        return np.where(self.inside, image.ravel()[self._flat], 0).astype(image.dtype)
