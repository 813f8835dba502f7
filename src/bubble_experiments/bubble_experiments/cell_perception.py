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
"""

import dataclasses
from pathlib import Path

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_mppi.controller import MembraneController
from bubble_msgs_py.contract import SIDES
from bubble_perception.icp import IcpParams
from bubble_perception.pose_estimation import (AxisPrior, LatestEstimate, PoseEstimator,
                                               PoseEstimatorParams)
from bubble_perception.signature import MembraneSignature
from bubble_perception.undistortion import Undistorter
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
                 icp_min_axis_ratio=IcpParams.min_axis_ratio, lost_imprint_cap=True):
        self.cell = cell
        self.undistorter = Undistorter() if undistort else None
        self.signature = MembraneSignature({s: cell.intrinsics for s in SIDES},
                                           cell.calibration)
        self.signature.set_reference({s: [self.undistorted(cell.empty_depth(s))
                                          for _ in range(reference_frames)] for s in SIDES})
        self.model_points = cell.tool.model_points(2048)
        self.seed = seed
        # rad: the live ICP's random start about the imprint's main axis, and the least
        # variance ratio of a main axis (IcpParams)
        params = PoseEstimatorParams(icp=IcpParams(init_max_angle=icp_start_noise,
                                                   min_axis_ratio=icp_min_axis_ratio))
        self.estimator = PoseEstimator(self.model_points, params, seed=seed)
        self.prior = AxisPrior()
        self.latest = LatestEstimate()
        # False: every estimate passed on as the current observation's (`pose_current`)
        self.lost_imprint_cap = lost_imprint_cap

    def controller(self, method, goal, params, checkpoints=None):
        """Return a `MembraneController` with the `<task>_<method>.pt` checkpoint.

        Its goal a costs.*Goal, its params `ControllerParams` (seeded with this seed); the
        checkpoint from the folder `checkpoints`, or the shipped one if None.
        """
        model, _ = load_checkpoint(checkpoint_path(self.cell.config.task, method, checkpoints))
        return MembraneController(model, self.model_points, self.cell.space, goal,
                                  self.signature, dataclasses.replace(params, seed=self.seed))

    def undistorted(self, depth):
        """Return a depth image (H, W) m undistorted by the cell's camera_info."""
        if self.undistorter is None:
            return depth
        return self.undistorter.undistort(depth, self.cell.intrinsics)

    def observe(self):
        """Return (signature frame, cell observation, estimated T_grasp_tool (4, 4)).

        The estimate is the latest valid one (`LatestEstimate`).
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
        return frame, observation, self.latest.update(estimate)

    @property
    def pose_current(self):
        """Whether the estimate `observe` returned is that observation's, for the controller.

        False where its imprint was too small for a pose and the latest valid estimate
        stands (the controller then cuts its width band), unless `lost_imprint_cap` is off.
        """
        return self.latest.current or not self.lost_imprint_cap
