"""When the controller holds at its goal: the pivoting tool's estimated angle within a tolerance.

MPPI has no notion of done: each step it sends the best of its samples, and at the goal
that is still a move, so a controller left running turns the tool on past the goal. The
B.3 protocol ends an execution at success (bubble_mppi.evaluation); on the cell the
controller node holds instead while the live estimate is within the tolerance, and acts
again if the tool leaves it. Drawing has no end state short of its line, so it never holds.
"""

import math

from bubble_mppi.evaluation import SUCCESS_DEG

DEFAULT_TOLERANCE_DEG = SUCCESS_DEG


def goal_hold(task, estimated_angle, goal_angle, tolerance_deg=DEFAULT_TOLERANCE_DEG):
    """Return why to hold (one line) if the tool is at the goal, else None.

    estimated_angle, goal_angle: the tool's angle in hand (rad); tolerance_deg: 0 never holds.
    """
    if task != 'pivoting' or tolerance_deg <= 0:
        return None
    error = math.degrees(math.remainder(estimated_angle - goal_angle, 2 * math.pi))
    if abs(error) > tolerance_deg:
        return None
    return (f'at goal: estimated angle {math.degrees(estimated_angle):.1f} deg, within '
            f'{tolerance_deg:g} deg of the goal {math.degrees(goal_angle):.1f} deg')
