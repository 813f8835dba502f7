"""The simulated cell's state as the contract's messages, for the node and for bags.

Each function returns (Topic, message) pairs, so that `sim_cell_node` publishes and the
sample-bag generator records exactly the same messages.
"""

from bubble_msgs_py import contract
from bubble_msgs_py.camera_info import intrinsics_to_camera_info
from bubble_msgs_py.image import metres_to_depth_image, numpy_to_image
from bubble_msgs_py.point_cloud import xyz_to_point_cloud
from bubble_msgs_py.pose import (matrix_to_pose_stamped, matrix_to_transform_stamped,
                                 vector_to_wrench_stamped)
from bubble_msgs_py.se3 import invert_transform
from bubble_msgs_py.stamp import make_header
from geometry_msgs.msg import Point, PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from tf2_msgs.msg import TFMessage

MODEL_POINTS = 2048


def state_messages(observation, stamp_ns):
    """Return the arm, gripper and ground-truth messages of an `Observation`."""
    return [
        (contract.WRENCH, vector_to_wrench_stamped(observation.wrench, stamp_ns,
                                                   contract.GRASP_FRAME)),
        (contract.GRASP_POSE, matrix_to_pose_stamped(observation.grasp_pose, stamp_ns,
                                                     contract.BASE_FRAME)),
        (contract.GRIPPER_WIDTH, Float64(data=observation.width)),
        *truth_messages(observation, stamp_ns),
    ]


def driver_state_messages(observation, stamp_ns, driver):
    """Return the arm, gripper and ground-truth messages of an `Observation`, drivers' side.

    The arm and gripper as the real drivers publish them (flange pose, sensor-frame wrench,
    finger joint states), through a `bubble_sim.driver.DriverInterface`. The flange is on
    /tf as well, base_link -> tool0, as a real arm's robot_state_publisher has it.
    """
    flange = driver.flange_pose(observation.grasp_pose)
    return [
        (contract.TF, TFMessage(transforms=[matrix_to_transform_stamped(
            flange, stamp_ns, contract.BASE_FRAME, contract.FLANGE_FRAME)])),
        (contract.SENSOR_WRENCH, vector_to_wrench_stamped(
            driver.sensor_wrench(observation.wrench), stamp_ns, contract.FORCE_SENSOR_FRAME)),
        (contract.FLANGE_POSE, matrix_to_pose_stamped(flange, stamp_ns, contract.BASE_FRAME)),
        (contract.GRIPPER_JOINT_STATES, JointState(
            header=make_header(stamp_ns), name=list(driver.finger_joints),
            position=driver.finger_positions(observation.width))),
        *truth_messages(observation, stamp_ns),
    ]


def truth_messages(observation, stamp_ns):
    """Return the ground-truth messages of an `Observation`: the tool in the grasp, its tip."""
    tip = Point(x=float(observation.tip[0]), y=float(observation.tip[1]),
                z=float(observation.tip[2]))
    return [
        (contract.SIM_TOOL_POSE, matrix_to_pose_stamped(observation.tool_pose, stamp_ns,
                                                        contract.GRASP_FRAME)),
        (contract.SIM_TOOL_TIP, PointStamped(
            header=make_header(stamp_ns, contract.SIM_WORLD_FRAME), point=tip)),
    ]


def driver_static_tf_message(driver, stamp_ns):
    """Return the /tf_static message of the fixed edge tool0 -> ft_sensor, from the mounting.

    It is the edge a robot description gives, as a robot_state_publisher publishes it.
    """
    mounting = driver.mounting
    flange_to_sensor = mounting.flange_to_grasp @ invert_transform(mounting.sensor_to_grasp)
    return (contract.TF_STATIC, TFMessage(transforms=[matrix_to_transform_stamped(
        flange_to_sensor, stamp_ns, contract.FLANGE_FRAME, contract.FORCE_SENSOR_FRAME)]))


def depth_messages(cell, frames, stamp_ns):
    """Return camera_info and depth image messages of both bubbles' rendered frames."""
    messages = []
    for side, (depth, _) in frames.items():
        frame = contract.CAMERA_FRAMES[side]
        messages.append((contract.CAMERA_INFO[side],
                         intrinsics_to_camera_info(cell.intrinsics, stamp_ns, frame)))
        messages.append((contract.DEPTH_IMAGE[side],
                         metres_to_depth_image(depth, '32FC1', stamp_ns, frame)))
    return messages


def ir_messages(cell, frames, stamp_ns):
    """Return the mono16 dot-pattern images of both bubbles for rendered frames."""
    return [(contract.IR_IMAGE[side], numpy_to_image(image, contract.IR_ENCODING, stamp_ns,
                                                     contract.CAMERA_FRAMES[side]))
            for side, image in cell.render_ir(frames).items()]


def board_message(cell, stamp_ns):
    """Return the board camera's image message."""
    return (contract.SIM_BOARD_IMAGE, numpy_to_image(cell.render_board(), 'rgb8', stamp_ns,
                                                     contract.BOARD_CAMERA_FRAME))


def model_message(cell, stamp_ns):
    """Return the grasped tool's model cloud message (tool frame)."""
    return (contract.TOOL_MODEL, xyz_to_point_cloud(cell.tool.model_points(MODEL_POINTS),
                                                    stamp_ns, contract.TOOL_FRAME))


def in_grasp_message(in_grasp):
    """Return the /sim/tool_in_grasp message."""
    return (contract.SIM_TOOL_IN_GRASP, Bool(data=bool(in_grasp)))


class StreamSchedule:
    """Decides when each stream is due at its rate, in simulated time."""

    def __init__(self):
        self._next = {}

    def due(self, stream, rate_hz, now_ns):
        """Return True if `stream` (at `rate_hz`; 0 is off) is due at `now_ns`."""
        if rate_hz <= 0:
            return False
        due = self._next.get(stream, 0)
        if now_ns < due:
            return False
        # keep the rate on average; after a stall, restart from now rather than burst
        self._next[stream] = max(due + int(1e9 / rate_hz), now_ns)
        return True

    def clear(self):
        self._next.clear()
