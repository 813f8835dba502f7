"""The paper's pivoting evaluation (appendix B.3) as pure logic: start, goal, stop, score.

The user feeds the tool within [-45, 45] degrees (its angle in hand), a goal angle is drawn
uniformly in [-150, 150] degrees, the robot turns the grasp so that the tool meets the
surface at +-45 degrees (the sign of the rotation toward the goal: pushing then pivots the
tool that way in hand), then the controller has at most 10 actions. Success: within 4
degrees of the goal. Failure: the tool slips out of the grasp, or overshoots the goal
(passes it by more than the tolerance). Score: |goal - achieved| in degrees, with the last
stable angle when the tool was lost.
"""

from dataclasses import dataclass
import math

from bubble_msgs_py.action_space import (PIVOTING_CONTACT_ANGLE_DEG as CONTACT_DEG,
                                         PIVOTING_FEED_RANGE_DEG as FEED_DEG)
import numpy as np

GOAL_RANGE_DEG = 150.0
SUCCESS_DEG = 4.0
MAX_ACTIONS = 10


@dataclass
class PivotingTrial:
    """One execution's set-up (deg): the feed angle in hand and the goal."""

    feed_deg: float
    goal_deg: float

    @property
    def start_deg(self):
        """The tool's angle in hand at the start: the feed angle."""
        return self.feed_deg

    @property
    def grasp_deg(self):
        """The grasp's rotation that puts the tool at +-45 degrees to the surface."""
        return math.copysign(CONTACT_DEG, self.goal_deg - self.feed_deg) - self.feed_deg


def pivoting_trials(count, seed):
    """Return `count` seeded `PivotingTrial`s."""
    rng = np.random.default_rng(seed)
    return [PivotingTrial(float(rng.uniform(-FEED_DEG, FEED_DEG)),
                          float(rng.uniform(-GOAL_RANGE_DEG, GOAL_RANGE_DEG)))
            for _ in range(count)]


def pivoting_outcome(start_deg, goal_deg, angle_deg, in_grasp):
    """Return 'success', 'failure' or None (go on) after an action.

    Overshoot: the angle has passed the goal, coming from the start, by more than the
    success tolerance.
    """
    if not in_grasp:
        return 'failure'
    if abs(angle_deg - goal_deg) <= SUCCESS_DEG:
        return 'success'
    direction = math.copysign(1.0, goal_deg - start_deg)
    if (angle_deg - goal_deg) * direction > SUCCESS_DEG:
        return 'failure'
    return None


def pivoting_score(goal_deg, achieved_deg):
    """Return the paper's score |goal - achieved| (deg), in [0, 180]."""
    difference = abs(goal_deg - achieved_deg) % 360.0
    return min(difference, 360.0 - difference)
