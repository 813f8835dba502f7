"""One step path: the controller node over DDS and the in-process harness act alike.

Recorded inputs through the `controller` node and through the experiments' harness give
the same commands. The inputs are three settled observations of the simulated cell as the
perception nodes publish them (state, tactile signature, imprint, tool pose estimate), the
second with its imprint cut to a few points and no estimate, as when the grip has opened
off the tool. The
node takes them over DDS as on the cell (blocking: each observation sent once the cell is
still after the node's command); the harness (bubble_experiments.cell_perception.HarnessStep,
step_decision.core_action, MembraneController) takes the same messages decoded, with the
same seed. Both must act on the same estimate, cap the grip on the lost imprint alike and
send the same actions.
"""

import json
import math
import time

from bubble_dynamics.checkpoint import load_checkpoint, shipped_checkpoint
from bubble_experiments.cell_perception import CellPerception, HarnessStep
from bubble_mppi.controller import ControllerParams, MembraneController
from bubble_mppi.costs import make_goal
from bubble_mppi.step_decision import core_action
from bubble_msgs_py import contract
from bubble_msgs_py.action import commands_to_action
from bubble_msgs_py.action_space import action_space
from bubble_msgs_py.calibration import calibration_path, load_calibration
from bubble_msgs_py.camera_info import intrinsics_to_camera_info
from bubble_msgs_py.cell_limits import load_surface, load_task_frame
from bubble_msgs_py.decoders import decode
from bubble_msgs_py.image import metres_to_depth_image, numpy_to_image
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.point_cloud import xyz_to_point_cloud
from bubble_msgs_py.pose import matrix_to_pose_stamped, vector_to_wrench_stamped
from bubble_msgs_py.process_group import module_command, NodeProcess, ros_args
from bubble_msgs_py.qos import to_rclpy
from bubble_perception.signature import MembraneSignature
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64, String

GOAL_DEG, SEED, SAMPLES = 70.0, 3, 20
LOST = 1  # the observation whose imprint is lost
LOST_POINTS = 5  # fewer than a pose needs (PoseEstimatorParams.min_imprint_points)
STATE_PERIOD_S = 0.02  # the arm's and gripper's state, 50 Hz
OBSERVATION_DELAY_S, OBSERVATION_PERIOD_S = 0.5, 0.3  # after a command; then repeated
TIMEOUT_S = 120.0


def recorded_inputs():
    """Return (static messages {topic: msg}, [observation {topic: msg}]) of a pivoting run."""
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20',
                                    initial_angle=math.radians(20.0),
                                    initial_grasp_angle=math.radians(25.0)), seed=2)
    perception = CellPerception(cell, seed=2)
    static = {contract.TOOL_MODEL.name: xyz_to_point_cloud(
        perception.model_points, 0, contract.TOOL_FRAME)}
    for side in contract.SIDES:
        frame_id = contract.CAMERA_FRAMES[side]
        static[contract.REFERENCE_DEPTH[side].name] = metres_to_depth_image(
            perception.undistorted(cell.empty_depth(side)), '32FC1', 0, frame_id)
        static[contract.CAMERA_INFO[side].name] = intrinsics_to_camera_info(
            cell.intrinsics, 0, frame_id)
    cell.run_until_settled()
    observations = []
    for index in range(3):
        frame, observation, _ = perception.observe()
        points = frame.imprint.points[0][frame.imprint.mask[0]].numpy()
        estimate = perception.estimate
        pose = estimate.transform[0].numpy() if bool(estimate.valid[0]) else None
        assert pose is not None, 'the recorded run lost its imprint by itself'
        if index == LOST:
            points, pose = points[:LOST_POINTS], None
        messages = {
            contract.WRENCH.name: vector_to_wrench_stamped(observation.wrench, 0,
                                                           contract.GRASP_FRAME),
            contract.GRASP_POSE.name: matrix_to_pose_stamped(observation.grasp_pose, 0,
                                                             contract.BASE_FRAME),
            contract.GRIPPER_WIDTH.name: Float64(data=float(observation.width)),
            contract.TACTILE.name: numpy_to_image(
                np.ascontiguousarray(np.moveaxis(frame.tactile.numpy(), 0, -1)),
                contract.TACTILE_ENCODING, 0, contract.GRASP_FRAME),
            contract.IMPRINT.name: xyz_to_point_cloud(points, 0, contract.GRASP_FRAME)}
        if pose is not None:
            messages[contract.TOOL_POSE.name] = matrix_to_pose_stamped(pose, 0,
                                                                       contract.GRASP_FRAME)
        observations.append(messages)
        # the cell moves on as a controller would move it: toward the goal, the grip kept
        action = cell.space.clamp(np.array([observation.width, 0.0, -0.005, 0.01]))
        cell.command(action)
        cell.run_until_settled()
    return static, observations


def by_topic(topic, messages):
    return decode(topic, messages[topic.name])


def harness_actions(static, observations):
    """Return [(action (4,), pose_current)] of the in-process harness on the recorded inputs."""
    model, _ = load_checkpoint(shipped_checkpoint('pivoting', 'membrane'))
    calibration = calibration_path('')
    signature = MembraneSignature(
        {s: by_topic(contract.CAMERA_INFO[s], static) for s in contract.SIDES},
        load_calibration(calibration))
    signature.set_reference({s: [by_topic(contract.REFERENCE_DEPTH[s], static)]
                             for s in contract.SIDES})
    goal = make_goal('pivoting', math.radians(GOAL_DEG), surface=load_surface(calibration))
    space = action_space('pivoting')
    core = MembraneController(model, by_topic(contract.TOOL_MODEL, static), space, goal,
                              signature, ControllerParams(num_samples=SAMPLES, seed=SEED),
                              task_frame=load_task_frame(calibration))
    step, actions = HarnessStep('pivoting'), []
    for messages in observations:
        pose = (by_topic(contract.TOOL_POSE, messages)
                if contract.TOOL_POSE.name in messages else None)
        decision = step.take(by_topic(contract.WRENCH, messages),
                             by_topic(contract.GRASP_POSE, messages),
                             by_topic(contract.GRIPPER_WIDTH, messages),
                             by_topic(contract.TACTILE, messages),
                             len(by_topic(contract.IMPRINT, messages)), pose,
                             math.radians(GOAL_DEG))
        assert decision.act, decision.reason
        actions.append((core_action(core, space, step.latest, decision),
                        decision.pose_current))
        step.commanded()
        step.settled()
    return actions


class Feeder(Node):
    """Publishes the recorded inputs as the perception nodes and drivers would."""

    def __init__(self, context, static, observations):
        super().__init__('step_path_feeder', context=context)
        self.pubs = {}
        for name in {*static, *observations[0], contract.TOOL_POSE.name}:
            topic = contract.topic_by_name(name)
            self.pubs[name] = self.create_publisher(message_class(topic.msg_type), name,
                                                    to_rclpy(topic.qos))
        self.static, self.observations = static, observations
        self.index, self.commands, self.steps = 0, {}, []
        self.commanded_at = None  # monotonic time of the last command pair
        for topic in (contract.GRIPPER_WIDTH_CMD, contract.CARTESIAN_DELTA_CMD):
            self.create_subscription(message_class(topic.msg_type), topic.name,
                                     lambda msg, t=topic.name: self._on_command(t, msg),
                                     to_rclpy(topic.qos))
        self.create_subscription(String, contract.CONTROLLER_STEP.name,
                                 lambda msg: self.steps.append(json.loads(msg.data)),
                                 to_rclpy(contract.CONTROLLER_STEP.qos))
        self.received = []  # actions (4,) in order
        self._last_observation = -math.inf
        self._publish(self.static)
        self.create_timer(STATE_PERIOD_S, self._stream)

    def _publish(self, messages, names=None):
        stamp = self.get_clock().now().to_msg()
        for name, msg in messages.items():
            if names is not None and name not in names:
                continue
            if hasattr(msg, 'header'):
                msg.header.stamp = stamp
            self.pubs[name].publish(msg)

    def _on_command(self, topic, msg):
        self.commands[topic] = msg
        if len(self.commands) == 2:
            self.received.append(commands_to_action(
                self.commands[contract.GRIPPER_WIDTH_CMD.name],
                self.commands[contract.CARTESIAN_DELTA_CMD.name]))
            self.commands = {}
            self.index += 1
            self.commanded_at = time.monotonic()

    def _stream(self):
        if self.index >= len(self.observations):
            return
        messages = self.observations[self.index]
        self._publish(messages, {contract.WRENCH.name, contract.GRASP_POSE.name,
                                 contract.GRIPPER_WIDTH.name})
        now = time.monotonic()
        if self.commanded_at is not None and now - self.commanded_at < OBSERVATION_DELAY_S:
            return  # the cell settling: its observation comes once it is still
        if now - self._last_observation >= OBSERVATION_PERIOD_S:
            self._last_observation = now
            self._publish({k: v for k, v in self.static.items()
                           if 'camera_info' in k})
            self._publish(messages, {contract.TACTILE.name, contract.IMPRINT.name,
                                     contract.TOOL_POSE.name})


def node_actions(context, static, observations):
    """Return ([action (4,)], [step record]) of the controller node on the recorded inputs."""
    process = NodeProcess('controller', module_command(
        'bubble_mppi.controller_node', *ros_args({
            'task': 'pivoting', 'model': 'membrane', 'goal_angle_deg': GOAL_DEG,
            'num_samples': SAMPLES, 'seed': SEED, 'autostart': True,
            'max_steps': len(observations)})))
    feeder = Feeder(context, static, observations)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(feeder)
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while (len(feeder.received) < len(observations) or
               len(feeder.steps) < len(observations)) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert len(feeder.received) == len(observations), process.output[-3000:]
        assert 'Traceback' not in process.output
        return feeder.received, feeder.steps
    finally:
        executor.remove_node(feeder)
        feeder.destroy_node()
        process.stop()


@pytest.mark.ros
def test_the_node_and_the_harness_send_the_same_commands_on_the_same_inputs(rclpy_context):
    static, observations = recorded_inputs()
    harness = harness_actions(static, observations)
    sent, records = node_actions(rclpy_context, static, observations)
    assert [current for _, current in harness] == [True, False, True]
    assert [record['pose_current'] for record in records] == [True, False, True]
    for index, ((expected, _), action) in enumerate(zip(harness, sent)):
        np.testing.assert_allclose(action, expected, atol=1e-6, err_msg=f'action {index}')
    # the lost imprint kept the grip from opening past the episode's first width
    first_width = decode(contract.GRIPPER_WIDTH, observations[0][contract.GRIPPER_WIDTH.name])
    assert sent[LOST][0] <= first_width + 1e-9
