"""The closed loop: sim_cell, deformation, pose_estimator and controller as processes.

Through the bridges too: the simulated cell speaks the drivers' interfaces (absolute flange
targets or twists, finger joint trajectories, a wrench in the force sensor's frame) and
arm_bridge and gripper_bridge translate, as on the cell; and in a cell whose table is not
the base frame's z = 0 and whose base is turned against the grasp plane.

The controller runs the shipped pivoting checkpoint of the membrane dynamics, one action
per settled observation, from appendix B.3's start (the tool fed at 20 degrees, the grasp
turned so it meets the table at 45 degrees toward the goal). It must act every time until
it holds at the goal, every command must be finite and inside the action space, and the
tool must pivot toward the goal of 70 degrees: at least halfway there in 6 actions. Each
step record names the angle the model predicts the action to reach.
"""

from bubble_experiments.closed_loop import run_closed_loop
from bubble_msgs_py.action_space import pivoting_space
import numpy as np
import pytest

pytestmark = pytest.mark.ros

FEED_DEG, GOAL_DEG = 20.0, 70.0
# where the cell's world stands in base_link: (table top's z m, base yaw deg)
ORIGIN, ELSEWHERE = (0.0, 0.0), (0.05, 30.0)
# deg: how far apart two runs of the loop may end; the processes' timing changes which
# depth frames each estimate sees, and with them the sampled actions
RUN_SPREAD_DEG = 10.0


@pytest.fixture(scope='module')
def pivot():
    """Return a function of (interface, placement) that runs this module's episode.

    It returns (`LoopResult`, watcher); each run once for the module, the tests share them.
    """
    runs = {}

    def run(interface, placement=ORIGIN):
        if (interface, placement) not in runs:
            watched = {}
            result = run_closed_loop(
                'pivoting', 'marker_20', goal_deg=GOAL_DEG, steps=6, seed=1,
                initial_angle_deg=FEED_DEG, timeout_s=400, interface=interface,
                table_height=placement[0], base_yaw_deg=placement[1],
                setup=lambda watcher: watched.setdefault('watcher', watcher))
            runs[interface, placement] = result, watched['watcher']
        return runs[interface, placement]
    return run


@pytest.mark.parametrize('interface', ['contract', 'driver'])
def test_the_controller_pivots_the_tool_toward_the_goal_with_valid_commands(pivot, interface):
    result, watcher = pivot(interface)
    # six actions, or fewer and a hold at the goal
    assert len(result.steps) == 6 or (result.steps and 'at goal' in result.hold), \
        result.output[-3000:]
    assert all(r['total_ms'] > 0 and r['pose_estimation_ms'] > 0 for r in result.steps)
    # each step names the angle the model predicts it to reach (not always toward the goal:
    # the sampling picks partly on prediction noise, which the pivoting experiment tables)
    assert all(abs(r['predicted_angle_deg']) <= 180.0 for r in result.steps)
    assert abs(result.start_angle - FEED_DEG) < 1.0
    space = pivoting_space()
    for record in result.steps:
        action = np.array(record['action'])  # logged to 5 decimals: a clamped 0.5235988 is 0.5236
        assert np.all(np.isfinite(action)) and space.contains(action, tol=1e-5), action
    commands = watcher.commands
    assert len(commands) == len(result.steps)
    for _, action in commands:
        assert np.all(np.isfinite(action)) and space.contains(action, tol=1e-6)
    assert result.final_error < 0.5 * abs(GOAL_DEG - FEED_DEG), (
        result.start_angle, result.final_angle, [r['true_angle_deg_before']
                                                 for r in result.steps])


def test_a_cell_that_is_not_at_the_origin_pivots_as_one_that_is(pivot):
    # through the bridges, whose table and box limits are base-frame entries; the model
    # sees the grasp in the task frame, and its predicted states are projected onto the
    # calibration's surface
    (origin, _), (elsewhere, _) = pivot('driver', ORIGIN), pivot('driver', ELSEWHERE)
    for result in (origin, elsewhere):
        assert len(result.steps) == 6 or 'at goal' in result.hold, result.output[-3000:]
    assert abs(origin.start_angle - elsewhere.start_angle) < 1.0
    assert abs(origin.final_angle - elsewhere.final_angle) < RUN_SPREAD_DEG, (
        origin.final_angle, elsewhere.final_angle)
    assert elsewhere.final_error < 0.5 * abs(GOAL_DEG - FEED_DEG), elsewhere.final_angle


def test_the_twist_backend_through_the_bridges_pivots_the_tool_toward_the_goal():
    watched = {}
    result = run_closed_loop('pivoting', 'marker_20', goal_deg=GOAL_DEG, steps=4, seed=1,
                             model='jacobian', initial_angle_deg=FEED_DEG, timeout_s=300,
                             interface='driver', arm_backend='twist',
                             setup=lambda watcher: watched.setdefault('watcher', watcher))
    assert len(result.steps) == 4 or (result.steps and 'at goal' in result.hold), \
        result.output[-3000:]
    bridge = watched['watcher'].diagnostics['arm_bridge']
    assert bridge['state'] == 'active' and bridge['backend'] == 'twist', bridge
    assert result.final_error < abs(GOAL_DEG - FEED_DEG) - 5.0, (
        result.start_angle, result.final_angle)
