"""The pseudo-random baseline (appendix A.5): random actions constrained toward the goal.

Rejection sampling from the task's action space: pivoting keeps the actions that push the
grasp toward the table (dz < 0), which is what pivots a tool; drawing keeps those that
turn the marker toward upright (dphi against the current tilt) and move toward the board
when the tip is above it. After `max_tries` rejections the last sample is returned. The
grasp width is drawn in a band around the first measured width, as the controller's (its
`width_band`); `reset` starts a new episode. The tip's height is what the cell can know
(`tip_height`: the estimated pose's lowest model point above the calibrated surface), in
the controller node and in the experiments alike.
"""

from bubble_dynamics.collection import random_action
import numpy as np


def tip_height(surface, grasp_pose, tool_pose, points):
    """Return the estimated height (m) of the tool's lowest point above the surface.

    surface: `bubble_msgs_py.cell_limits.Surface` (base frame); grasp_pose T_base_grasp
    (4, 4); tool_pose T_grasp_tool (4, 4), the estimate; points (P, 3), the tool's model
    in its frame.
    """
    base_tool = np.asarray(grasp_pose, dtype=np.float64) @ np.asarray(tool_pose, np.float64)
    points = np.asarray(points, dtype=np.float64)
    return float(surface.height(points @ base_tool[:3, :3].T + base_tool[:3, 3]).min())


class PseudoRandomPolicy:
    """Constrained random actions for a task ('pivoting' or 'drawing')."""

    def __init__(self, space, task, seed=0, max_tries=1000):
        self.space, self.task, self.max_tries = space, task, max_tries
        self.rng = np.random.default_rng(seed)
        self.start_width = None

    def reset(self):
        """Start a new episode: the next measured width anchors the width band."""
        self.start_width = None

    def accepts(self, action, tool_angle=0.0, tip_height=0.0):
        """Return True if an action (4,) meets the task's constraint."""
        if self.task == 'pivoting':
            return action[2] < 0.0
        turns_upright = action[3] * tool_angle <= 0.0
        return turns_upright and (tip_height <= 0.0 or action[2] < 0.0)

    def act(self, width, tool_angle=0.0, tip_height=0.0):
        """Return an action (4,) for a measured width (m).

        tool_angle (rad) and tip_height (m) are the drawing constraint's inputs.
        """
        if self.start_width is None:
            self.start_width = float(width)
        for _ in range(self.max_tries):
            action = random_action(self.space, self.rng, self.start_width)
            if self.accepts(action, tool_angle, tip_height):
                break
        return action
