"""One control step's decision: when the controller acts, and on which estimate.

The `controller` node and the experiments' in-process harness both call a `StepDecision`
(time passed in, seconds of any monotonic clock), so that what the cell does is what the
experiments measure:

- **Inputs.** `received` takes each input as it arrives, `imprint` the size of each
  imprint cloud. No motion while a needed input (wrench, grasp pose, width, the tactile
  signature for models that read it, the tool pose estimate) is missing or older than
  `max_input_age`; the estimate is excused while the newest imprint, newer than it, is too
  small for a pose: the pose estimator publishes none for it, and none is coming.
- **Blocking** (as on the cell): after a command (`commanded`), nothing until the caller's
  settle detector says the cell is still (`settled`); then a tactile signature that arrived
  after that, and either a tool pose estimate that arrived after that (the observation's
  own: `pose_current`) or an imprint that arrived after that and is too small for a pose
  (the lost imprint: the latest valid estimate stands, not current). **Periodic**: act on
  the latest estimate, current unless the newest imprint, newer than it, is too small.
- **The lost-imprint cap.** While the estimate is not current, the controller's core
  samples no grasp width over the episode's start (bubble_mppi.controller.ControllerParams);
  `lost_imprint_cap` False passes every estimate on as current.
- **Holding at the goal** (bubble_mppi.goal_hold), judged on the estimate acted on.
"""

from dataclasses import dataclass, field
import math

from bubble_mppi.goal_hold import DEFAULT_TOLERANCE_DEG, goal_hold
from bubble_msgs_py.parameters import parameter
from bubble_msgs_py.pose import tool_angle
from bubble_perception.pose_estimation import PoseEstimatorParams
import numpy as np

MODES = ('blocking', 'periodic')
NOT_SENT = 'non-finite action not sent'  # why `core_action` gave none
# the inputs every model needs; models that read the membranes need the tactile signature too
NEEDED = ('wrench', 'grasp_pose', 'width', 'tool_pose')


@dataclass(frozen=True)
class StepSettings:
    """When the controller acts; the fields are the controller node's parameters."""

    mode: str = field(default='blocking', metadata=parameter(
        "'blocking' (one action per settled observation) or 'periodic'", choices=MODES))
    max_input_age: float = field(default=1.0, metadata=parameter(
        'seconds; no motion while an input is older', (0.0, 3600.0)))
    goal_tolerance_deg: float = field(default=DEFAULT_TOLERANCE_DEG, metadata=parameter(
        'pivoting: hold, sending nothing, while the estimated tool angle is within this of '
        'the goal (deg; 0: never hold)', (0.0, 180.0)))
    lost_imprint_cap: bool = field(default=True, metadata=parameter(
        'while the imprint is too small for a pose, act on the latest estimate with no '
        'grasp width over the episode start (False: as if the estimate were current)'))
    min_imprint_points: int = PoseEstimatorParams.min_imprint_points


@dataclass(frozen=True)
class Decision:
    """What to do now.

    `act`: send an action computed from `pose` (T_grasp_tool (4, 4)), with `pose_current`
    for the core; else `reason` says why not ('' while waiting for the cell to settle or
    for its observation, which is the blocking mode's normal course), and `hold` whether
    it is the goal hold.
    """

    act: bool
    reason: str = ''
    hold: bool = False
    pose: np.ndarray = None
    pose_current: bool = True


class StepDecision:
    """The step decision of one controller (see the module).

    Args:
        task: 'pivoting' or 'drawing' (only pivoting holds at its goal).
        settings: `StepSettings`.
        uses_tactile: the model reads the tactile signature, so it is a needed input.
    """

    def __init__(self, task, settings=StepSettings(), uses_tactile=True):
        self.task, self.settings = task, settings
        self.needs_tactile(uses_tactile)
        self.latest, self.arrival = {}, {}  # input -> value, arrival time (s)
        self._lost_at = None  # arrival of the newest imprint if it was too small for a pose
        self._commanded_at = None  # the last command's time; None: act on what there is
        self._settled_at = None  # when the cell settled after that command
        self.holding = None  # why it holds at the goal, or None

    def needs_tactile(self, uses_tactile):
        """Set whether the model reads the tactile signature, so that it is needed."""
        self.needed = NEEDED + (('tactile',) if uses_tactile else ())

    def received(self, key, now, value):
        """Take input `key` (one of `NEEDED`, or 'tactile') arriving at `now` (s)."""
        self.latest[key], self.arrival[key] = value, now

    def imprint(self, now, points):
        """Take an imprint of `points` points arriving at `now` (s)."""
        small = points < self.settings.min_imprint_points
        self._lost_at = now if small else None
        self.arrival['imprint'] = now

    def commanded(self, now):
        """Note a command sent at `now`: in blocking mode, wait for the settled observation."""
        self._commanded_at, self._settled_at = now, None

    @property
    def waiting_to_settle(self):
        """Whether a blocking step waits for the caller to say the cell has settled."""
        return (self.settings.mode == 'blocking' and self._commanded_at is not None
                and self._settled_at is None)

    def settled(self, now):
        """Note that the cell is still since the last command (the caller's settle detector)."""
        if self.waiting_to_settle:
            self._settled_at = now

    def reset(self):
        """Act on the inputs as they are now, not after a command from before (activation)."""
        self._commanded_at, self._settled_at, self.holding = None, None, None

    def _lost_imprint(self, since):
        """Whether the newest imprint, newer than `since` (s), was too small for a pose."""
        return self._lost_at is not None and self._lost_at > since

    def stale(self, now):
        """Return the needed inputs missing or older than `max_input_age` at `now` (s)."""
        limit, stale = self.settings.max_input_age, []
        for key in self.needed:
            age = now - self.arrival.get(key, -math.inf)
            if key == 'tool_pose' and 'tool_pose' in self.arrival and \
                    self._lost_imprint(self.arrival['tool_pose']) and \
                    now - self._lost_at <= limit:
                continue  # no estimate is coming for a lost imprint: see the module
            if age > limit:
                stale.append(key)
        return stale

    def decide(self, now, goal_angle):
        """Return the `Decision` at `now` (s) toward `goal_angle` (rad, pivoting)."""
        stale = self.stale(now)
        if stale:
            return Decision(False, 'stale input: ' + ', '.join(stale))
        pose_at = self.arrival['tool_pose']
        if self.settings.mode == 'blocking' and self._commanded_at is not None:
            if self._settled_at is None:
                return Decision(False)
            since = self._settled_at
            if 'tactile' in self.needed and self.arrival['tactile'] <= since:
                return Decision(False)
            if pose_at > since:
                current = True
            elif self._lost_imprint(since):
                current = False
            else:
                return Decision(False)
        else:
            current = not self._lost_imprint(pose_at)
        pose = self.latest['tool_pose']
        self.holding = goal_hold(self.task, tool_angle(pose), goal_angle,
                                 self.settings.goal_tolerance_deg)
        if self.holding is not None:
            return Decision(False, f'holding, {self.holding}', hold=True, pose=pose)
        return Decision(True, pose=pose,
                        pose_current=current or not self.settings.lost_imprint_cap)


def core_action(core, space, inputs, decision):
    """Return the action (4,) that `core` (MembraneController) sends for an acting `decision`.

    `inputs`: the latest inputs (`StepDecision.latest`). Clamped to the task's action
    `space`; None where it is not finite (it is never sent: `NOT_SENT`).
    """
    action = core.command(inputs.get('tactile'), inputs['wrench'], inputs['grasp_pose'],
                          decision.pose, inputs['width'], pose_current=decision.pose_current)
    if not np.all(np.isfinite(action)):
        return None
    return space.clamp(action)
