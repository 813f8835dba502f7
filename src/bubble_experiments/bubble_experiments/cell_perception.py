"""The live perception of an in-process simulated cell, for the experiments.

What the `deformation` and `pose_estimator` nodes do on the cell, done in process on a
`bubble_sim.cell.SimulatedCell`: the reference from ten empty-membrane frames, then per
observation the membrane signature and the ICP pose estimate, its prior axis the latest
valid estimate's (pose_estimation.AxisPrior), where an imprint too small for a pose leaves
the latest valid estimate standing (pose_estimation.LatestEstimate, as on the cell); and
the MPPI controller of a shipped checkpoint (or one of a folder's) on that perception. A
cell with a lens model renders distorted depth; it is undistorted by its camera_info's
model, as the `deformation` node does (`undistort=False` feeds the distorted images on, to
show what undistortion is worth).

`HarnessStep` feeds each observation to the `controller` node's own step decision
(bubble_mppi.step_decision): which estimate the controller acts on, whether it is current,
and when it holds at the goal are the node's.
"""

import dataclasses
from pathlib import Path

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_mppi.controller import MembraneController
from bubble_mppi.costs import make_goal
from bubble_mppi.step_decision import StepDecision, StepSettings
from bubble_msgs_py.contract import SIDES
from bubble_perception.icp import IcpParams
from bubble_perception.pose_estimation import (AxisPrior, LatestEstimate, PoseEstimator,
                                               PoseEstimatorParams)
from bubble_perception.signature import MembraneSignature
from bubble_perception.undistortion import Undistorter
from bubble_sim.placement import placed_surface
import torch


def checkpoint_path(task, method, checkpoints=None):
    """Return the path of `<task>_<method>.pt` in the folder `checkpoints`, or the shipped one."""
    if checkpoints is None:
        return shipped_checkpoint(task, method)
    return Path(checkpoints) / f'{task}_{method}.pt'


class CellPerception:
    """Membrane signature and pose estimate of a simulated cell's observations."""

    def __init__(self, cell, seed=0, reference_frames=10, undistort=True,
                 icp_start_noise=IcpParams.init_max_angle,
                 icp_min_axis_ratio=IcpParams.min_axis_ratio, lost_imprint_cap=True,
                 goal_tolerance_deg=StepSettings.goal_tolerance_deg):
        self.cell = cell
        self.undistorter = Undistorter() if undistort else None
        self.signature = MembraneSignature({s: cell.intrinsics for s in SIDES},
                                           cell.calibration)
        self.signature.set_reference({s: [self.undistorted(cell.empty_depth(s))
                                          for _ in range(reference_frames)] for s in SIDES})
        self.model_points = cell.tool.model_points(2048)
        self.seed = seed
        # the table where the cell stands in base_link, and the frame the learned models
        # take grasps in, as its placed calibration says
        self.surface, self.task_frame = placed_surface(cell.placement)
        point, normal = self.surface.as_tuples()
        # rad: the live ICP's random start about the imprint's main axis, and the least
        # variance ratio of a main axis (IcpParams)
        params = PoseEstimatorParams(icp=IcpParams(init_max_angle=icp_start_noise,
                                                   min_axis_ratio=icp_min_axis_ratio),
                                     plane_point=point, plane_normal=normal)
        self.estimator = PoseEstimator(self.model_points, params, seed=seed)
        self.prior = AxisPrior()
        self.latest = LatestEstimate()
        self.estimate = None  # the last observation's own `PoseEstimate`
        # the controller node's step decision: `lost_imprint_cap` False passes every
        # estimate on as the current observation's (`pose_current`); the goal hold's
        # tolerance (deg)
        self.step_settings = StepSettings(lost_imprint_cap=lost_imprint_cap,
                                          goal_tolerance_deg=goal_tolerance_deg)

    def goal(self, task, goal_angle=0.0, **settings):
        """Return the task's costs.*Goal, its surface the table where the cell stands."""
        return make_goal(task, goal_angle, surface=self.surface, **settings)

    def controller(self, method, goal, params, checkpoints=None):
        """Return a `MembraneController` with the `<task>_<method>.pt` checkpoint.

        Its goal a costs.*Goal (`goal`), its params `ControllerParams` (seeded with this
        seed), its task frame the cell's; the checkpoint from the folder `checkpoints`, or
        the shipped one if None.
        """
        model, _ = load_checkpoint(checkpoint_path(self.cell.config.task, method, checkpoints))
        return MembraneController(model, self.model_points, self.cell.space, goal,
                                  self.signature, dataclasses.replace(params, seed=self.seed),
                                  task_frame=self.task_frame)

    def undistorted(self, depth):
        """Return a depth image (H, W) m undistorted by the cell's camera_info."""
        if self.undistorter is None:
            return depth
        return self.undistorter.undistort(depth, self.cell.intrinsics)

    def observe(self):
        """Return (signature frame, cell observation, estimated T_grasp_tool (4, 4)).

        The estimate is the latest valid one (`LatestEstimate`); the observation's own
        `PoseEstimate` is kept in `estimate`.
        """
        cell = self.cell
        frames = cell.render_depth()
        frame = self.signature.process({s: self.undistorted(frames[s][0]) for s in SIDES},
                                       cell.state.width)
        observation = cell.observe()
        estimate = self.prior.estimate(
            self.estimator, frame.imprint.points, frame.imprint.mask,
            torch.as_tensor(observation.wrench, dtype=torch.float32)[None],
            torch.as_tensor(observation.grasp_pose, dtype=torch.float32)[None])
        self.estimate = estimate
        return frame, observation, self.latest.update(estimate)


# s: the harness's clock between a command, the settled cell and its observation; any
# gaps well inside StepSettings.max_input_age
TICK_S = 0.01


class HarnessStep:
    """The controller node's step decision, in process.

    Each step: `observe` the settled cell (or `take` inputs recorded elsewhere), feeding
    the decision what the node would receive (the state, the tactile signature, the
    imprint's size, and the estimate where the pose estimator node publishes one: a valid
    one), and return its `Decision`; then, once an action is sent, `commanded`, and
    `settled` when the cell has come to rest. `latest`: the inputs the core takes
    (`step_decision.core_action`).
    """

    def __init__(self, task, settings=StepSettings(), uses_tactile=True):
        self.decision = StepDecision(task, settings, uses_tactile)
        self.now = 0.0

    @property
    def latest(self):
        """Return the latest inputs {name: value} (`StepDecision.latest`)."""
        return self.decision.latest

    def _tick(self):
        self.now += TICK_S
        return self.now

    def observe(self, perception, goal_angle=0.0):
        """Observe a `CellPerception`'s settled cell; return the `Decision` on it.

        `goal_angle` (rad): the pivoting goal.
        """
        frame, observation, _ = perception.observe()
        estimate = perception.estimate
        pose = estimate.transform[0].cpu().numpy() if bool(estimate.valid[0]) else None
        return self.take(observation.wrench, observation.grasp_pose, observation.width,
                         frame.tactile.numpy(), int(frame.imprint.mask.sum()), pose,
                         goal_angle)

    def take(self, wrench, grasp_pose, width, tactile, imprint_points, pose, goal_angle=0.0):
        """Take one observation's inputs; return the `Decision` on them.

        wrench (6,); grasp_pose T_base_grasp (4, 4); width m; tactile (2, 20, 25) m; the
        imprint's point count; pose T_grasp_tool (4, 4) of its estimate, or None where the
        imprint gave none; goal_angle rad.
        """
        decision, now = self.decision, self._tick()
        for key, value in (('wrench', wrench), ('grasp_pose', grasp_pose), ('width', width),
                           ('tactile', tactile)):
            decision.received(key, now, value)
        decision.imprint(now, imprint_points)
        if pose is not None:
            decision.received('tool_pose', now, pose)
        return decision.decide(now, goal_angle)

    def commanded(self):
        """Note that an action went out."""
        self.decision.commanded(self._tick())

    def settled(self):
        """Note that the cell has come to rest since the action."""
        self.decision.settled(self._tick())
