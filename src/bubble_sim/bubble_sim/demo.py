"""The `make demo` job until the controller lands: the simulated cell, recorded over DDS.

Starts `sim_cell` (pivoting, marker_20) and `bag_record` as separate processes, sends a
short scripted episode of pivoting actions on the command topics, prints the true tool
angle after each, then stops the recorder and prints a summary of the bag it wrote.
"""

from pathlib import Path
import shutil
import sys
import tempfile
import time

from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle, wrench_stamped_to_vector
from bubble_msgs_py.process_group import module_command, ProcessGroup
from bubble_msgs_py.qos import to_rclpy
from geometry_msgs.msg import PoseStamped, TransformStamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64

ACTIONS = [  # (grasp width, dy, dz, dphi): loosen, push the tip into the table, drag it
    (0.013, 0.0, -0.006, 0.0), (0.013, -0.015, -0.004, 0.0), (0.013, -0.015, -0.004, 0.0),
    (0.013, -0.015, -0.004, 0.0), (0.010, 0.0, 0.015, 0.0)]
SETTLE_S = 2.0
RECORDED = [contract.WRENCH, contract.GRASP_POSE, contract.GRIPPER_WIDTH, contract.SIM_TOOL_POSE,
            contract.TOOL_MODEL, contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD,
            *contract.DEPTH_IMAGE.values(), *contract.CAMERA_INFO.values()]


class Commander(Node):
    """Sends the demo's actions and watches the ground truth."""

    def __init__(self):
        super().__init__('demo_commander')
        self.truth = self.wrench = None
        self.create_subscription(PoseStamped, contract.SIM_TOOL_POSE.name, self._on_truth,
                                 to_rclpy(contract.SIM_TOOL_POSE.qos))
        self.create_subscription(WrenchStamped, contract.WRENCH.name, self._on_wrench,
                                 to_rclpy(contract.WRENCH.qos))
        self.width = self.create_publisher(Float64, contract.GRIPPER_WIDTH_CMD.name,
                                           to_rclpy(contract.GRIPPER_WIDTH_CMD.qos))
        self.delta = self.create_publisher(TransformStamped, contract.CARTESIAN_DELTA_CMD.name,
                                           to_rclpy(contract.CARTESIAN_DELTA_CMD.qos))

    def _on_truth(self, msg):
        self.truth = msg

    def _on_wrench(self, msg):
        self.wrench = msg

    def send(self, action):
        width, delta = action_to_commands(np.array(action), self.get_clock().now().nanoseconds)
        self.width.publish(width)
        self.delta.publish(delta)

    @property
    def angle_deg(self):
        return np.degrees(tool_angle(pose_stamped_to_matrix(self.truth)))


def spin_for(executor, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)


def summarize_bag(path):
    with BagReader(path) as reader:
        print(f'demo: bag {path}: {reader.message_count} messages')
        for topic, info in sorted(reader.topics.items()):
            print(f'  {topic:40s} {info.count:5d}  {info.msg_type}')
        angles = [np.degrees(tool_angle(pose_stamped_to_matrix(m.data)))
                  for m in reader.messages([contract.SIM_TOOL_POSE.name])]
        forces = [np.linalg.norm(wrench_stamped_to_vector(m.data)[:3])
                  for m in reader.messages([contract.WRENCH.name])]
    print(f'demo: tool angle {angles[0]:.1f} -> {angles[-1]:.1f} deg; '
          f'largest contact force {max(forces):.2f} N')


def main():
    workdir = Path(tempfile.mkdtemp(prefix='bubble_demo_'))
    bag = workdir / 'episode'
    rclpy.init()
    commander = Commander()
    executor = SingleThreadedExecutor()
    executor.add_node(commander)
    status = 1
    try:
        with ProcessGroup(echo=True) as group:
            group.start('sim_cell', module_command(
                'bubble_sim.sim_cell_node', '--ros-args', '-p', 'depth_rate:=10.0', '-p',
                'initial_angle_deg:=45.0'))
            recorder = group.start('bag_record', module_command(
                'bubble_msgs_py.bag_record_node', '-o', bag, *[t.name for t in RECORDED]))
            deadline = time.monotonic() + 30
            while commander.truth is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            if commander.truth is None or not recorder.wait_for_line(
                    f'subscribed to {contract.DEPTH_IMAGE["right"].name}', 30):
                print('demo: the simulated cell did not come up')
                return 1
            spin_for(executor, 1.0)
            print(f'demo: tool in hand at {commander.angle_deg:.1f} deg, tip on the table')
            for i, action in enumerate(ACTIONS, 1):
                commander.send(action)
                spin_for(executor, SETTLE_S)
                force = np.linalg.norm(wrench_stamped_to_vector(commander.wrench)[:3])
                print(f'demo: action {i} (gw, dy, dz, dphi) = {action}: tool angle '
                      f'{commander.angle_deg:.1f} deg, contact force {force:.2f} N')
            recorder.stop()
        summarize_bag(bag)
        status = 0
    finally:
        commander.destroy_node()
        rclpy.try_shutdown()
        shutil.rmtree(workdir, ignore_errors=True)
    return status


if __name__ == '__main__':
    sys.exit(main())
