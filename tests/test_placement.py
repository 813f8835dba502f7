"""The simulated cell in a base frame that is not its world: a raised table, a turned base.

The cell's physics is the same wherever base_link is; what it reports moves with the
placement, the drivers' side brings base-frame targets back, and the calibration written
for the placement holds the cell's own start inside the arm bridge's limits.
"""

import math

from bubble_bringup.arm_limits import ArmEnvelope
from bubble_mppi.pseudo_random import tip_height
from bubble_msgs_py.calibration import calibration_path, load_arm_mounting
from bubble_msgs_py.cell_limits import (load_arm_limits, load_surface, load_task_frame,
                                        shipped_surface)
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.driver import DriverInterface, grasp_matrix
from bubble_sim.placement import (EXPERIMENT_PLACEMENT, is_identity, placed_calibration,
                                  placed_surface, placement)
import numpy as np
import pytest

PLACEMENTS = [EXPERIMENT_PLACEMENT, (-0.2, -120.0), (0.75, 90.0)]


@pytest.mark.parametrize('table_height, base_yaw_deg', PLACEMENTS)
def test_the_cell_reports_the_same_episode_moved_by_its_placement(table_height, base_yaw_deg):
    placed = SimulatedCell(CellConfig(table_height=table_height, base_yaw_deg=base_yaw_deg),
                           seed=3)
    origin = SimulatedCell(CellConfig(), seed=3)
    transform = placement(table_height, base_yaw_deg)
    assert not is_identity(transform) and is_identity(origin.placement)
    for action in ([0.02, 0.005, -0.004, 0.1], [0.021, -0.01, 0.0, -0.2]):
        for cell in (placed, origin):
            cell.command(action)
            cell.run_until_settled(3.0)
        here, there = placed.observe(), origin.observe()
        np.testing.assert_allclose(here.grasp_pose, transform @ there.grasp_pose, atol=1e-12)
        np.testing.assert_allclose(here.tool_pose, there.tool_pose, atol=1e-12)
        np.testing.assert_allclose(here.wrench, there.wrench, atol=1e-12)
    assert placed.observe().grasp_pose[2, 3] == pytest.approx(
        origin.observe().grasp_pose[2, 3] + table_height)


@pytest.mark.parametrize('table_height, base_yaw_deg', PLACEMENTS)
def test_the_drivers_side_brings_base_frame_targets_into_the_world(table_height, base_yaw_deg):
    transform = placement(table_height, base_yaw_deg)
    driver = DriverInterface(load_arm_mounting(calibration_path()), placement=transform)
    pose = np.array([0.12, 0.2, 0.4])  # (y, z, phi) in the cell's world
    flange = driver.flange_pose(transform @ grasp_matrix(pose))
    target = driver.target_grasp(flange)
    np.testing.assert_allclose(target.pose, pose, atol=1e-12)
    assert target.in_plane and not target.clamped
    # a flange twist along the grasp plane, in base_link, stays in it; one across it does not
    along = transform[:3, :3] @ np.array([0.0, 0.05, -0.02])
    off_plane = driver.twist_off_plane(pose, along, np.zeros(3))
    assert off_plane == pytest.approx((0.0, 0.0), abs=1e-12)
    across = transform[:3, :3] @ np.array([0.03, 0.0, 0.0])
    assert driver.twist_off_plane(pose, across, np.zeros(3))[0] == pytest.approx(0.03)
    moved = driver.twist_target(pose, along, np.zeros(3), 0.5)
    np.testing.assert_allclose(moved.pose, pose + [0.025, -0.01, 0.0], atol=1e-12)


@pytest.mark.parametrize('table_height, base_yaw_deg', PLACEMENTS)
def test_the_placed_calibration_holds_the_cells_start_and_its_table(tmp_path, table_height,
                                                                    base_yaw_deg):
    transform = placement(table_height, base_yaw_deg)
    path = placed_calibration(transform, tmp_path / 'calibration.yaml')
    surface = load_surface(path)
    np.testing.assert_allclose(surface.point, [0.0, 0.0, table_height], atol=1e-9)
    np.testing.assert_allclose(surface.normal, [0.0, 0.0, 1.0], atol=1e-9)
    limits, limit_surface = load_arm_limits(path)
    envelope = ArmEnvelope(limits, limit_surface, load_arm_mounting(path))
    # every start of the simulated cell is inside the limits, as at the origin
    for task in ('pivoting', 'drawing'):
        cell = SimulatedCell(CellConfig(task=task, table_height=table_height,
                                        base_yaw_deg=base_yaw_deg), seed=0)
        assert not envelope.violations(cell.observe().grasp_pose), task
    # the frame the learned models see grasps in is the cell's world, where they trained
    np.testing.assert_allclose(load_task_frame(path), transform, atol=1e-9)
    # in process, without the file, the same surface and frame
    in_process, frame = placed_surface(transform)
    np.testing.assert_allclose(in_process.point, surface.point, atol=1e-9)
    np.testing.assert_allclose(in_process.normal, surface.normal, atol=1e-9)
    np.testing.assert_allclose(frame, load_task_frame(path), atol=1e-9)
    # the shipped file is the world at the origin
    np.testing.assert_allclose(load_task_frame(calibration_path()), np.eye(4), atol=1e-12)
    origin = load_surface(placed_calibration(np.eye(4), tmp_path / 'origin.yaml'))
    np.testing.assert_allclose(origin.point, shipped_surface().point)
    assert math.isclose(float(origin.normal @ shipped_surface().normal), 1.0)


@pytest.mark.parametrize('table_height, base_yaw_deg', PLACEMENTS)
def test_the_tip_height_a_cell_can_know_is_the_simulated_tips(table_height, base_yaw_deg):
    # from the base frame's grasp, the tool pose and the calibrated board, as the controller
    # node and the experiments compute it, against the simulator's own tip in its world
    cell = SimulatedCell(CellConfig(task='drawing', table_height=table_height,
                                    base_yaw_deg=base_yaw_deg), seed=3)
    surface, _ = placed_surface(cell.placement)
    points = cell.tool.model_points(2048)
    for action in (None, (cell.observe().width, 0.0, 0.012, 0.1)):
        if action is not None:  # lifted 12 mm and turned
            cell.command(np.array(action))
            cell.run_until_settled()
        observation = cell.observe()
        height = tip_height(surface, observation.grasp_pose, observation.tool_pose, points)
        # the model's 2048 points sample the tool's lowest point to within a millimetre
        assert height == pytest.approx(cell.tip[2], abs=1e-3)
        assert (height > 5e-3) == (action is not None)
