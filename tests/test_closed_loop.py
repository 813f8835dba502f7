"""The closed loop: sim_cell, deformation, pose_estimator and controller as processes.

The controller runs the shipped pivoting checkpoint of the membrane dynamics, one action
per settled observation: it must act every time, and every command must be finite and
inside the action space. (That the tool also moves toward the goal is issue 6's aim and
not met yet: see README, Control; no test claims it.)
"""

from bubble_mppi.closed_loop import run_closed_loop
from bubble_msgs_py import contract
from bubble_msgs_py.action import commands_to_action
from bubble_msgs_py.action_space import pivoting_space
from bubble_msgs_py.qos import to_rclpy
from geometry_msgs.msg import TransformStamped
import numpy as np
from std_msgs.msg import Float64


class CommandLog:
    """Subscribes the watcher to the command topics, keeping every command sent."""

    def __init__(self):
        self.widths, self.deltas = [], []

    def attach(self, node):
        node.create_subscription(Float64, contract.GRIPPER_WIDTH_CMD.name, self.widths.append,
                                 to_rclpy(contract.GRIPPER_WIDTH_CMD.qos))
        node.create_subscription(TransformStamped, contract.CARTESIAN_DELTA_CMD.name,
                                 self.deltas.append, to_rclpy(contract.CARTESIAN_DELTA_CMD.qos))


def test_the_controller_closes_the_loop_with_valid_commands():
    log = CommandLog()
    result = run_closed_loop('pivoting', 'marker_20', goal_deg=10.0, steps=6, seed=1,
                             setup=log.attach, timeout_s=400)
    assert len(result.steps) == 6, result.output[-3000:]
    assert all(r['total_ms'] > 0 and r['pose_estimation_ms'] > 0 for r in result.steps)
    assert abs(result.start_angle - 45.0) < 1.0 and result.final_angle == result.final_angle
    space = pivoting_space()
    for record in result.steps:
        action = np.array(record['action'])
        assert np.all(np.isfinite(action)) and space.contains(action), action
    assert len(log.widths) == len(log.deltas) == 6
    for width, delta in zip(log.widths, log.deltas):
        action = commands_to_action(width, delta)
        assert np.all(np.isfinite(action)) and space.contains(action, tol=1e-6)
