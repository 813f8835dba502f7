"""The sim_cell node over DDS: the contract's topics, commands, bad commands, reset."""

from bubble_msgs_py import contract
from bubble_msgs_py.action import action_to_commands
from bubble_msgs_py.camera_info import camera_info_to_intrinsics, PICOFLEXX_NOMINAL
from bubble_msgs_py.image import depth_image_to_metres
from bubble_msgs_py.point_cloud import point_cloud_to_xyz
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_msgs_py.process_group import module_command, NodeProcess
from bubble_msgs_py.qos import to_rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from helpers import spin_until
import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

pytestmark = pytest.mark.ros


class CellProbe(Node):
    """Subscribes to the cell's outputs and publishes commands."""

    def __init__(self, context):
        super().__init__('cell_probe', context=context)
        self.last = {}
        topics = {'depth': (Image, contract.DEPTH_IMAGE['right']),
                  'info': (CameraInfo, contract.CAMERA_INFO['right']),
                  'ir': (Image, contract.IR_IMAGE['left']),
                  'wrench': (WrenchStamped, contract.WRENCH),
                  'grasp': (PoseStamped, contract.GRASP_POSE),
                  'width': (Float64, contract.GRIPPER_WIDTH),
                  'truth': (PoseStamped, contract.SIM_TOOL_POSE),
                  'model': (PointCloud2, contract.TOOL_MODEL),
                  'diagnostics': (DiagnosticArray, contract.DIAGNOSTICS)}
        for key, (msg_type, topic) in topics.items():
            self.create_subscription(msg_type, topic.name, self._keep(key), to_rclpy(topic.qos))
        self.width_pub = self.create_publisher(
            Float64, contract.GRIPPER_WIDTH_CMD.name, to_rclpy(contract.GRIPPER_WIDTH_CMD.qos))
        self.delta_pub = self.create_publisher(
            type(action_to_commands([0.01, 0, 0, 0])[1]), contract.CARTESIAN_DELTA_CMD.name,
            to_rclpy(contract.CARTESIAN_DELTA_CMD.qos))
        self.reset = self.create_client(Trigger, '/sim_cell/reset')

    def _keep(self, key):
        def callback(msg):
            self.last[key] = msg
        return callback

    def diagnostic_value(self, key):
        diagnostics = self.last.get('diagnostics')
        if diagnostics is None:
            return None
        values = {kv.key: kv.value for kv in diagnostics.status[0].values}
        return values.get(key)


@pytest.fixture
def sim_cell():
    process = NodeProcess('sim_cell', module_command(
        'bubble_sim.sim_cell_node', '--ros-args', '-p', 'tool:=stick_22', '-p',
        'initial_angle_deg:=30.0', '-p', 'depth_rate:=10.0'))
    yield process
    assert process.stop() == 0, process.output


def test_the_cell_publishes_the_contract_and_executes_commands(rclpy_context, sim_cell):
    probe = CellProbe(rclpy_context)
    wanted = {'depth', 'info', 'ir', 'wrench', 'grasp', 'width', 'truth', 'model'}
    assert spin_until(probe, lambda: wanted <= set(probe.last), 30), (
        sorted(probe.last), sim_cell.output)
    depth = depth_image_to_metres(probe.last['depth'], expect_size=contract.DEPTH_SIZE)
    assert 0.2 < np.mean(depth == 0) < 0.5 and np.nanmax(depth) < 0.11
    assert camera_info_to_intrinsics(probe.last['info']) == PICOFLEXX_NOMINAL
    assert probe.last['ir'].encoding == 'mono16'
    assert probe.last['model'].header.frame_id == contract.TOOL_FRAME
    assert len(point_cloud_to_xyz(probe.last['model'])) == 2048
    truth = pose_stamped_to_matrix(probe.last['truth'], contract.GRASP_FRAME)
    assert np.degrees(tool_angle(truth)) == pytest.approx(30.0, abs=1.0)

    start = pose_stamped_to_matrix(probe.last['grasp'])[:3, 3]
    width_msg, delta_msg = action_to_commands([0.012, 0.02, 0.01, 0.0])
    probe.width_pub.publish(width_msg)
    probe.delta_pub.publish(delta_msg)

    def moved():
        grasp = pose_stamped_to_matrix(probe.last['grasp'])[:3, 3]
        width = probe.last['width'].data
        return abs(grasp[1] - start[1] - 0.02) < 1e-3 and abs(width - 0.012) < 1e-3
    assert spin_until(probe, moved, 30), sim_cell.output

    bad = action_to_commands([0.012, 0.0, 0.0, 0.0])[1]
    bad.header.frame_id = 'base_link'
    probe.delta_pub.publish(bad)
    assert spin_until(probe, lambda: probe.diagnostic_value('count bad cartesian delta') == '1',
                      30), sim_cell.output
    assert 'dropped input: bad cartesian delta' in sim_cell.output

    assert probe.reset.wait_for_service(10)
    future = probe.reset.call_async(Trigger.Request())
    assert spin_until(probe, future.done, 30)
    assert future.result().success and 'back in hand' in future.result().message
    assert spin_until(probe, lambda: abs(
        pose_stamped_to_matrix(probe.last['grasp'])[1, 3] - start[1]) < 1e-3, 30)
    probe.destroy_node()


def test_an_unknown_tool_is_one_clear_error():
    process = NodeProcess('sim_cell', module_command(
        'bubble_sim.sim_cell_node', '--ros-args', '-p', 'tool:=hammer'))
    assert process.wait(60) == 1
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and "unknown tool 'hammer'" in errors[0], process.output


@pytest.mark.parametrize('setting, reason', [
    ('real_time_factor:=2', 'a double is written with a decimal point: 2.0'),
    ('real_time_factor:=50.0', 'out of range'),
])
def test_a_parameter_of_the_wrong_type_or_range_is_one_clear_error(setting, reason):
    # rclpy raises from declare_parameter; every node's main turns it into one line
    process = NodeProcess('sim_cell', module_command(
        'bubble_sim.sim_cell_node', '--ros-args', '-p', setting))
    assert process.wait(60) == 1
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and reason in errors[0], process.output
    assert 'real_time_factor' in errors[0] and 'Traceback' not in process.output
