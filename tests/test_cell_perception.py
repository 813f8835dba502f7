"""The experiments' in-process perception of the simulated cell."""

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
