"""The experiments' in-process perception of the simulated cell."""

import math

from bubble_experiments.cell_perception import CellPerception
from bubble_msgs_py.pose import tool_angle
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


def test_a_box_tools_square_imprint_is_fitted_from_the_prior_axis():
    # double_stick's box faces press imprints with no main axis into the membranes at the
    # drawing grasp; started along their main axis, the first fits of these seeds were 43
    # to 91 degrees off, started at the prior axis (straight down, as the tool is fed)
    # they are within 10
    for seed in (1, 2, 4):
        cell = SimulatedCell(CellConfig(task='drawing', tool_id='double_stick'), seed=seed)
        perception = CellPerception(cell, seed)
        cell.run_until_settled()
        pose = perception.observe()[2]
        error = math.remainder(tool_angle(pose) - tool_angle(cell.tool_pose), 2 * math.pi)
        assert abs(math.degrees(error)) < 10.0, seed
