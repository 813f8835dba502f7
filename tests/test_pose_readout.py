"""The pose readout on predicted states (`ControllerParams.predicted_pose` 'readout').

With it the controller predicts each sample's tool pose as the live estimate turned about
the grasp axis by the readout's turn, from the current observed state to the predicted
one, and keeps its place in hand; a checkpoint without a trained readout is refused.
"""

import dataclasses
import math

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_dynamics.models import make_model, TactileAutoencoder
from bubble_dynamics.poses import tool_angles
from bubble_experiments.cell_perception import CellPerception
from bubble_experiments.pivoting_cost_check import Spy
from bubble_mppi.controller import ControllerParams, MembraneController, repeat_state
from bubble_mppi.costs import make_goal
from bubble_msgs_py.pose import tool_angle
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
import pytest
import torch


def test_predicted_poses_turn_the_live_estimate_by_the_readout():
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20',
                                    initial_angle=math.radians(30.0)), seed=0)
    perception = CellPerception(cell)
    cell.run_until_settled()
    frame, now, pose = perception.observe()
    spy = Spy(make_goal('pivoting', math.radians(60.0)))
    params = ControllerParams(num_samples=16, horizon=1, predicted_pose='readout')
    controller = perception.controller('membrane', spy, params)
    assert controller.model.readout is not None  # the shipped checkpoint has one
    tactile = frame.tactile.numpy()
    controller.command(tactile, now.wrench, now.grasp_pose, pose, now.width)
    rng = np.random.default_rng(0)
    actions = torch.tensor(rng.uniform(cell.space.low, cell.space.high, (16, 4)),
                           dtype=torch.float32)
    actions[:, 0] = float(now.width)
    with torch.no_grad():
        state = controller.observe(tactile, now.wrench, now.grasp_pose, pose)
        controller.rollout_cost(state, actions[:, None])
        model, z = controller.model, controller.z
        predicted = model.step(repeat_state(state, 16), z.expand(16, -1), actions)
        # the readout reads the wrench as the cost does, less the model's offset
        predicted = dataclasses.replace(
            predicted, wrench=predicted.wrench - controller.wrench_offset(state))
        turn = model.read_angle(predicted, z.expand(16, -1)) - model.read_angle(state, z)
    live = torch.as_tensor(pose, dtype=torch.float32)
    assert torch.allclose(spy.tool[:, :3, 3], live[:3, 3].expand(16, 3))  # kept in hand
    axis_x = spy.tool[:, :3, :3] @ live[:3, :3].T  # a rotation about the grasp axis
    assert torch.allclose(axis_x[:, :, 0], torch.tensor([1.0, 0.0, 0.0]).expand(16, 3),
                          atol=1e-5)
    # turned by the readout's difference of axes, taken within a quarter turn either way
    turned = tool_angles(spy.tool) - tool_angle(pose)
    assert torch.allclose(torch.cos(2 * (turned - turn)), torch.ones(16), atol=1e-5)
    assert bool((torch.cos(turned) > 0).all())
    assert float(torch.sin(turn).abs().max()) > math.sin(math.radians(1.0))  # turns differ


def test_a_model_without_a_readout_is_refused_with_the_fix():
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20'), seed=0)
    perception = CellPerception(cell)
    model = make_model('membrane', TactileAutoencoder()).eval()
    with pytest.raises(ValueError, match='no trained pose readout'):
        MembraneController(model, perception.model_points, cell.space,
                           make_goal('pivoting', 1.0), perception.signature,
                           ControllerParams(predicted_pose='readout'))
    # the paper's path needs none
    MembraneController(model, perception.model_points, cell.space, make_goal('pivoting', 1.0),
                       perception.signature, ControllerParams(predicted_pose='icp'))
    assert load_checkpoint(shipped_checkpoint('pivoting', 'fixed'))[0].readout is None
