"""The cell's interface contract: every topic, frame id, QoS profile and unit, in one place.

This is the topic table of docs/design.md as code. Every node takes these names as
defaults and lets the user remap them. Units are SI on every topic: metres, radians,
newtons, seconds. The paper's millimetres are for humans only.

Image sizes follow the ROS convention `width x height`: the PicoFlexx depth image is
224 x 171, so its numpy array has shape (171, 224). The deformation map is 175 x 140
(array (140, 175)) and the tactile signature 25 x 20 (array (20, 25), two channels).

The grasp frame (`grasp_frame`) sits midway between the two membranes. Its x axis is the
grasp axis, pointing from the left bubble to the right one; y and z span the grasp plane,
z pointing up, away from the table and board. The paper's planar actions (dy, dz, dphi)
are a translation in that plane and a rotation phi about x.

A Cartesian delta (`/arm/cartesian_delta_cmd`) moves the arm's *commanded* equilibrium,
never its measured pose: under impedance control the measured pose sits off the equilibrium
by the contact force over the stiffness, so a delta composed with the measured pose would
add that offset again at every step and walk the grasp into the table. The equilibrium
starts at the measured pose when the arm bridge is activated and is reset to it after
every hold; a delta D (T_grasp_grasp', in the grasp frame) takes the grasp equilibrium E
(T_base_grasp) to E @ D.

Real drivers speak of the flange (or end-effector link) in the base frame and of a wrench
in the force sensor's frame; the arm bridge (`bubble_bringup`) turns those into the
contract's grasp pose and grasp-frame wrench through the fixed flange -> grasp and
sensor -> grasp transforms of the calibration YAML. The frame ids below are the defaults of
every node's frame parameters.

QoS is described here as plain data (`QosSpec`) so that this module needs no rclpy;
`bubble_msgs_py.qos` turns it into rclpy and rosbag2 profiles.
"""

from dataclasses import dataclass


class ContractError(ValueError):
    """A message or value that breaks the interface contract; the text says what and why."""


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain data.

    reliability: 'reliable' or 'best_effort'; durability: 'volatile' or 'transient_local';
    depth: the keep-last history depth.
    """

    reliability: str
    durability: str
    depth: int


# Sensor streams: a late frame is worth less than the next one.
SENSOR_QOS = QosSpec('best_effort', 'volatile', 5)
# Commands must arrive, in order.
COMMAND_QOS = QosSpec('reliable', 'volatile', 10)
# Latched data (tool geometry, goals): a late joiner gets the last value.
LATCHED_QOS = QosSpec('reliable', 'transient_local', 1)
# Large camera images exceed the ~0.5 MB that best-effort Fast DDS delivers in one piece.
LARGE_IMAGE_QOS = QosSpec('reliable', 'volatile', 2)
# ROS 2's own default, used by /diagnostics.
DEFAULT_QOS = QosSpec('reliable', 'volatile', 10)


@dataclass(frozen=True)
class Topic:
    """One row of the topic table: default name, ROS 2 interface type, QoS, unit."""

    name: str
    msg_type: str
    qos: QosSpec
    unit: str
    description: str


# Frame ids.
GRASP_FRAME = 'grasp_frame'
BASE_FRAME = 'base_link'
# ROS-Industrial's name for the arm's flange; the arm drivers' end-effector link
FLANGE_FRAME = 'tool0'
FORCE_SENSOR_FRAME = 'ft_sensor'
TOOL_FRAME = 'tool'
CAMERA_FRAMES = {
    'left': 'bubble_left_camera_optical_frame',
    'right': 'bubble_right_camera_optical_frame',
}
BOARD_CAMERA_FRAME = 'board_camera_optical_frame'
# the simulated cell's own world: the table or board top z = 0, the grasp plane x = 0
# (`bubble_sim.placement` stands it in base_link); its truth topics' frame
SIM_WORLD_FRAME = 'sim_world'
SIDES = ('left', 'right')

# Image geometry (width, height) in pixels.
DEPTH_SIZE = (224, 171)
DEFORMATION_SIZE = (175, 140)
TACTILE_SIZE = (25, 20)
TACTILE_POOLING = 7

# Encodings.
DEPTH_ENCODINGS = ('32FC1', '16UC1')
DEFORMATION_ENCODING = '32FC1'
TACTILE_ENCODING = '32FC2'
IR_ENCODING = 'mono16'
# what IR readers accept: pico_flexx_driver's mono16, pmd-royale-ros's 8-bit grey image
IR_ENCODINGS = ('mono16', 'mono8')


def _per_side(pattern, msg_type, qos, unit, description):
    return {
        side: Topic(pattern.format(side=side), msg_type, qos, unit, description)
        for side in SIDES
    }


DEPTH_IMAGE = _per_side(
    '/bubbles/{side}/depth/image_raw', 'sensor_msgs/msg/Image', SENSOR_QOS, 'm',
    '224x171 32FC1 metres (16UC1 millimetres accepted); 0 or NaN marks an invalid pixel')
CAMERA_INFO = _per_side(
    '/bubbles/{side}/depth/camera_info', 'sensor_msgs/msg/CameraInfo', SENSOR_QOS, 'px',
    'intrinsics for back-projection, and the lens model (D) of a distorted image')
DEFORMATION = _per_side(
    '/bubbles/{side}/deformation', 'sensor_msgs/msg/Image', SENSOR_QOS, 'm',
    '175x140 32FC1 metres, positive toward the camera')
IR_IMAGE = _per_side(
    '/bubbles/{side}/ir/image_raw', 'sensor_msgs/msg/Image', SENSOR_QOS, '1',
    'mono16 (mono8 accepted) infrared image of the membrane dot pattern (sensor '
    'evaluation)')

REFERENCE_DEPTH = _per_side(
    '/bubbles/{side}/depth/reference', 'sensor_msgs/msg/Image', LATCHED_QOS, 'm',
    '224x171 32FC1 metres: the undeformed membrane the deformation node measures against')

TACTILE = Topic(
    '/bubbles/tactile', 'sensor_msgs/msg/Image', SENSOR_QOS, 'm',
    '25x20 32FC2; channel 0 left, 1 right; the model input')
IMPRINT = Topic(
    '/bubbles/imprint', 'sensor_msgs/msg/PointCloud2', SENSOR_QOS, 'm',
    'xyz float32 in grasp_frame')
WRENCH = Topic(
    '/arm/wrench', 'geometry_msgs/msg/WrenchStamped', SENSOR_QOS, 'N, N m',
    'external wrench at the grasp frame')
GRASP_POSE = Topic(
    '/arm/grasp_pose', 'geometry_msgs/msg/PoseStamped', SENSOR_QOS, 'm',
    'grasp frame in the arm base frame')
GRIPPER_WIDTH = Topic(
    '/gripper/width', 'std_msgs/msg/Float64', SENSOR_QOS, 'm', 'measured grasp width')
TOOL_POSE = Topic(
    '/tool/pose', 'geometry_msgs/msg/PoseStamped', SENSOR_QOS, 'm',
    'estimated tool pose in grasp_frame')
TOOL_MODEL = Topic(
    '/tool/model', 'sensor_msgs/msg/PointCloud2', LATCHED_QOS, 'm',
    'the grasped tool geometry, xyz float32 in the tool frame')
TOOL_IN_CONTACT = Topic(
    '/tool/in_contact', 'std_msgs/msg/Bool', SENSOR_QOS, '1',
    'the pose estimator contact decision')
GRIPPER_WIDTH_CMD = Topic(
    '/gripper/width_cmd', 'std_msgs/msg/Float64', COMMAND_QOS, 'm', 'commanded grasp width')
CARTESIAN_DELTA_CMD = Topic(
    '/arm/cartesian_delta_cmd', 'geometry_msgs/msg/TransformStamped', COMMAND_QOS, 'm, rad',
    'relative motion of the grasp frame, expressed in it')
CONTROLLER_GOAL = Topic(
    '/controller/goal', 'geometry_msgs/msg/PoseStamped', LATCHED_QOS, 'm',
    'goal tool pose in grasp_frame')
CONTROLLER_STEP = Topic(
    '/controller/step', 'std_msgs/msg/String', DEFAULT_QOS, '-',
    'one JSON object per action sent: action, estimate, the predicted angle, timings')
COLLECTOR_MARKER = Topic(
    '/collector/marker', 'std_msgs/msg/String', DEFAULT_QOS, '-',
    'collection markers, one JSON object each')
DIAGNOSTICS = Topic(
    '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', DEFAULT_QOS, '-',
    'per-node health and stage timings')
SIM_TOOL_POSE = Topic(
    '/sim/tool_pose', 'geometry_msgs/msg/PoseStamped', SENSOR_QOS, 'm',
    'simulated cell only: ground-truth tool pose in grasp_frame')
SIM_TOOL_TIP = Topic(
    '/sim/tool_tip', 'geometry_msgs/msg/PointStamped', SENSOR_QOS, 'm',
    "simulated cell only: ground-truth lowest point of the tool (the marker's nib) in "
    'sim_world, where the board is z = 0')
SIM_TOOL_IN_GRASP = Topic(
    '/sim/tool_in_grasp', 'std_msgs/msg/Bool', LATCHED_QOS, '1',
    'simulated cell only: false once the tool has left the grasp (slipped out or dropped)')
SIM_BOARD_IMAGE = Topic(
    '/sim/board/image_raw', 'sensor_msgs/msg/Image', LARGE_IMAGE_QOS, '1',
    'simulated cell only: top-down camera view of the drawing board')

# The drivers' side of the arm and gripper bridges (`bubble_bringup`): remapped on the cell
# to what each driver takes and publishes.
FLANGE_POSE = Topic(
    '/arm/flange_pose', 'geometry_msgs/msg/PoseStamped', SENSOR_QOS, 'm',
    'driver: measured pose of the flange in the base frame')
SENSOR_WRENCH = Topic(
    '/arm/sensor_wrench', 'geometry_msgs/msg/WrenchStamped', SENSOR_QOS, 'N, N m',
    "driver: measured external wrench in the force sensor's frame, about its origin")
TARGET_POSE = Topic(
    '/arm/target_pose', 'geometry_msgs/msg/PoseStamped', COMMAND_QOS, 'm',
    'arm bridge, pose backend: target (equilibrium) pose of the flange in the base frame')
TARGET_TWIST = Topic(
    '/arm/target_twist', 'geometry_msgs/msg/TwistStamped', COMMAND_QOS, 'm/s, rad/s',
    'arm bridge, twist backend: flange velocity in the base frame')
ARM_HELD = Topic(
    '/arm/held', 'std_msgs/msg/Bool', LATCHED_QOS, '1',
    'arm bridge: true while its gate holds (the cause is on /diagnostics), and once it has '
    'stopped; the gripper bridge commands nothing while it is')
GRIPPER_JOINT_STATES = Topic(
    '/gripper/joint_states', 'sensor_msgs/msg/JointState', SENSOR_QOS, 'm or mm',
    "driver: the fingers' joint positions")
GRIPPER_TRAJECTORY = Topic(
    '/gripper/joint_trajectory', 'trajectory_msgs/msg/JointTrajectory', COMMAND_QOS,
    'm or mm', 'gripper bridge, joint_trajectory backend: finger positions for a position '
    'controller')

# The transform tree as a cell publishes it (robot_state_publisher and the drivers): the arm
# bridge follows the flange on it (`pose_source` tf), and a cell's bags hold it, read through
# rosbags' type store (`bubble_msgs_py.bag.typestore`).
TF = Topic('/tf', 'tf2_msgs/msg/TFMessage', DEFAULT_QOS, 'm',
           "the transform tree's moving edges")
TF_STATIC = Topic('/tf_static', 'tf2_msgs/msg/TFMessage', LATCHED_QOS, 'm',
                  "the transform tree's fixed edges")

CLOCK = Topic(
    '/clock', 'rosgraph_msgs/msg/Clock', QosSpec('best_effort', 'volatile', 1), 's',
    'simulated cell only: simulated time, for nodes run with use_sim_time')

# std_srvs/Trigger services: the nodes' private `~/reset`, `~/drop_tool` and
# `~/capture_reference` under their default node names.
SIM_CELL_RESET = '/sim_cell/reset'
SIM_CELL_DROP_TOOL = '/sim_cell/drop_tool'
CAPTURE_REFERENCE = '/deformation/capture_reference'


def all_topics():
    """Return every topic of the contract, as a list of `Topic`."""
    topics = []
    for per_side in (DEPTH_IMAGE, CAMERA_INFO, DEFORMATION, IR_IMAGE, REFERENCE_DEPTH):
        topics.extend(per_side[side] for side in SIDES)
    topics.extend([
        TACTILE, IMPRINT, WRENCH, GRASP_POSE, GRIPPER_WIDTH, TOOL_POSE, TOOL_MODEL,
        TOOL_IN_CONTACT, GRIPPER_WIDTH_CMD, CARTESIAN_DELTA_CMD, CONTROLLER_GOAL,
        CONTROLLER_STEP, COLLECTOR_MARKER, DIAGNOSTICS, SIM_TOOL_POSE, SIM_TOOL_TIP,
        SIM_TOOL_IN_GRASP, SIM_BOARD_IMAGE, FLANGE_POSE, SENSOR_WRENCH, TARGET_POSE,
        TARGET_TWIST, ARM_HELD,
        GRIPPER_JOINT_STATES, GRIPPER_TRAJECTORY, CLOCK,
    ])
    return topics


def topic_by_name(name):
    """Return the contract's `Topic` for a default topic name, or None."""
    for topic in all_topics():
        if topic.name == name:
            return topic
    return None
