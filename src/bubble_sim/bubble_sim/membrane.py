"""The bubbles' membranes as their PicoFlexx cameras see them: rendered depth images.

Each undeformed membrane is a paraboloid dome over an elliptical rim, in its apex frame
(see bubble_msgs_py.calibration): x = -n h ((y / a)^2 + (z / b)^2), with n = +1 for the left
bubble (it bulges toward +x, the grasp centre) and -1 for the right one. Where the tool
would penetrate the dome, the membrane wraps it; around the contact, membrane tension
spreads the deformation with a smooth fall-off. Time-of-flight noise and invalid pixels
near the rim make the image look like the sensor's.
"""

from dataclasses import dataclass

from bubble_msgs_py.calibration import SIDE_SIGN
import cv2
import numpy as np


@dataclass(frozen=True)
class DomeParams:
    """Membrane shape and sensor effects (m, px)."""

    semi_axes: tuple = (0.044, 0.033)   # a along grasp y, b along grasp z
    height: float = 0.012               # apex above the rim plane
    tension_px: float = 6.0             # Gaussian sigma of the fall-off around a contact
    noise_m: float = 0.001              # time-of-flight depth noise (1 sigma)
    rim_dropout_start: float = 0.9      # (rho^2) beyond which pixels start to drop out
    rim_dropout_max: float = 0.5        # dropout probability at the rim
    coarse_stride: int = 4              # px; ray-cast this grid first to find the contact
    coarse_margin_m: float = 0.004      # tool this close to the membrane marks a candidate


class MembraneCamera:
    """Renders one bubble's depth image for a tool pose.

    Args:
        side: 'left' or 'right'.
        intrinsics: bubble_msgs_py PinholeIntrinsics of the camera.
        calibration: that side's BubbleCalibration (apex-to-camera extrinsics).
    """

    def __init__(self, side, intrinsics, calibration, params=DomeParams()):
        self.side, self.intrinsics, self.calibration, self.params = (
            side, intrinsics, calibration, params)
        v, u = np.mgrid[0:intrinsics.height, 0:intrinsics.width]
        # Rays with unit optical z: the ray parameter is the depth value itself.
        rays = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                         np.ones_like(u, dtype=float)], -1).reshape(-1, 3)
        self.rays = rays
        self.reference_depth, self.rho2 = self._undeformed(rays)
        self.valid = np.isfinite(self.reference_depth)
        stride = params.coarse_stride
        coarse = self.valid & ((u % stride == 0) & (v % stride == 0)).ravel()
        self._coarse_index = np.flatnonzero(coarse)
        self._u, self._v = u.ravel(), v.ravel()

    def _undeformed(self, rays):
        """Return (depth (N,), rho^2 (N,)) of the undeformed dome along camera rays."""
        apex_camera = self.calibration.apex_to_camera
        o = apex_camera[:3, 3]
        d = rays @ apex_camera[:3, :3].T
        a, b = self.params.semi_axes
        n = -SIDE_SIGN[self.side]
        h = self.params.height
        qa = n * h * ((d[:, 1] / a) ** 2 + (d[:, 2] / b) ** 2)
        qb = d[:, 0] + 2 * n * h * (o[1] * d[:, 1] / a ** 2 + o[2] * d[:, 2] / b ** 2)
        qc = o[0] + n * h * ((o[1] / a) ** 2 + (o[2] / b) ** 2)
        with np.errstate(invalid='ignore', divide='ignore'):
            disc = qb * qb - 4 * qa * qc
            roots = np.stack([(-qb - np.sqrt(disc)) / (2 * qa), (-qb + np.sqrt(disc)) / (2 * qa)])
            linear = -qc / qb
        roots = np.where(np.abs(qa) < 1e-12, linear, roots)
        roots = np.where(roots > 0, roots, np.inf)
        t = roots.min(axis=0)
        points = o + t[:, None] * d
        rho2 = (points[:, 1] / a) ** 2 + (points[:, 2] / b) ** 2
        t = np.where(np.isfinite(t) & (rho2 <= 1.0), t, np.nan)
        return t, rho2

    def penetration(self, tool, grasp_to_tool, grasp_width, coarse_to_fine=True):
        """Return the contact deformation (H, W) in m: how far the tool pushes the membrane.

        `grasp_to_tool` is T_grasp_tool (4, 4); the deformation is measured along each
        camera ray, toward the camera, and is 0 where the tool does not touch. Rays are cast
        on a coarse grid first, at full resolution only where the tool comes near;
        `coarse_to_fine=False` casts every ray (the baseline the benchmark compares with).
        """
        camera_in_tool = np.linalg.inv(grasp_to_tool) @ self.calibration.grasp_to_camera(
            grasp_width)
        shape = (self.intrinsics.height, self.intrinsics.width)
        contact = np.zeros(shape)
        if not coarse_to_fine:
            index = np.flatnonzero(self.valid)
            contact.ravel()[index] = np.maximum(self._cast(tool, camera_in_tool, index), 0.0)
            return contact
        coarse_hit = self._cast(tool, camera_in_tool, self._coarse_index)
        near = coarse_hit > -self.params.coarse_margin_m
        if not near.any():
            return contact
        pad = self.params.coarse_stride
        index = self._coarse_index[near]
        u0, u1 = self._u[index].min() - pad, self._u[index].max() + pad
        v0, v1 = self._v[index].min() - pad, self._v[index].max() + pad
        box = np.zeros(shape, bool)
        box[max(v0, 0):v1 + 1, max(u0, 0):u1 + 1] = True
        index = np.flatnonzero(box.ravel() & self.valid)
        contact.ravel()[index] = np.maximum(self._cast(tool, camera_in_tool, index), 0.0)
        return contact

    def _cast(self, tool, camera_in_tool, index):
        """Return reference depth minus tool depth (m) along the rays of `index`."""
        rays = self.rays[index]
        origins = np.broadcast_to(camera_in_tool[:3, 3], rays.shape)
        t_tool = tool.ray_hit(origins, rays @ camera_in_tool[:3, :3].T)
        return self.reference_depth[index] - np.minimum(t_tool, 1e3)

    def deformation(self, contact):
        """Return the membrane deformation, (H, W) m: the contact plus tension fall-off."""
        if not contact.any():
            return contact
        sigma = self.params.tension_px
        spread = cv2.GaussianBlur(contact, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
        return np.maximum(contact, spread)

    def depth_image(self, deformation, rng):
        """Return the depth image (H, W) float32 m: reference minus deformation, with noise.

        Pixels outside the rim, and randomly some near it, are 0 (invalid), as the
        PicoFlexx reports them.
        """
        shape = (self.intrinsics.height, self.intrinsics.width)
        reference = self.reference_depth.reshape(shape)
        depth = reference - deformation + rng.normal(0.0, self.params.noise_m, shape)
        p = self.params
        dropout = np.clip((self.rho2.reshape(shape) - p.rim_dropout_start)
                          / (1.0 - p.rim_dropout_start), 0.0, 1.0) * p.rim_dropout_max
        keep = self.valid.reshape(shape) & (rng.random(shape) >= dropout)
        return np.where(keep, depth, 0.0).astype(np.float32)

    def render(self, tool, grasp_to_tool, grasp_width, rng):
        """Return (depth image (H, W) float32 m, deformation (H, W) m) for a tool pose."""
        deformation = self.deformation(self.penetration(tool, grasp_to_tool, grasp_width))
        return self.depth_image(deformation, rng), deformation
