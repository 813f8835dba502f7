"""The experiments' in-process perception of the simulated cell."""

import math

from bubble_experiments.cell_perception import CellPerception
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np


def test_an_imprint_too_small_for_a_pose_leaves_the_latest_valid_estimate_standing():
    cell = SimulatedCell(CellConfig(task='drawing', tool_id='spoon'), seed=0)
    perception = CellPerception(cell)
    cell.run_until_settled()
    frame, _, pose = perception.observe()
    assert bool(perception.estimator.enough_imprint(frame.imprint.mask)[0])
    cell.drop_tool()  # empty membranes: an estimate with no imprint behind it
    frame, _, after = perception.observe()
    assert not bool(perception.estimator.enough_imprint(frame.imprint.mask)[0])
    assert np.array_equal(after, pose)


def test_without_start_noise_the_live_estimate_does_not_depend_on_the_icp_seed():
    def estimate(seed, noise):
        cell = SimulatedCell(CellConfig(task='drawing', tool_id='stick_16'), seed=1)
        perception = CellPerception(cell, icp_start_noise=noise)
        perception.estimator.generator.manual_seed(seed)
        cell.run_until_settled()
        return perception.observe()[2]

    # the paper's start, the main axis turned at random within 20 degrees, lands the fit
    # apart for two seeds; without the turn both start, and so end, alike
    assert not np.allclose(estimate(0, math.radians(20.0)), estimate(1, math.radians(20.0)),
                           atol=1e-6)
    assert np.array_equal(estimate(0, 0.0), estimate(1, 0.0))
