"""Helpers shared by the tests: in-process collectors over real rclpy."""

import time

from bubble_msgs_py.qos import to_rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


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
