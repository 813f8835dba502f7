"""The observation model on predicted tactile maps (bubble_perception.predicted)."""

import dataclasses
import math

from bubble_experiments.cell_perception import CellPerception
from bubble_mppi.controller import ControllerParams
from bubble_msgs_py.contract import SIDES
from bubble_msgs_py.pose import tool_angle
from bubble_perception.depth_processing import membrane_points, upsample
from bubble_perception.imprint import ImprintParams
from bubble_perception.pose_estimation import PoseEstimator
from bubble_perception.predicted import PREDICTED_IMPRINT, PredictedObservation
from bubble_perception.signature import MembraneSignature
from bubble_sim.cell import CellConfig, SimulatedCell
from bubble_sim.tools import TOOLS
import numpy as np
import torch


def observed(seed=0):
    # the tool at 45 degrees in hand, straight grasp: the start this test's bound was set on
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20',
                                    initial_angle=math.radians(45.0)), seed=seed)
    signature = MembraneSignature({s: cell.intrinsics for s in SIDES}, cell.calibration)
    empty = np.zeros((cell.intrinsics.height, cell.intrinsics.width))
    signature.set_reference({s: [cell.cameras[s].depth_image(empty, cell.rng)
                                 for _ in range(10)] for s in SIDES})
    cell.run_until_settled()
    frames = cell.render_depth()
    frame = signature.process({s: frames[s][0] for s in SIDES}, cell.state.width)
    return cell, signature, frame


def test_strided_deformation_is_the_full_upsampling_and_points_are_its_back_projection():
    cell, signature, frame = observed()
    full = PredictedObservation(signature, stride=1)
    tactile = frame.tactile[None]
    expected = upsample(tactile)  # (1, 2, 140, 175)
    ref_valid = torch.stack([signature.reference[s][1] for s in SIDES])
    expected = torch.where(ref_valid, expected[0], torch.zeros(())).reshape(1, -1)
    expected = expected[:, full.pixels]  # the observation keeps its pixels in random order
    torch.testing.assert_close(full.deformation(tactile), expected, atol=1e-7, rtol=0)
    width = torch.tensor([cell.state.width], dtype=torch.float32)
    imprint = full.imprint(tactile, width)
    points = torch.stack([membrane_points(
        upsample(tactile)[0, i], signature.reference[s][0], signature.rays[s],
        torch.as_tensor(signature.calibration[s].grasp_to_camera(cell.state.width),
                        dtype=torch.float32)) for i, s in enumerate(SIDES)]).reshape(-1, 3)
    distance = torch.cdist(imprint.points[0][imprint.mask[0]], points).min(dim=1).values
    assert imprint.mask.sum() > 50 and distance.max() < 1e-5


def test_pose_from_a_predicted_map_matches_the_truth_like_the_live_estimate(field_cache):
    cell, signature, frame = observed(seed=3)
    model = cell.tool.model_points(2048)
    estimator = PoseEstimator(model, cache_dir=field_cache, seed=0)
    observation = PredictedObservation(signature)
    count = 16  # random ICP starts, as the controller's samples get
    width = torch.tensor([cell.state.width] * count, dtype=torch.float32)
    imprint = observation.imprint(frame.tactile[None].expand(count, -1, -1, -1), width)
    estimate = estimator.estimate(imprint.points, imprint.mask, torch.zeros(count, 6),
                                  torch.eye(4).expand(count, 4, 4))
    truth = math.degrees(tool_angle(cell.tool_pose))
    errors = [abs(math.degrees(tool_angle(t)) - truth) for t in estimate.transform.numpy()]
    assert estimate.valid.all()
    assert np.median(errors) < 5.0, (errors, truth)


def test_at_the_drawing_grasp_every_tools_map_has_an_imprint_at_the_controllers_floor():
    # the maps are average-pooled: a thin tool's imprint passes the live 3 mm at full
    # resolution but not in its map; at the controller's floor each map gives a pose
    floor = ControllerParams().map_imprint_floor
    errors, paper = {}, {}
    for tool_id in sorted(TOOLS):
        cell = SimulatedCell(CellConfig(task='drawing', tool_id=tool_id), seed=0)
        perception = CellPerception(cell, icp_start_noise=0.0)
        cell.run_until_settled()
        frame, observation, _ = perception.observe()
        estimator = perception.estimator  # ICP from the main axis, as for predicted maps
        width = torch.tensor([observation.width], dtype=torch.float32)
        for key, min_deformation in ((errors, floor),
                                     (paper, ImprintParams.min_deformation)):
            imprint = PredictedObservation(perception.signature, dataclasses.replace(
                PREDICTED_IMPRINT, min_deformation=min_deformation)).imprint(
                    frame.tactile[None], width)
            estimate = estimator.estimate(imprint.points, imprint.mask, torch.zeros(1, 6),
                                          torch.eye(4)[None])
            turn = tool_angle(estimate.transform[0].numpy()) - tool_angle(cell.tool_pose)
            key[tool_id] = (abs(math.degrees(math.remainder(turn, 2 * math.pi)))
                            if bool(estimate.valid[0]) else None)
    assert None in paper.values(), paper
    assert all(error is not None and error < 10.0 for error in errors.values()), errors
