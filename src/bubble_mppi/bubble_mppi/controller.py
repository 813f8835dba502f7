"""One control step of the paper (appendix A.4): MPPI through a model and the observation.

For every sample and step: dynamics model -> decoded tactile maps -> upsampled imprint
(bubble_perception.predicted) -> batched ICP in `fast` mode (all N x T states in one
batch) -> contact projection -> tool poses -> task cost. Models that predict the tool
pose directly (object_pose, jacobian) skip the observation.

The observation of a predicted map is coarser than the live one (25x20 upsampled, against
the full-resolution deformation), and its pose is a few degrees off the live estimate. So
the current state goes through the same path in the same batch (its observed 25x20 map
upsampled, imprinted, ICP), and the rotation that takes its pose to the live estimate
corrects every predicted pose: the cost sees the predicted change from the live estimate
rather than the path's offset.

With `ControllerParams.predicted_pose` 'readout' (ours), a membrane or linear model's
predicted states skip ICP too (the Fixed Model keeps it: its membranes do not move). Their
tool angles in hand come from the model's pose readout (bubble_dynamics.models.PoseReadout)
of the predicted embedding and wrench: its turn from the readout of the current observed
state (`read_turn`, within +-90 degrees: the readout gives the tool's axis) turns the live
estimate about the grasp axis, and the tool keeps its place in hand. A predicted map whose
imprint is too small for ICP is still charged NO_IMPRINT_COST.

With `ControllerParams.turn_gain`, every predicted pivoting turn (the predicted angle in
hand less the live estimate's) is scaled by the episode's turn gain (bubble_mppi.turn_gain),
learnt from the turns that followed the actions sent so far.

The grasp pose follows the robot action model inside every model (plus the learned
correction of a model whose correction was trained, bubble_dynamics.models). Stage timings
are kept as the paper's table 4 reports them: dynamics queries, pose estimation, cost,
total.
"""

import dataclasses
from dataclasses import dataclass, field
import math
import time

from bubble_dynamics.models import READOUT_KINDS, State
from bubble_dynamics.poses import tool_angles
from bubble_mppi.costs import PivotingGoal
from bubble_mppi.mppi import MPPI
from bubble_mppi.turn_gain import TurnGain
from bubble_msgs_py.action_space import GRASP_WIDTH_BAND, width_band_limits
from bubble_msgs_py.parameters import parameter, SEED_RANGE
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.se3 import invert_transform
from bubble_perception.device import resolve_device
from bubble_perception.icp import IcpParams
from bubble_perception.pose_estimation import (MODES as ICP_MODES, PoseEstimator,
                                               PoseEstimatorParams)
from bubble_perception.predicted import PREDICTED_IMPRINT, PredictedObservation
from bubble_perception.se3_torch import matrix_to_pose6, pose6_to_matrix, rotation_x
import numpy as np
import torch

# the cost of a predicted state whose membranes show no imprint: its pose is unknown, so
# it ranks below every state with one (1 m^2 of equation 1 is far beyond any real error)
NO_IMPRINT_COST = 1.0
PREDICTED_POSES = ('icp', 'readout')
WIDTH_NOMINALS = ('middle', 'start')
CONTROLLER_ICP_POINTS = 128
PAPER_SIGMA_FRACTION = 0.3  # table 3's noise sigma, 30 % of each action's range
STAGES = ('dynamics_s', 'pose_estimation_s', 'cost_s')  # the paper's table 4, but the total


@dataclass(frozen=True)
class ControllerParams:
    """MPPI and observation settings (table 3 defaults, but lambda and sigma).

    `lambda_`: the paper's 0.01 is for its cost's units; ours are m^2 (equation 1) and the
    costs of one step's samples differ by about 1e-4, so at 0.01 every sample weighs the
    same and the update is the mean of the noise; 1e-4 weighs them apart (docs/design.md,
    temperature).

    `sigma_fraction`: the paper's 30 % (`PAPER_SIGMA_FRACTION`) makes steps that overshoot
    the pivoting goal: with the tool kept pressed on the table (bubble_mppi.costs) one
    action turns it further than the models predict. At 10 % every method overshoots in a
    few runs instead of a third or more of them; `make results` tables both.

    `width_band` (m, m), our choice: the grasp widths sampled are the episode's first
    measured width plus this band (the band the collector explored around each sequence's
    start, so the one the models know), its middle is the nominal width and its span sets
    the width's noise. Anchoring at the start, not at each measured width, keeps the grip
    from drifting open by half a millimetre per action; the paper's 5-40 mm range,
    centred at 22.5 mm, would open the gripper off most of our tools. None: the paper's.

    `map_imprint_floor` (m, ours): the deformation an imprint's point of a map (predicted,
    or the current observation's, see the module) must reach. The paper takes the live
    imprint's 3 mm, at full resolution; but the maps are the deformation average-pooled to
    25x20 (A.5 D), which spreads a thin tool's imprint over its blocks: at the drawing
    grasp the maps of the thinner tools peak under 3 mm while their live imprints pass it,
    and then no sample's state has an imprint, or a random few do and outrank the rest by
    NO_IMPRINT_COST. Ours is half the live floor (`PREDICTED_IMPRINT`).

    `width_nominal` (ours): the nominal grasp width, where MPPI's sampling starts and where
    it settles when the costs are flat: the width band's 'middle' (0.5 mm over the start)
    or the episode's 'start' width itself, which keeps a thin tool's imprint at the size
    it was fed with.

    While the tool pose estimate is not the current observation's (`command`'s
    `pose_current`: its imprint too small for a pose, so the latest valid estimate stands),
    no grasp width over the episode's start width is sampled (ours): a grip that has opened
    off a thin tool's imprint no longer sees the tool turn, and opening it further loses the
    tool; closed back to the start, the imprint, and with it the estimate, returns.

    `turn_gain` (ours): scale each predicted pivoting turn by the episode's turn gain
    (bubble_mppi.turn_gain), for every method.

    `predicted_pose` (ours): see the module docstring; 'readout' needs a membrane or linear
    checkpoint with a trained pose readout.

    `wrench_offset` (ours): every predicted wrench less the model's offset at the current
    state, its prediction for the null action (the measured width, no motion) less the
    measured wrench, so that the cost, the contact projection and the readout see the
    predicted change from the measurement (as the predicted poses do, see the module)
    rather than the model's offset, which on an unseen tool can be several newtons. Models
    that keep the wrench (fixed, jacobian) have none.

    `iterations` (ours; the paper's is 1): rounds of sampling and update per action, each
    around the nominal sequence the one before moved, so one action can go further than
    one round of 10 % noise reaches.

    The fields but `width_band` are the controller node's ROS parameters of the same
    names (`lambda_`: `lambda`), with these defaults.
    """

    num_samples: int = field(default=100, metadata=parameter('MPPI samples N', (1, 100_000)))
    horizon: int = field(default=2, metadata=parameter('MPPI horizon T', (1, 1000)))
    lambda_: float = field(default=1e-4, metadata=parameter(
        'MPPI temperature (the paper: 0.01, for other cost units)', (1e-12, 1e6),
        name='lambda'))
    sigma_fraction: float = field(default=0.1, metadata=parameter(
        'sampling noise sigma as a fraction of each action range', (0.0, 1.0)))
    iterations: int = field(default=1, metadata=parameter(
        'MPPI rounds of sampling per action (1: the paper)', (1, 100)))
    map_imprint_floor: float = field(
        default=PREDICTED_IMPRINT.min_deformation, metadata=parameter(
            "least deformation (m) of a map's imprint point (the paper's: 0.003, the live "
            "imprint's)",
            (0.0, 0.05)))
    width_nominal: str = field(default='middle', metadata=parameter(
        "the nominal grasp width: the width band's 'middle' or the episode's 'start' width",
        choices=WIDTH_NOMINALS))
    turn_gain: bool = field(default=False, metadata=parameter(
        "pivoting: scale each predicted turn by the episode's observed / predicted turns"))
    wrench_offset: bool = field(default=True, metadata=parameter(
        "predicted wrenches less the model's offset from the measured one at a null action"))
    predicted_pose: str = field(default='icp', metadata=parameter(
        "membrane and linear models: a predicted state's tool pose by 'icp' on its decoded "
        "maps (the paper) or by the model's pose 'readout'", choices=PREDICTED_POSES))
    icp_mode: str = field(default='fast', metadata=parameter(
        "'fast' or 'exact' correspondences for predicted states", choices=ICP_MODES))
    icp_iterations: int = field(default=IcpParams.iterations, metadata=parameter(
        'ICP iterations for predicted states', (1, 1000)))
    icp_min_axis_ratio: float = field(default=IcpParams.min_axis_ratio, metadata=parameter(
        "predicted states' ICP: an imprint whose variances differ by less than this ratio "
        "starts at the live estimate's axis, not its own main axis (0: never, the paper)",
        (0.0, 1000.0)))
    seed: int = field(default=0, metadata=parameter('seeds the MPPI sampling', SEED_RANGE))
    width_band: tuple = GRASP_WIDTH_BAND


@dataclass
class StepContext:
    """What one command's rollouts take of its observation, and what they leave.

    tool: T_grasp_tool (4, 4) the live estimate; width: (1,) m the measured grasp width
    (both on the device, copied before the rollouts queue work: a copy from the host inside
    them would wait for what is queued); gain: the step's turn gain (a host float);
    timings: the stage timings (s) the rollouts add to; first_angles: (N,) the last round's
    predicted tool angles one action ahead, set by the rollouts.
    """

    tool: torch.Tensor
    width: torch.Tensor
    gain: float = 1.0
    timings: dict = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    first_angles: torch.Tensor = None


@dataclass
class Rollouts:
    """The `state` MPPI passes through to the rollout cost: the observation and its context."""

    current: State
    context: StepContext


def reads_out(model, params):
    """Return whether `params` (ControllerParams) read `model`'s predicted poses out.

    Only models that predict membrane embeddings do: the Fixed Model's membranes do not
    move, so its turn is the contact projection's and it keeps ICP.
    """
    return params.predicted_pose == 'readout' and model.kind in READOUT_KINDS


def _wrapped(angle):
    """Return angles (rad, tensor) wrapped into [-pi, pi)."""
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


def repeat_state(state, count):
    """Return a batch-1 `State` repeated for `count` samples."""
    values = {name: (value.expand(count, *value.shape[1:]) if value is not None else None)
              for name, value in vars(state).items()}
    return State(**values)


class MembraneController:
    """The controller's core for one tool, one model and one goal.

    Args:
        model: a bubble_dynamics model (eval mode).
        tool_points: (P, 3) the tool model, tool frame (m).
        space: the task's ActionSpace (bubble_msgs_py.action_space).
        goal: a costs.PivotingGoal or costs.DrawingGoal.
        signature: the live MembraneSignature with its reference (tactile models only).
        task_frame: T_base_task (4, 4) (`bubble_msgs_py.cell_limits.task_frame`; None: the
            base frame), the frame the core works in: the models take the grasp pose in it,
            as they were trained, and the goal's surface is moved into it.
    """

    def __init__(self, model, tool_points, space, goal, signature=None,
                 params=ControllerParams(), device='cpu', cache_dir=None, task_frame=None):
        # the base frame itself (at the origin of a cell): nothing to move
        at_base = task_frame is None or np.allclose(task_frame, np.eye(4), atol=1e-12)
        self.task_from_base = None if at_base else invert_transform(task_frame)
        self.model, self.goal, self.params = model, self._in_task_frame(goal), params
        self.device = device = resolve_device(device)
        self.points = torch.as_tensor(np.asarray(tool_points), dtype=torch.float32,
                                      device=self.device)
        self.estimator = None
        self.observation = None
        self.reads_out = False  # predicted poses by the model's pose readout
        if model.uses_tactile:
            if signature is None:
                raise ValueError(f'the {model.kind} model needs the membrane signature')
            self.reads_out = reads_out(model, params)
            if self.reads_out and model.readout is None:
                raise ValueError(f"predicted_pose 'readout': this {model.kind} checkpoint has "
                                 'no trained pose readout (train it with `train`), or use '
                                 "'icp'")
            self.observation = PredictedObservation(
                signature, dataclasses.replace(PREDICTED_IMPRINT,
                                               min_deformation=params.map_imprint_floor),
                device=device)
            # no random start for predicted states: with it, the ICP's spread (rotation
            # about the grasp axis is weakly observable) would outweigh the differences
            # between the samples' predictions that the cost must rank; the contact
            # projection onto the goal's surface, the table or board of the costs
            point, normal = self.goal.surface.as_tuples()
            self.estimator = PoseEstimator(
                tool_points, PoseEstimatorParams(
                    mode=params.icp_mode, icp=IcpParams(
                        iterations=params.icp_iterations, max_points=CONTROLLER_ICP_POINTS,
                        init_max_angle=0.0, min_axis_ratio=params.icp_min_axis_ratio),
                    plane_point=point, plane_normal=normal),
                cache_dir=cache_dir, device=device, seed=params.seed)
        with torch.no_grad():
            subsample = self.points[torch.randperm(
                len(self.points), generator=torch.Generator().manual_seed(0))[:512]]
            z = model.embed_objects(subsample[None])
        self.z = z
        self.mppi = MPPI(None, None, space.low, space.high,
                         params.sigma_fraction * space.span, params.num_samples,
                         params.horizon, params.lambda_, seed=params.seed, device=device,
                         trajectory_cost=self._rollout_cost, iterations=params.iterations)
        self.space = space
        self.timings = {}
        self.state = None  # the model's State of the last commanded observation
        # the last command's `StepContext`, for callers that go on from its observation
        self.context = StepContext(torch.eye(4, device=self.device),
                                   torch.zeros(1, device=self.device))
        self.start_width = None  # m, the anchor of the width band
        self._width_capped = False  # the band cut at the start width: the imprint lost
        self.predicted_angle = None  # rad, the prediction behind the action sent
        self.turn_gain = TurnGain()
        self._last_turn = None  # (estimated, predicted) angles (rad) of the last action

    def _in_task_frame(self, goal):
        """Return `goal` with its surface in the task frame (the goal itself in the base's)."""
        if self.task_from_base is None:
            return goal
        return dataclasses.replace(goal, surface=goal.surface.moved(self.task_from_base))

    def observe(self, tactile, wrench, grasp_pose, tool_pose):
        """Return the model's batch-1 `State` from one observation (numpy or torch).

        tactile (2, 20, 25) m; wrench (6,); grasp_pose T_base_grasp (4, 4), taken into the
        task frame; tool_pose T_grasp_tool (4, 4), the latest estimate.
        """
        as_tensor = lambda v: torch.as_tensor(np.asarray(v), dtype=torch.float32,  # noqa
                                              device=self.device)[None]
        if self.task_from_base is not None:
            grasp_pose = self.task_from_base @ np.asarray(grasp_pose, dtype=np.float64)
        grasp = matrix_to_pose6(as_tensor(grasp_pose))
        tool = matrix_to_pose6(as_tensor(tool_pose))
        tactile = as_tensor(tactile) if tactile is not None else None
        with torch.no_grad():
            return self.model.observe(tactile, as_tensor(wrench), grasp, tool)

    def set_goal(self, goal):
        """Start a new episode toward `goal`: the nominal sequence and the width band restart.

        Cheaper than a new controller (the closest-point field, the predicted-observation
        grids and the tool embedding stay), and it keeps the process from growing: a
        rebuilt controller leaves native memory behind that the process does not get back.
        """
        self.goal = self._in_task_frame(goal)
        self.mppi.reset()
        self.start_width = None
        self.turn_gain.reset()
        self._last_turn = None

    def reset_plan(self):
        """Drop the nominal sequence planned from past observations; the width band stays."""
        self.mppi.reset()
        self._last_turn = None  # the cell may have moved since: no turn to learn from

    def anchor_width(self, width):
        """Anchor the width band (`ControllerParams.width_band`) at `width` (m)."""
        self.start_width = float(width)
        self._width_capped = False
        self._set_width_band(self.start_width)

    def _cap_width(self, capped):
        """Cut the width band at the start width while `capped` (see ControllerParams)."""
        if capped != self._width_capped and self.start_width is not None:
            self._width_capped = capped
            self._set_width_band(self.start_width)

    def _set_width_band(self, width):
        """Sample grasp widths around the measured one (see ControllerParams.width_band)."""
        band = self.params.width_band
        if band is None or width is None:
            return
        low, high = width_band_limits(self.space, width, band)
        if self._width_capped:
            high = max(low, min(width, high))
        # the band's own middle, cut into the space: where the space cuts the band off
        # (the drawing space's 10 mm floor under a thin tool's start), the cut band's
        # middle would open the grip further than the band says
        offset = sum(band) / 2 if self.params.width_nominal == 'middle' else 0.0
        self.mppi.set_bounds(0, low, high, min(max(width + offset, low), high),
                             self.params.sigma_fraction * (high - low))

    def command(self, tactile, wrench, grasp_pose, tool_pose, width=None, pose_current=True):
        """Return the action (4,) numpy for one observation; timings in `self.timings`.

        The observation's batch-1 `State` is kept in `self.state`, and in
        `self.predicted_angle` (rad) the tool angle in hand that the model predicts after
        the action: the circular mean of the last round's samples' predictions one action
        ahead, with their MPPI weights (the action sent is their weighted mean), so that
        a predicted turn can be set against the cell's. It is the model's own prediction,
        before any turn gain.

        `width` (m): the measured grasp width; the first one anchors
        `ControllerParams.width_band`. `pose_current` False: `tool_pose` is an earlier
        observation's, this one's imprint too small for a pose; the band is then cut at the
        start width (see ControllerParams).
        """
        start = time.perf_counter()
        if self.start_width is None and width is not None:
            self.anchor_width(width)
        self._cap_width(not pose_current)
        measured = float(width) if width is not None else self.start_width or 0.0
        estimated = float(tool_angle(tool_pose))
        context = StepContext(
            torch.as_tensor(np.asarray(tool_pose), dtype=torch.float32, device=self.device),
            torch.tensor([measured], device=self.device), self._learn_turn_gain(estimated))
        with torch.no_grad():
            state = self.observe(tactile, wrench, grasp_pose, tool_pose)
            action = self.mppi.command(Rollouts(state, context))
            self.predicted_angle = self._weighted_angle(context.first_angles,
                                                        self.mppi.last['weights'])
        self._last_turn = (estimated, self.predicted_angle)
        self.state, self.context = state, context  # for callers that go on from them
        self.timings = {**context.timings, 'total_s': time.perf_counter() - start}
        return action.cpu().numpy().astype(np.float64)

    def rollout_cost(self, state, actions, context=None):
        """Return the costs (N,) of action sequences (N, T, 4) from the batch-1 `State` `state`.

        As MPPI costs them in `command`; `context` the observation's `StepContext`, the
        last command's if None.
        """
        return self._rollout_cost(Rollouts(state, context or self.context), actions)

    def _rollout_cost(self, rollouts, actions):
        """Return the costs (N,) of action sequences (N, T, 4), all N x T states at once.

        `rollouts`: the `Rollouts` of this command (MPPI passes them through as its state).
        """
        count, horizon = actions.shape[:2]
        start = time.perf_counter()
        current, context = rollouts.current, rollouts.context
        state = repeat_state(current, count)
        z = self.z.expand(count, -1) if self.z is not None else None
        states = []
        for t in range(horizon):  # T steps, each one batch of N
            state = self.model.step(state, z, actions[:, t])
            states.append(state)
        grasp = pose6_to_matrix(torch.cat([s.grasp_pose for s in states]))
        wrench = self.rollout_wrench(torch.cat([s.wrench for s in states]), current, context)
        dynamics_done = time.perf_counter()
        penalty = torch.zeros(count * horizon, device=self.device)
        if self.observation is not None:
            observe = self._read_predicted if self.reads_out else self._observe_predicted
            tool, valid = observe(current, context, states, actions, wrench, grasp)
            penalty = torch.where(valid, penalty, torch.full_like(penalty, NO_IMPRINT_COST))
        else:
            tool = pose6_to_matrix(torch.cat([s.tool_pose for s in states]))
        first = tool[:count]  # step-major: one action ahead
        context.first_angles = tool_angles(first)
        if context.gain != 1.0:  # a host float: no wait for the rollouts
            turn = _wrapped(tool_angles(tool) - tool_angles(context.tool))
            tool[:, :3, :3] = rotation_x((context.gain - 1.0) * turn) @ tool[:, :3, :3]
        estimated = time.perf_counter()
        cost = self.goal.cost(tool, wrench, grasp, context.tool, self.points) + penalty
        cost = cost.view(horizon, count).sum(0)
        done = time.perf_counter()
        context.timings['dynamics_s'] += dynamics_done - start
        context.timings['pose_estimation_s'] += estimated - dynamics_done
        context.timings['cost_s'] += done - estimated
        return cost

    def rollout_wrench(self, wrench, current, context=None):
        """Return predicted wrenches (B, 6) as the rollout scores them.

        Less the model's offset at the batch-1 `State` `current` where `wrench_offset` is on
        (see ControllerParams.wrench_offset).
        """
        if not self.params.wrench_offset:
            return wrench
        return wrench - self.wrench_offset(current, context)

    def wrench_offset(self, current, context=None):
        """Return (1, 6) the model's wrench offset at the batch-1 `State` `current`.

        Its predicted wrench after the null action (the measured width of `context`, a
        `StepContext`, the last command's if None; no motion) less the measured wrench
        (see ControllerParams.wrench_offset).
        """
        null = torch.zeros(1, 4, device=self.device)
        null[0, 0] = (context or self.context).width[0]
        return self.model.step(current, self.z, null).wrench - current.wrench

    def _learn_turn_gain(self, estimated):
        """Return this step's turn gain, after learning from the last action's turn."""
        if not self.params.turn_gain or not isinstance(self.goal, PivotingGoal):
            return 1.0
        if self._last_turn is not None:
            before, predicted = self._last_turn
            self.turn_gain.update(math.remainder(predicted - before, 2 * math.pi),
                                  math.remainder(estimated - before, 2 * math.pi))
        return self.turn_gain.gain

    @staticmethod
    def _weighted_angle(angles, weights):
        """Return the circular mean (rad) of `angles` (N,) with `weights` (N,); NaN if none."""
        weights = torch.nan_to_num(weights) * torch.isfinite(angles)
        angles = torch.nan_to_num(angles)
        if not float(weights.sum()) > 0.0:
            return float('nan')
        return float(torch.atan2((weights * angles.sin()).sum(), (weights * angles.cos()).sum()))

    def _read_predicted(self, current, context, states, actions, wrench, grasp=None):
        """Return tool poses (N*T, 4, 4) and validity (N*T,) of predicted states by readout.

        The turn from the current state's readout to each predicted state's, applied to
        the live estimate about the grasp axis; valid where the decoded map's imprint has
        as many points as the pose estimator needs. `grasp` is unused: the arguments are
        `_observe_predicted`'s, so that the rollout calls either.
        """
        embedding = torch.cat([s.embedding for s in states])
        predicted = State(wrench, None, embedding)
        z = self.z.expand(len(embedding), -1)
        turn = self.model.read_turn(current, self.z, predicted, z)
        tool = context.tool.expand(len(embedding), 4, 4).clone()
        tool[:, :3, :3] = rotation_x(turn) @ tool[:, :3, :3]
        widths = actions[:, :, 0].T.reshape(-1)  # step-major, as the states
        imprint = self.observation.imprint(self.model.decode(predicted), widths)
        return tool, self.estimator.enough_imprint(imprint.mask)

    def _observe_predicted(self, current, context, states, actions, wrench, grasp):
        """Return tool poses (N*T, 4, 4) and validity (N*T,) of predicted states.

        One batch: the N x T predicted states, then the current state (batch-1 `current`)
        through the same path, whose pose sets the bias correction (see the module).
        """
        # the N x T predicted embeddings, decoded as one batch
        predicted = State(None, None, torch.cat([s.embedding for s in states]))
        widths = actions[:, :, 0].T.reshape(-1)  # step-major, as the states
        return self.observe_maps(current, self.model.decode(predicted), widths, wrench, grasp,
                                 context)

    def observe_maps(self, current, tactile, widths, wrench, grasp, context=None):
        """Return tool poses (B, 4, 4) and validity (B,) of tactile maps by the ICP path.

        tactile (B, 2, 20, 25) m at commanded widths (B,) m, with wrenches (B, 6) and grasp
        poses T_base_grasp (B, 4, 4): what `_observe_predicted` does with decoded maps, for
        any maps (pivoting_cost_check feeds it the cell's own, to separate the path's error
        from the model's). `current`: the batch-1 `State` of an observation; `context` its
        `StepContext`, the last command's if None.
        """
        context = context or self.context
        tactile = torch.cat([tactile, self.model.decode(current)])
        imprint = self.observation.imprint(tactile, torch.cat([widths, context.width]))
        estimate = self.estimator.estimate(
            imprint.points, imprint.mask, torch.cat([wrench, current.wrench]),
            torch.cat([grasp, pose6_to_matrix(current.grasp_pose)]),
            prior_axis=context.tool[:3, 2])
        tool, valid = estimate.transform[:-1].clone(), estimate.valid[:-1]
        # corrected where the current state's estimate is valid, chosen by a tensor `where`
        # rather than a Python `if`, which on CUDA would wait for the ICP
        correction = context.tool[:3, :3] @ estimate.transform[-1, :3, :3].T
        tool[:, :3, :3] = torch.where(estimate.valid[-1], correction @ tool[:, :3, :3],
                                      tool[:, :3, :3])
        return tool, valid
