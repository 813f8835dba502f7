"""When the cell has settled after a command, from the streams of its state.

The controller, the collector and `calibrate_surface` each wait for it before they read
an observation. No ROS.
"""

from collections import deque
import math

import numpy as np


class SettleDetector:
    """Decides that the cell has settled from the streams of grasp pose, width and wrench.

    Settled: over the last `window_s` of stamps (at least `min_samples`), the means of the
    window's first and second halves agree within the tolerances (m, rad, N), which
    ignores sensor noise but not drift.
    """

    def __init__(self, window_s=0.3, position_tol=2e-4, angle_tol=math.radians(0.2),
                 width_tol=1e-4, force_tol=0.2, min_samples=6):
        self.window_ns = int(window_s * 1e9)
        self.tolerance = np.array([position_tol] * 3 + [angle_tol] + [width_tol]
                                  + [force_tol] * 3)
        self.min_samples = min_samples
        self.samples = deque()
        self._state = {}  # the latest grasp pose and width, for `received`

    def received(self, key, stamp_ns, value):
        """Take one state input as it arrives: 'grasp_pose', 'width' or 'wrench'.

        Each wrench adds a sample at `stamp_ns` with the latest grasp pose and width, once
        both have come; other keys are ignored, so a node may pass every input it takes.
        """
        if key in ('grasp_pose', 'width'):
            self._state[key] = value
        elif key == 'wrench' and len(self._state) == 2:
            self.add(stamp_ns, self._state['grasp_pose'], self._state['width'], value)

    def add(self, stamp_ns, grasp_pose, width, wrench):
        """Add one sample: T_base_grasp (4, 4), width (m), wrench (6,)."""
        angle = math.atan2(grasp_pose[2, 1], grasp_pose[1, 1])
        self.samples.append((stamp_ns, np.concatenate(
            [grasp_pose[:3, 3], [angle, width], wrench[:3]])))
        while self.samples and self.samples[0][0] < stamp_ns - 4 * self.window_ns:
            self.samples.popleft()

    def settled_since(self, since_ns):
        """Return True if the samples stamped after `since_ns` show a settled cell."""
        if not self.samples:
            return False
        newest = self.samples[-1][0]
        start = max(since_ns, newest - self.window_ns)
        window = [v for t, v in self.samples if t >= start]
        if len(window) < self.min_samples or newest - start < self.window_ns * 0.9:
            return False
        half = len(window) // 2
        first, second = np.mean(window[:half], axis=0), np.mean(window[half:], axis=0)
        return bool(np.all(np.abs(first - second) <= self.tolerance))
