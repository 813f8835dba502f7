"""The paper's action spaces (appendix B), in SI units: (grasp width, dy, dz, dphi).

    pivoting: gw in [5, 40] mm, dy in [-40, 40] mm, dz in [-d_env, 20] mm, dphi in [-pi/6, pi/6]
    drawing:  gw in [10, 40] mm, dy in [0, 20] mm, dz in [-5, alpha_impedance] mm,
              dphi in [-pi/36, pi/36]

The paper leaves d_env and alpha_impedance open. Our choices, both parameters:
d_env = 15 mm, the most one pivoting action moves the grasp toward the table (pushing
the tip into the table is what pivots the tool); alpha_impedance = 5 mm, the most one
drawing action lifts the marker, symmetric with the 5 mm it may press.
"""

from dataclasses import dataclass

from bubble_msgs_py.action import ACTION_NAMES
from bubble_msgs_py.contract import ContractError
import numpy as np

# the pivoting start (appendix B.1, B.3): the user feeds the tool at an angle in hand
# within +-FEED_RANGE_DEG, the robot brings it to the table at +-CONTACT_ANGLE_DEG
PIVOTING_FEED_RANGE_DEG = 45.0
PIVOTING_CONTACT_ANGLE_DEG = 45.0
DEFAULT_D_ENV_M = 0.015
DEFAULT_ALPHA_IMPEDANCE_M = 0.005
# The grasp widths explored and commanded: this band (m, m) around the width a collected
# sequence or a controlled episode starts with. A width drawn from the whole action space
# drops the tool in most sequences, and the models know only the widths collected.
GRASP_WIDTH_BAND = (-0.002, 0.003)


@dataclass(frozen=True)
class ActionSpace:
    """A box of actions: `low` and `high` are (4,) arrays (m, m, m, rad)."""

    name: str
    low: np.ndarray
    high: np.ndarray

    @property
    def mean(self):
        """The centre of the box, (4,): the paper's MPPI nominal action."""
        return (self.low + self.high) / 2

    @property
    def span(self):
        """The width of the box per action dimension, (4,)."""
        return self.high - self.low

    def contains(self, action, tol=1e-9):
        """Return True if the action (4,) lies in the box."""
        action = np.asarray(action, dtype=np.float64)
        return bool(np.all(action >= self.low - tol) and np.all(action <= self.high + tol))

    def clamp(self, actions):
        """Return actions (..., 4) clamped into the box; NaN is rejected, not clamped."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape[-1:] != (4,) or not np.all(np.isfinite(actions)):
            raise ContractError(
                f'actions must be finite (..., 4) arrays of {ACTION_NAMES}, got {actions}')
        return np.clip(actions, self.low, self.high)


def pivoting_space(d_env=DEFAULT_D_ENV_M):
    """Return the pivoting action space; `d_env` bounds the move toward the table (m)."""
    return ActionSpace('pivoting', np.array([0.005, -0.040, -d_env, -np.pi / 6]),
                       np.array([0.040, 0.040, 0.020, np.pi / 6]))


def drawing_space(alpha_impedance=DEFAULT_ALPHA_IMPEDANCE_M):
    """Return the drawing action space; `alpha_impedance` bounds the lift per action (m)."""
    return ActionSpace('drawing', np.array([0.010, 0.0, -0.005, -np.pi / 36]),
                       np.array([0.040, 0.020, alpha_impedance, np.pi / 36]))


TASKS = ('pivoting', 'drawing')


def action_space(task, **kwargs):
    """Return the action space of a task of TASKS."""
    spaces = {'pivoting': pivoting_space, 'drawing': drawing_space}
    if task not in spaces:
        raise ContractError(f'unknown task {task!r}; tasks: {sorted(spaces)}')
    return spaces[task](**kwargs)


def width_band_limits(space, start_width, band=GRASP_WIDTH_BAND):
    """Return the (low, high) grasp widths (m) of `band` around `start_width`, in the space.

    Where the band leaves the space, it is cut to the space's width range.
    """
    low = min(max(space.low[0], start_width + band[0]), space.high[0])
    high = max(min(space.high[0], start_width + band[1]), low)
    return low, high
