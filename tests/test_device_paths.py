"""The torch device: 'auto' and its checks, and the GPU paths against the CPU ones.

Where the CPU path deliberately leaves torch (numpy's row sort for the ICP's median) or
reads a count back (the imprint threshold's selection on the rows that need it), the
GPU takes a torch path that reads nothing back. Those paths are run here on the CPU,
forced, against the CPU ones: the same values, exactly (each picks an element, no
arithmetic differs).

BUBBLE_TEST_DEVICE=cuda (or cuda:N) also runs the whole batched ICP and the control
step's rollout cost on that device against the CPU (tolerances at each test); those are
skipped without it, and where torch has no CUDA. benchmarks/gpu_check.sh sets it.
"""

import math
import os
import re

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_msgs_py.action_space import action_space
from bubble_msgs_py.parameters import DEVICE_PATTERN
from bubble_msgs_py.pose import tool_angle
from bubble_perception import device as device_module
from bubble_perception.device import describe_device, resolve_device
from bubble_perception.icp import (_masked_median_numpy, _masked_median_torch, IcpParams,
                                   masked_median)
from bubble_perception.imprint import (_threshold_every_row, _threshold_selected_rows,
                                       imprint_threshold, ImprintParams)
from bubble_perception.pose_estimation import PoseEstimator, PoseEstimatorParams
from bubble_perception.predicted import PredictedObservation
import numpy as np
import pytest
from test_predicted_observation import observed
import torch

# unset: skipped; 'cpu' runs them CPU against CPU, a check of the tests themselves
TEST_DEVICE = os.environ.get('BUBBLE_TEST_DEVICE')
on_test_device = pytest.mark.skipif(
    TEST_DEVICE is None or (TEST_DEVICE.startswith('cuda') and not torch.cuda.is_available()),
    reason='BUBBLE_TEST_DEVICE=cuda on a machine with CUDA runs these')


def test_auto_is_cuda_where_torch_has_it_else_the_cpu(monkeypatch):
    monkeypatch.setattr(device_module.torch.cuda, 'is_available', lambda: False)
    assert resolve_device('auto') == torch.device('cpu')
    assert resolve_device() == torch.device('cpu')
    monkeypatch.setattr(device_module.torch.cuda, 'is_available', lambda: True)
    assert resolve_device('auto') == torch.device('cuda')
    assert resolve_device(torch.device('cpu')) == torch.device('cpu')
    assert resolve_device('cpu') == torch.device('cpu')


def test_a_name_not_of_the_four_forms_is_one_line():
    for name in ('gpu', 'CUDA', 'cuda:', 'cuda:x', 'cuda:0:1', 'mps', ''):
        with pytest.raises(ValueError, match="not one of 'auto', 'cpu', 'cuda', 'cuda:N'"):
            resolve_device(name)


def test_cuda_without_cuda_is_one_line(monkeypatch):
    monkeypatch.setattr(device_module.torch.cuda, 'is_available', lambda: False)
    for name in ('cuda', 'cuda:1'):
        with pytest.raises(ValueError) as caught:
            resolve_device(name)
        message = str(caught.value)
        assert 'CUDA is not available on this machine' in message and '\n' not in message


def test_a_cuda_index_past_the_devices_is_one_line(monkeypatch):
    monkeypatch.setattr(device_module.torch.cuda, 'is_available', lambda: True)
    monkeypatch.setattr(device_module.torch.cuda, 'device_count', lambda: 2)
    assert resolve_device('cuda:1') == torch.device('cuda:1')
    with pytest.raises(ValueError, match='this machine has 2 CUDA device'):
        resolve_device('cuda:2')


def test_the_parameter_pattern_is_the_names_that_resolve():
    for name in ('auto', 'cpu', 'cuda', 'cuda:0', 'cuda:12'):
        assert re.fullmatch(DEVICE_PATTERN, name)
    for name in ('gpu', 'cuda:', 'cuda:-1', ' cpu', 'auto,cpu'):
        assert re.fullmatch(DEVICE_PATTERN, name) is None
    assert describe_device('cpu') == 'cpu'


def _median_inputs(seed):
    generator = torch.Generator().manual_seed(seed)
    # few distinct values, so that ties (and an even count's two middles) are common
    values = torch.randint(0, 6, (40, 17), generator=generator).float() * 1e-4
    valid = torch.rand(40, 17, generator=generator) < 0.6
    valid[0] = False  # a row with no valid value: NaN
    valid[1] = False
    valid[1, 3] = True  # one valid value
    valid[2] = True  # every value valid, an odd count
    valid[3, :16] = True  # an even count
    valid[3, 16] = False
    return values, valid


@pytest.mark.parametrize('seed', range(5))
def test_the_icp_median_on_the_gpu_path_is_the_numpy_one(seed):
    values, valid = _median_inputs(seed)
    expected = _masked_median_numpy(values, valid)
    # tolerance none: both pick the lower median element; NaN in the same rows
    torch.testing.assert_close(_masked_median_torch(values, valid), expected, rtol=0, atol=0,
                               equal_nan=True)
    assert torch.isnan(expected[0]) and expected[1] == values[1, 3]
    torch.testing.assert_close(masked_median(values, valid), expected, rtol=0, atol=0,
                               equal_nan=True)


def _deformations(seed, rows=64, pixels=2000):
    generator = torch.Generator().manual_seed(seed)
    deformation = torch.rand(rows, pixels, generator=generator) * 0.002  # below the floor
    # some rows with an imprint: a deep patch whose top 10 % pass the 3 mm floor
    deep = torch.rand(rows, generator=generator) < 0.4
    patch = 0.003 + torch.rand(rows, pixels // 5, generator=generator) * 0.01
    deformation[:, :pixels // 5] = torch.where(deep[:, None], patch,
                                               deformation[:, :pixels // 5])
    deformation[-1] = 0.004  # a row at one depth everywhere, above the floor
    return deformation


@pytest.mark.parametrize('seed', range(3))
def test_the_imprint_threshold_on_the_gpu_path_is_the_cpu_one(seed):
    deformation = _deformations(seed)
    params = ImprintParams()
    rank = int(round((1.0 - params.top_fraction) * (deformation.shape[1] - 1))) + 1
    expected = _threshold_selected_rows(deformation, rank, params.min_deformation)
    # tolerance none: the k-th value is an element, the clamp the same float
    torch.testing.assert_close(_threshold_every_row(deformation, rank, params.min_deformation),
                               expected, rtol=0, atol=0)
    assert (expected > params.min_deformation).any() and (
        expected == params.min_deformation).any()
    torch.testing.assert_close(imprint_threshold(deformation, params), expected, rtol=0,
                               atol=0)


@on_test_device
@pytest.mark.parametrize('seed', range(3))
def test_the_device_paths_on_the_test_device_are_the_cpu_ones(seed):
    device = resolve_device(TEST_DEVICE)
    values, valid = _median_inputs(seed)
    torch.testing.assert_close(masked_median(values.to(device), valid.to(device)).cpu(),
                               masked_median(values, valid), rtol=0, atol=0, equal_nan=True)
    deformation = _deformations(seed)
    torch.testing.assert_close(imprint_threshold(deformation.to(device)).cpu(),
                               imprint_threshold(deformation), rtol=0, atol=0)


@on_test_device
def test_the_batched_icp_on_the_test_device_is_the_cpu_ones(field_cache):
    cell, signature, frame = observed(seed=3)
    model = cell.tool.model_points(2048)
    count = 32
    tactile = frame.tactile[None].expand(count, -1, -1, -1)
    width = torch.full((count,), cell.state.width)
    imprint = PredictedObservation(signature).imprint(tactile, width)
    # no random start: the CPU's and the GPU's generators draw different numbers
    params = PoseEstimatorParams(icp=IcpParams(init_max_angle=0.0))
    estimates = {}
    for device in ('cpu', TEST_DEVICE):
        estimator = PoseEstimator(model, params, cache_dir=field_cache, device=device)
        estimates[device] = estimator.estimate(imprint.points, imprint.mask,
                                               torch.zeros(count, 6),
                                               torch.eye(4).expand(count, 4, 4))
    cpu, gpu = estimates['cpu'], estimates[TEST_DEVICE]
    # float32 sums in another order: the fits agree within 0.05 degrees and 0.05 mm
    angles = [[math.degrees(tool_angle(t)) for t in e.transform.cpu().numpy()]
              for e in (cpu, gpu)]
    assert np.max(np.abs(np.subtract(*angles))) < 0.05
    torch.testing.assert_close(gpu.transform[:, :3, 3].cpu(), cpu.transform[:, :3, 3],
                               rtol=0, atol=5e-5)
    assert torch.equal(gpu.valid.cpu(), cpu.valid)


@on_test_device
def test_the_rollout_cost_on_the_test_device_is_the_cpu_ones(field_cache):
    cell, signature, frame = observed(seed=3)
    points = cell.tool.model_points(2048)
    now = cell.observe()
    inputs = (frame.tactile.numpy(), now.wrench, now.grasp_pose, now.tool_pose)
    space = action_space('pivoting')
    generator = torch.Generator().manual_seed(0)
    low, high = torch.as_tensor(space.low), torch.as_tensor(space.high)
    actions = (low + (high - low) * torch.rand(64, 2, 4, generator=generator)).float()
    costs = {}
    for device in ('cpu', TEST_DEVICE):
        model, _ = load_checkpoint(shipped_checkpoint('pivoting', 'membrane'), device=device)
        controller = MembraneController(model, points, space, make_goal('pivoting', 0.0),
                                        signature, ControllerParams(num_samples=64),
                                        device=device, cache_dir=field_cache)
        controller.command(*inputs, width=now.width)  # the tool pose and width it keeps
        with torch.no_grad():
            state = controller.observe(*inputs)
            costs[device] = controller.rollout_cost(state, actions.to(device)).cpu()
    # the same samples through both devices' networks and ICP, float32 in another order:
    # within 2 %, or 1e-6 m^2 (a tenth of the spread of one step's costs)
    torch.testing.assert_close(costs[TEST_DEVICE], costs['cpu'], rtol=0.02, atol=1e-6)
