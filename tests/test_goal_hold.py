"""The controller holds at its pivoting goal: the rule, and the node over DDS.

The rule (bubble_mppi.goal_hold): hold while the estimated tool angle is within the
tolerance of the goal, across the +-180 degree seam too; never for drawing, never with a
tolerance of 0. The node: the closed loop (sim_cell, deformation, pose_estimator, the
controller with the Jacobian model) fed at the goal angle sends nothing and says why on
/diagnostics, and acts once /controller/goal moves the goal away.
"""

import math

from bubble_experiments.closed_loop import ClosedLoop
from bubble_experiments.soak import goal_message
from bubble_mppi.goal_hold import goal_hold
from bubble_msgs_py.contract import CARTESIAN_DELTA_CMD, CONTROLLER_GOAL
from bubble_msgs_py.qos import to_rclpy
from geometry_msgs.msg import PoseStamped, TransformStamped
import pytest

FEED_DEG = 20.0
TIMEOUT = 120.0


def test_the_hold_is_within_the_tolerance_of_the_goal_only():
    rad = math.radians
    assert 'at goal' in goal_hold('pivoting', rad(23.0), rad(20.0), 4.0)
    assert goal_hold('pivoting', rad(25.0), rad(20.0), 4.0) is None
    assert goal_hold('pivoting', rad(15.0), rad(20.0), 4.0) is None
    assert goal_hold('pivoting', rad(178.0), rad(-179.0), 4.0) is not None  # the seam
    assert goal_hold('pivoting', rad(20.0), rad(20.0), 0.0) is None
    assert goal_hold('drawing', rad(20.0), rad(20.0), 4.0) is None


@pytest.mark.ros
def test_the_controller_holds_at_the_goal_says_why_and_acts_on_a_new_goal():
    sim = {'task': 'pivoting', 'tool': 'marker_20', 'seed': 2, 'initial_angle_deg': FEED_DEG,
           'initial_grasp_angle_deg': 25.0}
    # 10 degrees: the live estimate of a tool fed at the goal is a few degrees off it
    controller = {'task': 'pivoting', 'model': 'jacobian', 'goal_angle_deg': FEED_DEG,
                  'goal_tolerance_deg': 10.0, 'seed': 0, 'autostart': False}
    with ClosedLoop(sim, controller) as loop:
        watcher, deltas = loop.watcher, []
        watcher.create_subscription(TransformStamped, CARTESIAN_DELTA_CMD.name, deltas.append,
                                    to_rclpy(CARTESIAN_DELTA_CMD.qos))
        goal = watcher.create_publisher(PoseStamped, CONTROLLER_GOAL.name,
                                        to_rclpy(CONTROLLER_GOAL.qos))
        output = lambda: loop.processes['controller'].output[-3000:]  # noqa: E731
        assert loop.start_with_empty_membranes(commanding=False), watcher.reporting
        assert loop.switch_on_controller(), output()
        assert loop.spin_until(watcher.hold, TIMEOUT), (watcher.diagnostics, output())
        assert 'within 10 deg of the goal 20.0 deg' in watcher.hold()
        assert watcher.hold(FEED_DEG) and not watcher.hold(70.0)  # the report names its goal
        loop.spin(3.0)  # three more reports: still holding, nothing sent
        assert watcher.hold() and not deltas and not watcher.steps, output()
        assert 'holding, at goal' in output()

        goal.publish(goal_message(70.0))
        assert loop.spin_until(lambda: len(deltas) >= 2, TIMEOUT), output()
        assert loop.spin_until(lambda: not watcher.hold(), TIMEOUT)
        assert 'acting again' in output()
