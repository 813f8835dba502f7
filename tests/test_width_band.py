"""The controller's grasp widths: the band around the episode's start, its nominal inside."""

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_msgs_py.action_space import drawing_space, GRASP_WIDTH_BAND, pivoting_space
import numpy as np
import pytest

MIDDLE = sum(GRASP_WIDTH_BAND) / 2  # m, the band's middle from its anchor
TOOL = np.stack([np.zeros(64), np.zeros(64), np.linspace(-0.1, 0.1, 64)], 1)  # a rod


def controller(task, space, width_nominal='middle'):
    model, _ = load_checkpoint(shipped_checkpoint(task, 'jacobian'))
    return MembraneController(model, TOOL, space, make_goal(task, 0.5),
                              params=ControllerParams(num_samples=8, horizon=3,
                                                      width_nominal=width_nominal))


@pytest.mark.parametrize('width_nominal, offset', [('middle', MIDDLE), ('start', 0.0)])
@pytest.mark.parametrize('task, space, start', [
    ('pivoting', pivoting_space(), 0.017),  # the band inside the space
    ('drawing', drawing_space(), 0.0099),   # the space's 10 mm floor cuts the band
    ('drawing', drawing_space(), 0.0395),   # its 40 mm top cuts it
])
def test_every_planned_width_starts_at_the_nominal_cut_into_the_space(
        task, space, start, width_nominal, offset):
    core = controller(task, space, width_nominal)
    core.anchor_width(start)
    mppi = core.mppi
    low, high = float(mppi.low[0]), float(mppi.high[0])
    assert low == pytest.approx(max(space.low[0], start + GRASP_WIDTH_BAND[0]))
    assert high == pytest.approx(min(space.high[0], start + GRASP_WIDTH_BAND[1]))
    nominal = min(max(start + offset, low), high)
    # not the cut band's middle, and not the action space's mean cut to the band
    assert float(mppi.u_init[0]) == pytest.approx(nominal)
    assert np.allclose(mppi.U[:, 0].numpy(), nominal)
    core.reset_plan()
    assert np.allclose(mppi.U[:, 0].numpy(), nominal)


@pytest.mark.parametrize('task, space, start', [
    ('pivoting', pivoting_space(), 0.017),
    ('drawing', drawing_space(), 0.0099),  # under the floor: the grip held at the floor
])
def test_no_width_over_the_start_is_sent_while_the_imprint_gives_no_pose(task, space, start):
    core = controller(task, space)
    core.anchor_width(start)
    grasp = np.eye(4)
    grasp[2, 3] = 0.05
    tool = np.eye(4)
    tool[:3, :3] = np.diag([1.0, -1.0, -1.0])  # the tool straight down from the grasp
    args = (None, np.zeros(6), grasp, tool)
    floor = max(space.low[0], start + GRASP_WIDTH_BAND[0])
    for _ in range(3):
        action = core.command(*args, width=start + 0.002, pose_current=False)
        assert floor - 1e-9 <= action[0] <= max(start, floor) + 1e-9
        assert float(core.mppi.high[0]) == pytest.approx(max(start, floor))
    # a pose again: the band, and the nominal width in it, are the anchored ones
    core.command(*args, width=start, pose_current=True)
    assert float(core.mppi.high[0]) == pytest.approx(
        min(space.high[0], start + GRASP_WIDTH_BAND[1]))
    assert float(core.mppi.u_init[0]) == pytest.approx(max(start + MIDDLE, floor))
