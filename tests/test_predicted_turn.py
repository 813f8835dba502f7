"""The turn the model predicts for each action, and the experiments' report of it.

`MembraneController.predicted_angle` is the tool angle the model predicts after the
action sent (the MPPI weights' circular mean of the samples' predictions one action
ahead); for the Jacobian model, whose predicted angle is linear in the action, it is the
prediction of the action sent itself. `report.turns` sets predicted turns against the
cell's: its gain k (turn = k predicted turn) and its RMS error.
"""

import math

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_experiments.report import turns, wrapped_deg
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_mppi.turn_gain import GAIN_LIMITS, TurnGain
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.se3 import rotation_x
from bubble_perception.se3_torch import pose6_to_matrix
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
import pytest
import torch


@pytest.fixture(scope='module')
def settled():
    """Return a settled pivoting cell, its observation and the shipped Jacobian model."""
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20',
                                    initial_angle=math.radians(10.0),
                                    initial_grasp_angle=math.radians(35.0)), seed=0)
    cell.run_until_settled()
    model, _ = load_checkpoint(shipped_checkpoint('pivoting', 'jacobian'))
    return cell, cell.observe(), model


def test_the_predicted_angle_is_the_jacobian_prediction_of_the_action_sent(settled):
    cell, now, model = settled
    controller = MembraneController(model, cell.tool.model_points(512), cell.space,
                                    make_goal('pivoting', math.radians(80.0)),
                                    params=ControllerParams(num_samples=50))
    action = controller.command(None, now.wrench, now.grasp_pose, now.tool_pose, now.width)
    with torch.no_grad():
        state = controller.observe(None, now.wrench, now.grasp_pose, now.tool_pose)
        after = model.step(state, controller.z,
                           torch.as_tensor(action, dtype=torch.float32)[None])
    expected = float(tool_angle(pose6_to_matrix(after.tool_pose)[0].numpy()))
    assert controller.predicted_angle == pytest.approx(expected, abs=1e-4)
    assert controller.predicted_angle > tool_angle(now.tool_pose)  # toward the goal


def run(method, split, pairs):
    """Return a result whose actions turned the tool `turn` where `predicted` was predicted."""
    trace, angle = [], 0.0
    for predicted, turn in pairs:  # the angles in (-180, 180], as the cell's
        trace.append({'estimated_deg': wrapped_deg(angle + 0.5),
                      'predicted_deg': wrapped_deg(angle + 0.5 + predicted),
                      'true_before_deg': wrapped_deg(angle),
                      'true_deg': wrapped_deg(angle + turn), 'in_grasp': True})
        angle += turn
    return {'method': method, 'split': split, 'trace': trace}


def test_turns_measure_how_far_the_tool_turns_against_the_prediction():
    under = [(10.0, 15.0), (-4.0, -6.0), (1.0, 0.0)]  # 1.5 times the prediction, and one small
    results = [run('membrane', 'train', under), run('membrane', 'unseen', [(8.0, 8.0)]),
               {'method': 'pseudo_random', 'split': 'train',
                'trace': [{'predicted_deg': None, 'in_grasp': True}]}]
    table = turns(results)
    assert set(table) == {'membrane'}  # a method that predicts nothing has no row
    train = table['membrane']['train']
    assert train['actions'] == 3 and train['gain'] == pytest.approx(1.5)  # the small one left out
    assert train['rms_deg'] == pytest.approx(np.sqrt((25 + 4 + 1) / 3))
    assert train['mean_turn_deg'] == pytest.approx(7.0)
    assert table['membrane']['unseen']['gain'] == pytest.approx(1.0)
    seam = turns([run('jacobian', 'train', [(10.0, 10.0)] * 20)])  # across +-180 degrees
    assert seam['jacobian']['train']['rms_deg'] == pytest.approx(0.0, abs=1e-9)


def test_the_turn_gain_is_the_least_squares_ratio_shrunk_toward_one():
    gain = TurnGain()
    assert gain.gain == 1.0
    gain.update(math.radians(10.0), math.radians(20.0))
    # one pair of 10 and 20 degrees against the prior of 5 degrees at gain 1
    assert gain.gain == pytest.approx((25 + 200) / (25 + 100))
    for _ in range(50):
        gain.update(math.radians(10.0), math.radians(20.0))
    assert gain.gain == pytest.approx(2.0, abs=0.01)
    gain.update(math.nan, 1.0)  # a lost estimate teaches nothing
    assert gain.gain == pytest.approx(2.0, abs=0.01)
    for _ in range(200):
        gain.update(math.radians(10.0), math.radians(-10.0))  # turned the other way
    assert gain.gain == GAIN_LIMITS[0]
    gain.reset()
    assert gain.gain == 1.0


def test_the_controller_learns_the_turn_gain_and_predicts_with_it(settled):
    # the cell turned the tool twice as far as predicted: with turn_gain the next step's
    # predicted turns are doubled, so toward the same goal it asks for a smaller turn
    cell, now, model = settled
    goal = make_goal('pivoting', math.radians(30.0))

    def second_action(turn_gain):
        controller = MembraneController(model, cell.tool.model_points(512), cell.space, goal,
                                        params=ControllerParams(num_samples=200,
                                                                turn_gain=turn_gain))
        controller.command(None, now.wrench, now.grasp_pose, now.tool_pose, now.width)
        predicted = controller.predicted_angle - tool_angle(now.tool_pose)
        turned = now.tool_pose.copy()
        turned[:3, :3] = rotation_x(2 * predicted) @ turned[:3, :3]  # twice the prediction
        action = controller.command(None, now.wrench, now.grasp_pose, turned, now.width)
        return controller, action, predicted

    plain, plain_action, predicted = second_action(False)
    learnt, learnt_action, _ = second_action(True)
    assert plain.turn_gain.gain == 1.0 and learnt.turn_gain.gain > 1.5
    assert predicted > math.radians(2.0)
    assert abs(learnt_action[3]) < abs(plain_action[3])  # dtheta: less push for the same turn
