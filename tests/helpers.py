"""Helpers shared by the tests: in-process collectors over real rclpy, parameter-file checks."""

from pathlib import Path
import time

from bubble_msgs_py.qos import to_rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
import yaml


class Collector(Node):
    """A node that keeps every message it receives on one topic."""

    def __init__(self, context, msg_class, topic, qos_spec, name='test_collector', raw=False):
        super().__init__(name, context=context)
        self.messages = []
        self.subscription = self.create_subscription(
            msg_class, topic, self.messages.append, to_rclpy(qos_spec), raw=raw)


def spin_until(nodes, predicate, timeout):
    """Spin a node (or a list of nodes) until `predicate()` holds or `timeout` seconds pass.

    Returns predicate().
    """
    nodes = nodes if isinstance(nodes, (list, tuple)) else [nodes]
    executor = SingleThreadedExecutor(context=nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while not predicate() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown()
    return predicate()


# the state each transition leads to, to tell a lost answer from a refusal
REACHES = {Transition.TRANSITION_CONFIGURE: 'inactive', Transition.TRANSITION_ACTIVATE: 'active',
           Transition.TRANSITION_DEACTIVATE: 'inactive'}


def lifecycle_transition(nodes, change, get_state, transition_id):
    """Ask for a transition; return whether the node made it.

    On a loaded machine a service's first answer can be lost (the server answers before
    it has matched the client's reader): then the node's state says.
    """
    assert change.wait_for_service(20)
    future = change.call_async(ChangeState.Request(transition=Transition(id=transition_id)))
    if spin_until(nodes, future.done, 10):
        return future.result().success
    state = get_state.call_async(GetState.Request())
    assert spin_until(nodes, state.done, 20)
    return state.result().current_state.label == REACHES[transition_id]


def parameter_file_problems(path, parameters):
    """Return what is wrong with a node's parameter file, one line each ([]: nothing).

    The file must hold, keyed /** (so that it serves the node under any name or
    namespace), exactly the node's `parameters` in their order, each with its default of
    the same type: a YAML 1 where the node declares 1.0 is refused by ROS, and a
    parameter the node does not declare is ignored by it without a word.
    """
    document = yaml.safe_load(Path(path).read_text())
    if list(document) != ['/**'] or list(document['/**']) != ['ros__parameters']:
        return [f'keys {list(document)}: not /** -> ros__parameters']
    listed = document['/**']['ros__parameters']
    declared = {spec.name: spec.default for spec in parameters}
    problems = [f'{name}: not declared by the node' for name in listed if name not in declared]
    problems += [f'{name}: missing' for name in declared if name not in listed]
    if not problems and list(listed) != list(declared):
        problems.append('not in the order the node declares them')
    problems += [f'{name}: {listed[name]!r}, the node declares {default!r}'
                 for name, default in declared.items() if name in listed
                 and (type(listed[name]) is not type(default) or listed[name] != default)]
    return problems
