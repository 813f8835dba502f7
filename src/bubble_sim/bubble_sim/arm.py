"""Stand-ins for the impedance-controlled arm's motion and the gripper's fingers.

The arm moves its commanded grasp pose (y, z, phi) to each new goal along a minimum-jerk
profile, at bounded speed, and then holds it; the impedance (the compliance in
`in_hand`) lets the actual pose deviate under load. Under an absolute target (the
equilibrium a driver is given, streamed at its own rate) the arm instead tracks the latest
target at the same speed limits: restarting a minimum-jerk motion at every message of a
stream would crawl. The gripper moves its width at a bounded speed.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotionLimits:
    """Speeds of arm and gripper (m/s, rad/s) and the shortest motion (s)."""

    linear_speed: float = 0.05
    angular_speed: float = 0.5
    gripper_speed: float = 0.03
    min_duration: float = 0.3


def min_jerk(fraction):
    """Return the minimum-jerk position profile at `fraction` of the motion, in [0, 1]."""
    s = np.clip(fraction, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


class ArmMotion:
    """Interpolates the commanded grasp pose (y, z, phi) from start to goal."""

    def __init__(self, pose, limits=MotionLimits()):
        self.limits = limits
        self.start = self.goal = np.asarray(pose, dtype=np.float64).copy()
        self.duration, self.elapsed = 0.0, 0.0

    def move_to(self, goal):
        """Start a motion from the current commanded pose to `goal` (3,)."""
        self.start = self.pose
        self.goal = np.asarray(goal, dtype=np.float64).copy()
        delta = self.goal - self.start
        # A minimum-jerk motion peaks at 1.875 times its mean speed.
        self.duration = max(self.limits.min_duration,
                            np.linalg.norm(delta[:2]) / self.limits.linear_speed * 1.875,
                            abs(delta[2]) / self.limits.angular_speed * 1.875)
        self.elapsed = 0.0

    @property
    def pose(self):
        """The commanded grasp pose now, (3,)."""
        if self.duration <= 0:
            return self.goal.copy()
        return self.start + (self.goal - self.start) * min_jerk(self.elapsed / self.duration)

    @property
    def done(self):
        """True once the motion has reached its goal."""
        return self.elapsed >= self.duration

    def advance(self, dt):
        """Advance time by `dt` seconds; return the commanded pose (3,)."""
        self.elapsed = min(self.elapsed + dt, self.duration)
        return self.pose


class ArmTracker:
    """Moves the commanded grasp pose (y, z, phi) straight toward the latest goal.

    The interface of `ArmMotion`; each goal replaces the last without restarting anything,
    and the pose approaches it at the limits' linear and angular speeds (the peak speeds of
    `ArmMotion`'s profiles).
    """

    def __init__(self, pose, limits=MotionLimits()):
        self.limits = limits
        self._pose = np.asarray(pose, dtype=np.float64).copy()
        self.goal = self._pose.copy()

    def move_to(self, goal):
        """Make `goal` (3,) the pose to approach from wherever the arm is now."""
        self.goal = np.asarray(goal, dtype=np.float64).copy()

    @property
    def pose(self):
        """The commanded grasp pose now, (3,)."""
        return self._pose.copy()

    @property
    def done(self):
        """True once the pose has reached the goal."""
        return bool(np.array_equal(self._pose, self.goal))

    def advance(self, dt):
        """Advance time by `dt` seconds; return the commanded pose (3,)."""
        delta = self.goal - self._pose
        distance = np.linalg.norm(delta[:2])
        reach = self.limits.linear_speed * dt
        if distance <= reach:
            self._pose[:2] = self.goal[:2]
        else:
            self._pose[:2] += delta[:2] * (reach / distance)
        turn = self.limits.angular_speed * dt
        self._pose[2] = self.goal[2] if abs(delta[2]) <= turn else (
            self._pose[2] + np.sign(delta[2]) * turn)
        return self.pose


class Gripper:
    """Moves the grasp width toward its command at bounded speed."""

    def __init__(self, width, limits=MotionLimits()):
        self.width = self.command = float(width)
        self.limits = limits

    @property
    def done(self):
        return abs(self.width - self.command) < 1e-9

    def advance(self, dt):
        """Advance time by `dt` seconds; return the width (m)."""
        step = self.limits.gripper_speed * dt
        self.width += float(np.clip(self.command - self.width, -step, step))
        return self.width
