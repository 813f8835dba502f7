"""The infrared image of a membrane's printed dot pattern, for sensor evaluation (A.1).

Dots are printed on the membrane on a regular grid of its undeformed surface. The camera's
own illumination lights the membrane (brightness falls with depth squared) and the dots
show dark. When the membrane deforms, each dot moves with it: toward the camera by the
local deformation, and sideways toward the indenter as the membrane stretches around it.
"""

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class DotPattern:
    """Dot layout and appearance."""

    spacing_px: int = 12            # grid spacing in the undeformed image
    radius_px: float = 2.5          # dot radius
    stretch_px_per_m: float = 6000.0  # sideways dot motion per unit deformation gradient
    brightness: float = 30000.0     # membrane intensity at the reference depth
    reference_depth_m: float = 0.1
    dot_darkness: float = 0.85      # fraction of light a dot absorbs
    noise: float = 300.0            # intensity noise, 1 sigma


class MembraneIR:
    """Renders the mono16 dot-pattern image of one membrane camera."""

    def __init__(self, camera, pattern=DotPattern()):
        self.camera, self.pattern = camera, pattern
        height, width = camera.intrinsics.height, camera.intrinsics.width
        s = pattern.spacing_px
        v, u = np.mgrid[s // 2:height:s, s // 2:width:s]
        valid = camera.valid.reshape(height, width)[v, u]
        self.dots = np.stack([u[valid], v[valid]], -1).astype(float)  # (N, 2) px

    def dot_positions(self, deformation):
        """Return (N, 2) image positions (px) of the dots on a deformed membrane."""
        gy, gx = np.gradient(deformation)
        u, v = self.dots[:, 0].astype(int), self.dots[:, 1].astype(int)
        shift = np.stack([gx[v, u], gy[v, u]], -1) * self.pattern.stretch_px_per_m
        return self.dots + shift

    def render(self, depth, deformation, rng):
        """Return the mono16 image (H, W) uint16 for a depth image and its deformation."""
        p = self.pattern
        valid = depth > 0
        safe = np.where(valid, depth, p.reference_depth_m)
        light = p.brightness * (p.reference_depth_m / safe) ** 2
        mask = np.zeros(depth.shape, np.float32)
        shift_bits = 4
        scale = 1 << shift_bits
        for x, y in self.dot_positions(deformation):
            cv2.circle(mask, (int(round(x * scale)), int(round(y * scale))),
                       int(round(p.radius_px * scale)), 1.0, -1, cv2.LINE_AA, shift_bits)
        image = light * (1.0 - p.dot_darkness * mask) + rng.normal(0.0, p.noise, depth.shape)
        image = np.where(valid, image, 0.0)
        return np.clip(image, 0, np.iinfo(np.uint16).max).astype(np.uint16)
