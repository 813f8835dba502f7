"""tf2_msgs and control_msgs: upstream's types, over real DDS.

Off the cell interfaces/build.py builds both from their definitions into the environment
(PyPI has no wheels of them); on the cell they are apt's. Either way their type hashes must
be upstream's (jazzy), or a node here and a node of the cell would not match on /tf or on a
gripper action, and the messages and actions must cross Fast DDS between rclpy nodes.
"""

import ctypes
import json
import os
from pathlib import Path
import subprocess
import sys

from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Time
from control_msgs.action import GripperCommand, ParallelGripperCommand
from control_msgs.msg import GripperCommand as GripperCommandMsg
from geometry_msgs.msg import TransformStamped
from helpers import spin_until
import pytest
from rclpy.action import ActionClient, ActionServer
from rclpy.node import Node
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TF2Error, TFMessage

REPO = Path(__file__).resolve().parents[1]
BUILD = REPO / 'interfaces' / 'build.py'

# Upstream's type hashes (RIHS01) of the jazzy definitions, as a cell's nodes announce them.
UPSTREAM = {
    'tf2_msgs/msg/TFMessage':
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087',
    'tf2_msgs/msg/TF2Error':
        'RIHS01_db2485e7d6a0ec75bf087e058ee45df682acc3a621ca7780503d10aac141809a',
    'tf2_msgs/action/LookupTransform':
        'RIHS01_0b8adf6bc0b5958879e3265b41a457e03558fe523890a81252c70eba97a82c5d',
    'control_msgs/msg/GripperCommand':
        'RIHS01_57eb8f326c9889ca8bb34ead82cc94cc09bf6bc5c3b6c09546dca3a00b589890',
    'control_msgs/action/GripperCommand':
        'RIHS01_e17c0e644eccf14bea84a0a93e0977182872c2eb7873ca6694900059b46dbc84',
    'control_msgs/action/ParallelGripperCommand':
        'RIHS01_adfd3c1ebe8abc38ebcc0e454b6423d291d4010dd5697d14eca5b9be4726ae18',
}
TIMEOUT = 20.0


class _TypeHash(ctypes.Structure):
    # rosidl_type_hash_t (rosidl_runtime_c/type_hash.h)
    _fields_ = [('version', ctypes.c_uint8), ('value', ctypes.c_uint8 * 32)]


def prefixes():
    """Return the install prefixes to look in: AMENT_PREFIX_PATH's (the cell), then the venv."""
    paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [Path(p) for p in paths] + [Path(sys.prefix)]


def type_description(type_name):
    """Return the generated type description (<prefix>/share/<pkg>/<kind>/<Name>.json)."""
    package, kind, name = type_name.split('/')
    for prefix in prefixes():
        path = prefix / 'share' / package / kind / f'{name}.json'
        if path.is_file():
            return json.loads(path.read_text())
    raise FileNotFoundError(f'no type description of {type_name} under {prefixes()}')


def description_hashes(type_name):
    """Return {type name: hash string} of a type's description and those it references."""
    return {h['type_name']: h['hash_string']
            for h in type_description(type_name)['type_hashes']}


def compiled_hash(type_name):
    """Return the hash compiled into the type's C library (what rmw puts in discovery)."""
    package, kind, name = type_name.split('/')
    library = ctypes.CDLL(f'lib{package}__rosidl_generator_c.so')
    function = getattr(library, f'{package}__{kind}__{name}__get_type_hash')
    function.restype = ctypes.POINTER(_TypeHash)
    function.argtypes = [ctypes.c_void_p]
    found = function(None).contents
    return f'RIHS{found.version:02}_{bytes(found.value).hex()}'


@pytest.mark.parametrize('type_name', sorted(UPSTREAM))
def test_the_type_description_has_upstreams_hash(type_name):
    assert type_description(type_name)['type_hashes'][0] == {
        'type_name': type_name, 'hash_string': UPSTREAM[type_name]}


@pytest.mark.parametrize('type_name', sorted(UPSTREAM))
def test_the_compiled_type_support_has_upstreams_hash(type_name):
    assert compiled_hash(type_name) == UPSTREAM[type_name]


def test_the_definitions_are_upstreams_field_for_field():
    assert TFMessage.get_fields_and_field_types() == {
        'transforms': 'sequence<geometry_msgs/TransformStamped>'}
    assert TF2Error.get_fields_and_field_types() == {'error': 'uint8', 'error_string': 'string'}
    assert [TF2Error.NO_ERRORS, TF2Error.LOOKUP_ERROR, TF2Error.CONNECTIVITY_ERROR,
            TF2Error.EXTRAPOLATION_ERROR, TF2Error.INVALID_ARGUMENT_ERROR,
            TF2Error.TIMEOUT_ERROR, TF2Error.TRANSFORM_ERROR] == list(range(7))
    assert GripperCommandMsg.get_fields_and_field_types() == {
        'position': 'double', 'max_effort': 'double'}
    assert GripperCommand.Goal.get_fields_and_field_types() == {
        'command': 'control_msgs/GripperCommand'}
    outcome = {'position': 'double', 'effort': 'double', 'stalled': 'boolean',
               'reached_goal': 'boolean'}
    assert GripperCommand.Result.get_fields_and_field_types() == outcome
    assert GripperCommand.Feedback.get_fields_and_field_types() == outcome
    assert ParallelGripperCommand.Goal.get_fields_and_field_types() == {
        'command': 'sensor_msgs/JointState'}
    assert ParallelGripperCommand.Result.get_fields_and_field_types() == {
        'state': 'sensor_msgs/JointState', 'stalled': 'boolean', 'reached_goal': 'boolean'}
    assert ParallelGripperCommand.Feedback.get_fields_and_field_types() == {
        'state': 'sensor_msgs/JointState'}


def test_the_installed_build_is_that_of_the_definitions():
    stamp = Path(sys.prefix) / '.interfaces-stamp'
    if not stamp.exists():
        pytest.skip('not built by interfaces/build.py here (apt provides them on the cell)')
    result = subprocess.run([sys.executable, str(BUILD), '--venv', sys.prefix, '--check'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture
def nodes(rclpy_context):
    """Yield two nodes of one context (make_node(name)), destroyed afterwards."""
    made = []

    def make_node(name):
        made.append(Node(name, context=rclpy_context))
        return made[-1]

    yield make_node
    for node in made:
        node.destroy_node()


def announced_hash(node, topic):
    """Return the type hash that discovery shows for the topic's publisher (None: none yet)."""
    infos = node.get_publishers_info_by_topic(topic)
    return str(infos[0].topic_type_hash) if infos else None


@pytest.mark.ros
def test_discovery_shows_upstreams_hashes(nodes):
    talker, listener = nodes('interfaces_talker'), nodes('interfaces_listener')
    talker.create_publisher(TFMessage, '/interfaces_test/tf', 10)
    talker.create_publisher(GripperCommandMsg, '/interfaces_test/gripper_command', 10)
    servers = {
        'control_msgs/action/GripperCommand':
            ActionServer(talker, GripperCommand, '/interfaces_test/gripper', lambda g: None),
        'control_msgs/action/ParallelGripperCommand':
            ActionServer(talker, ParallelGripperCommand, '/interfaces_test/parallel',
                         lambda g: None),
    }
    topics = {'/interfaces_test/tf': 'tf2_msgs/msg/TFMessage',
              '/interfaces_test/gripper_command': 'control_msgs/msg/GripperCommand'}
    feedback = {'/interfaces_test/gripper/_action/feedback': 'control_msgs/action/GripperCommand',
                '/interfaces_test/parallel/_action/feedback':
                    'control_msgs/action/ParallelGripperCommand'}
    assert spin_until([talker, listener], lambda: all(
        announced_hash(listener, t) for t in [*topics, *feedback]), TIMEOUT)
    for topic, type_name in topics.items():
        assert announced_hash(listener, topic) == UPSTREAM[type_name], topic
    for topic, action in feedback.items():
        # an action's own hash is in no discovery data: its feedback topic's is, and that
        # is the one of the action's description, whose hash is upstream's (tests above)
        expected = description_hashes(action)[f'{action}_FeedbackMessage']
        assert announced_hash(listener, topic) == expected, topic
    for server in servers.values():
        server.destroy()


def transform(child, x, stamp):
    """Return a TransformStamped base -> child, translated by x (m)."""
    message = TransformStamped()
    message.header.stamp = stamp
    message.header.frame_id = 'base'
    message.child_frame_id = child
    message.transform.translation.x = x
    message.transform.rotation.w = 1.0
    return message


@pytest.mark.ros
def test_a_tf_message_crosses_dds_between_two_nodes(nodes):
    talker, listener = nodes('tf_talker'), nodes('tf_listener')
    received = []
    listener.create_subscription(TFMessage, '/interfaces_test/tf_flow', received.append, 10)
    publisher = talker.create_publisher(TFMessage, '/interfaces_test/tf_flow', 10)
    stamp = Time(sec=12, nanosec=345)
    sent = TFMessage(transforms=[transform('finger', 0.25, stamp), transform('tool', -1.5, stamp)])
    talker.create_timer(0.05, lambda: publisher.publish(sent))
    assert spin_until([talker, listener], lambda: received, TIMEOUT)
    message = received[0]
    assert [t.child_frame_id for t in message.transforms] == ['finger', 'tool']
    assert [t.transform.translation.x for t in message.transforms] == [0.25, -1.5]
    assert message.transforms[0].header.stamp == stamp
    assert message.transforms[1].transform.rotation.w == 1.0


def gripper_command_case():
    """Return (action, goal, execute, check) for a GripperCommand round trip."""
    goal = GripperCommand.Goal()
    goal.command.position, goal.command.max_effort = 0.04, 30.0

    def execute(handle):
        command = handle.request.command
        state = {'position': command.position, 'effort': command.max_effort / 2,
                 'stalled': False, 'reached_goal': True}
        handle.publish_feedback(GripperCommand.Feedback(**state))
        handle.succeed()
        return GripperCommand.Result(**state)

    def check(result, feedback):
        assert (result.position, result.effort) == (0.04, 15.0)
        assert result.reached_goal and not result.stalled
        assert all(f.position == 0.04 for f in feedback)

    return GripperCommand, goal, execute, check


def parallel_gripper_command_case():
    """Return (action, goal, execute, check) for a ParallelGripperCommand round trip."""
    goal = ParallelGripperCommand.Goal(command=JointState(
        name=['left_finger_joint', 'right_finger_joint'], position=[0.02, 0.02],
        effort=[10.0, 10.0]))

    def execute(handle):
        command = handle.request.command
        state = JointState(name=list(command.name), position=list(command.position),
                           velocity=[0.0] * len(command.name), effort=list(command.effort))
        handle.publish_feedback(ParallelGripperCommand.Feedback(state=state))
        handle.succeed()
        return ParallelGripperCommand.Result(state=state, stalled=True, reached_goal=False)

    def check(result, feedback):
        assert list(result.state.name) == ['left_finger_joint', 'right_finger_joint']
        assert list(result.state.position) == [0.02, 0.02]
        assert list(result.state.effort) == [10.0, 10.0]
        assert result.stalled and not result.reached_goal
        assert all(list(f.state.position) == [0.02, 0.02] for f in feedback)

    return ParallelGripperCommand, goal, execute, check


@pytest.mark.ros
@pytest.mark.parametrize('case', [gripper_command_case, parallel_gripper_command_case])
def test_a_gripper_action_gets_its_result_over_dds(nodes, case):
    action, goal, execute, check = case()
    server_node, client_node = nodes('gripper_server'), nodes('gripper_client')
    name = f'/interfaces_test/{action.__name__}'
    server = ActionServer(server_node, action, name, execute)
    client = ActionClient(client_node, action, name)
    both = [server_node, client_node]
    assert spin_until(both, client.server_is_ready, TIMEOUT)
    # the feedback subscription sees the server's publisher before the goal goes out
    assert spin_until(both, lambda: client_node.count_publishers(f'{name}/_action/feedback'),
                      TIMEOUT)
    feedback = []
    sent = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    assert spin_until(both, sent.done, TIMEOUT)
    handle = sent.result()
    assert handle.accepted
    result = handle.get_result_async()
    assert spin_until(both, result.done, TIMEOUT)
    assert result.result().status == GoalStatus.STATUS_SUCCEEDED
    assert spin_until(both, lambda: feedback, TIMEOUT)
    check(result.result().result, feedback)
    client.destroy()
    server.destroy()
