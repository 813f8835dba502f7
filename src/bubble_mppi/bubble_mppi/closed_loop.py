"""The closed loop against the simulated cell, as separate processes over DDS.

Starts `sim_cell`, `deformation`, `pose_estimator` and `controller` (there is no `launch`
off the cell), watches the controller's steps (/controller/step) and the simulated cell's
ground truth (/sim/tool_pose), and returns one record per action. The simulated cell is
started by its module name, not imported: bubble_mppi does not depend on bubble_sim.
"""

from dataclasses import dataclass, field
import json
import math
import time

from bubble_mppi.evaluation import PivotingTrial
from bubble_msgs_py import contract
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_msgs_py.process_group import module_command, ProcessGroup, ros_args
from bubble_msgs_py.qos import to_rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger


@dataclass
class LoopResult:
    """What a closed-loop run did: its steps, start and final true angles (deg)."""

    steps: list = field(default_factory=list)
    start_angle: float = math.nan
    final_angle: float = math.nan
    goal_angle: float = math.nan
    output: str = ''

    @property
    def final_error(self):
        return abs(self.final_angle - self.goal_angle)


class Watcher(Node):
    """Keeps the latest true tool angle, every controller step and who reports."""

    def __init__(self):
        super().__init__('closed_loop_watcher')
        self.angle, self.steps, self.reporting = None, [], set()
        self.create_subscription(PoseStamped, contract.SIM_TOOL_POSE.name, self._on_truth,
                                 to_rclpy(contract.SIM_TOOL_POSE.qos))
        self.create_subscription(String, '/controller/step', self._on_step, 10)
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name,
                                 self._on_diagnostics, to_rclpy(contract.DIAGNOSTICS.qos))
        self.reset = self.create_client(Trigger, '/sim_cell/reset')
        self.capture = self.create_client(Trigger, '/deformation/capture_reference')

    def _on_diagnostics(self, msg):
        self.reporting.update(status.name for status in msg.status)

    def _on_truth(self, msg):
        self.angle = math.degrees(tool_angle(pose_stamped_to_matrix(msg)))

    def _on_step(self, msg):
        record = json.loads(msg.data)
        record['true_angle_deg_before'] = self.angle
        self.steps.append(record)


def _spin_until(executor, predicate, deadline):
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def _start_with_empty_membranes(executor, watcher, deadline):
    """Once every node reports, empty the membranes and capture the reference.

    Processes come up at their own pace (DDS discovery takes seconds), so the simulated
    cell's first empty seconds may pass before the deformation node listens: reset the
    cell (empty membranes for `tool_fed_after` again) and ask for a fresh reference.
    """
    nodes = {'sim_cell', 'deformation', 'pose_estimator', 'controller'}
    _spin_until(executor, lambda: nodes <= watcher.reporting, deadline)
    for client in (watcher.reset, watcher.capture):
        if client.wait_for_service(timeout_sec=10.0):
            future = client.call_async(Trigger.Request())
            _spin_until(executor, future.done, deadline)


def run_closed_loop(task='pivoting', tool='marker_20', goal_deg=0.0, steps=8,
                    model='membrane', seed=0, initial_angle_deg=45.0, echo=False,
                    on_step=None, timeout_s=300.0, controller_parameters=None, setup=None):
    """Run the loop for `steps` actions; return a `LoopResult`.

    Pivoting starts as appendix B.3 does: the tool at `initial_angle_deg` in hand, the
    grasp turned so that the tool meets the table at +-45 degrees toward the goal.

    `on_step(record, watcher)` is called as each action's step record arrives;
    `setup(watcher)` before the processes start (to add subscriptions to the watcher).
    """
    rclpy.init()
    watcher = Watcher()
    if setup is not None:
        setup(watcher)
    executor = SingleThreadedExecutor()
    executor.add_node(watcher)
    result = LoopResult(goal_angle=goal_deg)
    try:
        with ProcessGroup(echo=echo) as group:
            group.start('sim_cell', module_command('bubble_sim.sim_cell_node', *ros_args(
                {'task': task, 'tool': tool, 'seed': seed, 'tool_fed_after': 2.5,
                 'initial_angle_deg': initial_angle_deg,
                 'initial_grasp_angle_deg': (
                     PivotingTrial(initial_angle_deg, goal_deg).grasp_deg
                     if task == 'pivoting' else 0.0),
                 'depth_rate': 10.0,
                 'ir_rate': 0.0, 'board_rate': 0.0})))
            group.start('deformation', module_command('bubble_perception.deformation_node'))
            group.start('pose_estimator', module_command(
                'bubble_perception.pose_estimator_node'))
            controller = group.start('controller', module_command(
                'bubble_mppi.controller_node', *ros_args(
                    {'task': task, 'model': model, 'goal_angle_deg': goal_deg,
                     'max_steps': steps, 'seed': seed, **(controller_parameters or {})})))
            deadline = time.monotonic() + timeout_s
            _start_with_empty_membranes(executor, watcher, deadline)
            seen = 0
            while len(watcher.steps) < steps and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
                if result.start_angle != result.start_angle and watcher.angle is not None:
                    result.start_angle = watcher.angle
                while seen < len(watcher.steps):
                    if on_step is not None:
                        on_step(watcher.steps[seen], watcher)
                    seen += 1
                if controller.process.poll() is not None:
                    break
            settle_until = time.monotonic() + 3.0  # the last action's motion
            while time.monotonic() < settle_until:
                executor.spin_once(timeout_sec=0.05)
            result.steps, result.final_angle = watcher.steps, watcher.angle
            result.output = controller.output
    finally:
        watcher.destroy_node()
        rclpy.try_shutdown()
    if result.final_angle is None:
        result.final_angle = math.nan
    return result
