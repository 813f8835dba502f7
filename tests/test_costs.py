"""The task costs: equation 1, the pressing goal wrench and the lift-off penalty."""

import math

from bubble_mppi.costs import (DrawingGoal, lift_off, LIFT_OFF_WEIGHT, make_goal, PivotingGoal,
                               pressing_wrench, upright_rotation)
from bubble_msgs_py.cell_limits import shipped_surface, Surface
from bubble_msgs_py.se3 import axis_angle_to_matrix, make_transform, rotation_x as rotation_x_np
from bubble_perception.se3_torch import rotation_x
import numpy as np
import pytest
import torch

# a 120 mm stick along the tool frame's z from the tool origin
STICK = torch.stack([torch.zeros(25), torch.zeros(25), torch.linspace(0.0, 0.12, 25)], -1)


def hanging_tool(angle):
    """T_grasp_tool: the stick hanging from the grasp at `angle` (rad) about its x axis.

    Its origin end at the grasp, its +z end (the working tip) below.
    """
    tool = torch.eye(4)
    tool[:3, :3] = rotation_x(torch.tensor(angle + math.pi))
    return tool


def grasp_at(heights):
    """(B, 4, 4) T_base_grasp, unrotated, at these base frame heights (m)."""
    grasp = torch.eye(4).repeat(len(heights), 1, 1)
    grasp[:, 2, 3] = torch.tensor(heights)
    return grasp


UP = torch.tensor([0.0, 0.0, 1.0])


def test_lift_off_is_the_lowest_points_height_above_the_surface_and_zero_below():
    tool = hanging_tool(0.0)  # straight down: the lower end 120 mm below the grasp
    lift = lift_off(grasp_at([0.123, 0.12, 0.117]), tool, STICK, torch.zeros(3), UP)
    torch.testing.assert_close(lift, torch.tensor([0.003, 0.0, 0.0]), atol=1e-7, rtol=0)
    raised_table = lift_off(grasp_at([0.123]), tool, STICK, 0.002 * UP, UP)
    torch.testing.assert_close(raised_table, torch.tensor([0.001]), atol=1e-7, rtol=0)


def test_the_goals_take_the_shipped_calibrations_surface_unless_given_one():
    shipped = shipped_surface()
    assert PivotingGoal(0.0).surface is shipped and DrawingGoal().surface is shipped
    np.testing.assert_allclose(upright_rotation(shipped.normal), rotation_x_np(math.pi))
    tilted = np.array([0.0, math.sin(0.3), math.cos(0.3)])
    np.testing.assert_allclose(upright_rotation(tilted)[:, 2], -tilted, atol=1e-12)


# the world moved: (rotation, translation) of the base frame against the first's
WORLDS = {'raised table, base turned': (axis_angle_to_matrix([0.0, 0.0, math.radians(35.0)]),
                                        [0.3, -0.2, 0.05]),
          'tilted table': (rotation_x_np(0.2) @ axis_angle_to_matrix([0.0, 0.0, -1.0]),
                           [0.0, 0.4, 0.75])}


@pytest.mark.parametrize('world', WORLDS)
@pytest.mark.parametrize('task', ['pivoting', 'drawing'])
def test_the_costs_do_not_change_when_the_whole_world_moves(task, world):
    """The same grasps, tool poses and wrenches on a table elsewhere cost the same."""
    moved = torch.as_tensor(make_transform(*WORLDS[world]), dtype=torch.float32)
    level = Surface(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    elsewhere = Surface(moved[:3, 3].double().numpy(), moved[:3, 2].double().numpy())
    generator = torch.Generator().manual_seed(0)
    angles = torch.rand(16, generator=generator) * 1.6 - 0.8
    tool = torch.stack([hanging_tool(float(a)) for a in angles])
    tool[:, :3, 3] = torch.rand(16, 3, generator=generator) * 0.02 - 0.01
    grasp = grasp_at((torch.rand(16, generator=generator) * 0.04 + 0.09).tolist())
    grasp[:, :3, :3] = rotation_x(torch.rand(16, generator=generator) * 0.6 - 0.3)
    grasp[:, :2, 3] = torch.rand(16, 2, generator=generator) * 0.1
    wrench = torch.randn(16, 6, generator=generator)
    costs = [make_goal(task, 0.3, surface=surface).cost(tool, wrench, pose, tool[0], STICK)
             for surface, pose in ((level, grasp), (elsewhere, moved @ grasp))]
    torch.testing.assert_close(costs[1], costs[0], rtol=1e-4, atol=1e-7)
    assert costs[0].std() > 0  # the states differ in cost: a real comparison


def test_pivoting_charges_a_lifting_grasp_and_not_a_pressing_one():
    goal = PivotingGoal(math.radians(30.0))
    tool = hanging_tool(math.radians(20.0)).repeat(3, 1, 1)
    touching = 0.12 * math.cos(math.radians(20.0))
    grasp = grasp_at([touching, touching - 0.004, touching + 0.004])
    wrench = pressing_wrench(grasp, goal.force)  # the goal wrench: only the pose differs
    cost = goal.cost(tool, wrench, grasp, tool[0], STICK)
    torch.testing.assert_close(cost[1], cost[0])
    torch.testing.assert_close(cost[2] - cost[0], torch.tensor(LIFT_OFF_WEIGHT * 0.004 ** 2),
                               rtol=1e-3, atol=0)
    unlifted = PivotingGoal(math.radians(30.0), lift_weight=0.0)
    torch.testing.assert_close(unlifted.cost(tool, wrench, grasp, tool[0], STICK)[2], cost[0])


@pytest.mark.parametrize('angle_deg', [-40.0, 10.0, 75.0])
def test_pivoting_ranks_the_goal_angle_first(angle_deg):
    goal = PivotingGoal(math.radians(angle_deg))
    angles = [angle_deg + delta for delta in (-10.0, -3.0, 0.0, 3.0, 10.0)]
    tool = torch.stack([hanging_tool(math.radians(a)) for a in angles])
    grasp = grasp_at([0.2] * len(angles))  # high enough that the penalty is the same
    cost = goal.cost(tool, pressing_wrench(grasp, goal.force), grasp, hanging_tool(0.0),
                     STICK)
    assert int(cost.argmin()) == 2
    assert cost[0] > cost[1] > cost[2] < cost[3] < cost[4]


def test_drawing_charges_a_nib_lifted_off_the_board():
    goal = DrawingGoal()
    upright = torch.eye(4)  # tool z up in the grasp, the grasp turned so that it points down
    upright[:3, 3] = torch.tensor([0.0, 0.0, -0.12])
    grasp = torch.eye(4).repeat(2, 1, 1)
    grasp[:, :3, :3] = rotation_x(torch.tensor(math.pi))
    grasp[:, 2, 3] = torch.tensor([0.0, 0.005])  # the nib at the board, then 5 mm above
    tool = upright.repeat(2, 1, 1)
    wrench = pressing_wrench(grasp, goal.force)
    cost = goal.cost(tool, wrench, grasp, upright, STICK)
    unlifted = DrawingGoal(lift_weight=0.0).cost(tool, wrench, grasp, upright, STICK)
    torch.testing.assert_close(cost - unlifted,
                               torch.tensor([0.0, LIFT_OFF_WEIGHT * 0.005 ** 2]),
                               rtol=1e-3, atol=1e-12)
