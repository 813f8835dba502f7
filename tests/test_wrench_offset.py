"""The controller's wrench offset: predicted wrenches as changes from the measured one."""

from bubble_experiments.cell_perception import CellPerception
from bubble_experiments.pivoting_cost_check import Spy
from bubble_mppi.controller import ControllerParams
from bubble_mppi.costs import make_goal
from bubble_sim.cell import CellConfig, SimulatedCell
import pytest
import torch


@pytest.fixture(scope='module')
def observed():
    cell = SimulatedCell(CellConfig(task='drawing', tool_id='spatula'), seed=0)
    perception = CellPerception(cell)
    cell.run_until_settled()
    return perception, perception.observe()


def null_rollout(perception, observation, method, offset):
    """Return (the wrenches a spy goal saw for the null action (2, 6), the measured (6,))."""
    frame, now, pose = observation
    spy = Spy(make_goal('drawing'))
    params = ControllerParams(num_samples=4, horizon=1, wrench_offset=offset)
    controller = perception.controller(method, spy, params)
    tactile = frame.tactile.numpy()
    controller.command(tactile, now.wrench, now.grasp_pose, pose, now.width)
    with torch.no_grad():
        state = controller.observe(tactile, now.wrench, now.grasp_pose, pose)
        null = torch.zeros(2, 1, 4)
        null[..., 0] = float(now.width)
        controller.rollout_cost(state, null)
    return spy.wrench, torch.as_tensor(now.wrench, dtype=torch.float32)


@pytest.mark.parametrize('method', ['membrane', 'object_pose'])
def test_with_the_offset_a_null_action_is_predicted_to_keep_the_measured_wrench(
        observed, method):
    predicted, measured = null_rollout(*observed, method, offset=False)
    assert float((predicted - measured).abs().max()) > 0.05  # the model's own offset
    predicted, measured = null_rollout(*observed, method, offset=True)
    torch.testing.assert_close(predicted, measured.expand(2, 6), atol=1e-4, rtol=0)


def test_a_model_that_keeps_the_wrench_has_no_offset(observed):
    kept, _ = null_rollout(*observed, 'jacobian', offset=False)
    offset, _ = null_rollout(*observed, 'jacobian', offset=True)
    torch.testing.assert_close(offset, kept)
