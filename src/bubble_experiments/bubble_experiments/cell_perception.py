"""The live perception of an in-process simulated cell, for the experiments.

What the `deformation` and `pose_estimator` nodes do on the cell, done in process on a
`bubble_sim.cell.SimulatedCell`: the reference from ten empty-membrane frames, then per
observation the membrane signature and the ICP pose estimate, its prior axis the latest
valid estimate's (pose_estimation.AxisPrior); and the MPPI controller of a shipped
checkpoint on that perception.
"""

import dataclasses

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_mppi.controller import MembraneController
from bubble_msgs_py.contract import SIDES
from bubble_perception.pose_estimation import AxisPrior, PoseEstimator
from bubble_perception.signature import MembraneSignature
import numpy as np
import torch


class CellPerception:
    """Membrane signature and pose estimate of a simulated cell's observations."""

    def __init__(self, cell, seed=0, reference_frames=10):
        self.cell = cell
        self.signature = MembraneSignature({s: cell.intrinsics for s in SIDES},
                                           cell.calibration)
        empty = np.zeros((cell.intrinsics.height, cell.intrinsics.width))
        self.signature.set_reference({s: [cell.cameras[s].depth_image(empty, cell.rng)
                                          for _ in range(reference_frames)] for s in SIDES})
        self.model_points = cell.tool.model_points(2048)
        self.seed = seed
        self.estimator = PoseEstimator(self.model_points, seed=seed)
        self.prior = AxisPrior()

    def controller(self, method, goal, params):
        """Return a `MembraneController` with the shipped `<task>_<method>.pt` checkpoint.

        Its goal a costs.*Goal, its params `ControllerParams` (seeded with this seed).
        """
        model, _ = load_checkpoint(shipped_checkpoint(self.cell.config.task, method))
        return MembraneController(model, self.model_points, self.cell.space, goal,
                                  self.signature, dataclasses.replace(params, seed=self.seed))

    def observe(self):
        """Return (signature frame, cell observation, estimated T_grasp_tool (4, 4))."""
        cell = self.cell
        frames = cell.render_depth()
        frame = self.signature.process({s: frames[s][0] for s in SIDES}, cell.state.width)
        observation = cell.observe()
        estimate = self.prior.estimate(
            self.estimator, frame.imprint.points, frame.imprint.mask,
            torch.as_tensor(observation.wrench, dtype=torch.float32)[None],
            torch.as_tensor(observation.grasp_pose, dtype=torch.float32)[None])
        return frame, observation, estimate.transform[0].numpy()
