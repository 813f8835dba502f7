"""`fault_injector`: republish one topic with drops, delays, duplicates, reordering, a blackout.

    fault_injector --ros-args -p topic:=/tool/pose -p output:=/faulty/tool/pose \
        -p drop:=0.2 -p duplicate:=0.1 -p reorder:=0.1 -p delay:=0.05 \
        -p blackout_start:=5.0 -p blackout_duration:=4.0

Put it between a publisher and a subscriber by remapping the subscriber onto `output`
(`--ros-args -r /tool/pose:=/faulty/tool/pose`). Messages pass as bytes, so any type
works; `type` is needed only for a topic outside the contract. The QoS is the contract's
for the topic (reliable otherwise). Publishes, on ~/state (latched String), 'flowing' or
'blackout' whenever that changes, and its counts on /diagnostics.
"""

import time

from bubble_msgs_py import contract
from bubble_msgs_py.contract import ContractError, DEFAULT_QOS, LATCHED_QOS
from bubble_msgs_py.faults import FaultInjector, FaultPlan
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, OK
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import ParameterSpec, SEED_RANGE
from bubble_msgs_py.qos import to_rclpy
from rclpy.node import Node
from std_msgs.msg import String

PROBABILITY = (0.0, 1.0)
SECONDS = (0.0, 3600.0)
PARAMETERS = [
    ParameterSpec('topic', '', 'the topic to read'),
    ParameterSpec('output', '', "where to republish it; empty: '/faulty' + topic"),
    ParameterSpec('type', '', 'message type, e.g. geometry_msgs/msg/PoseStamped (contract '
                  'topics: known)'),
    ParameterSpec('drop', 0.0, 'probability that a message is dropped', PROBABILITY),
    ParameterSpec('duplicate', 0.0, 'probability that a message is sent twice', PROBABILITY),
    ParameterSpec('reorder', 0.0,
                  'probability that a message is held back to follow the next one',
                  PROBABILITY),
    ParameterSpec('delay', 0.0, 'added latency of every message (s)', SECONDS),
    ParameterSpec('blackout_start', 0.0,
                  'seconds after the first message when nothing gets through', SECONDS),
    ParameterSpec('blackout_duration', 0.0, 'how long the blackout lasts (s); 0: none',
                  SECONDS),
    ParameterSpec('seed', 0, 'seeds the faults', SEED_RANGE),
]


class FaultInjectorNode(Node):
    """Republishes one topic through a `FaultInjector`."""

    def __init__(self):
        super().__init__('fault_injector')
        value = declare_parameters(self, PARAMETERS)
        topic = value('topic')
        if not topic:
            raise StartupError('set the topic to read: -p topic:=/name')
        known = contract.topic_by_name(topic)
        type_name = value('type') or (known.msg_type if known else '')
        if not type_name:
            raise StartupError(f'{topic} is not a contract topic: give -p type:=pkg/msg/Type')
        try:
            msg_class = message_class(type_name)
            self.injector = FaultInjector(FaultPlan(
                value('drop'), value('duplicate'), value('reorder'), value('delay'),
                value('blackout_start'), value('blackout_duration'), value('seed')))
        except (ContractError, ValueError) as err:
            raise StartupError(str(err)) from None
        qos = to_rclpy(known.qos if known else DEFAULT_QOS)
        self.output = value('output') or '/faulty' + topic
        self.publisher = self.create_publisher(msg_class, self.output, qos)
        self.create_subscription(msg_class, topic, self._on_message, qos, raw=True)
        self.state_pub = self.create_publisher(String, '~/state', to_rclpy(LATCHED_QOS))
        self.pub = contract_publishers(self, [contract.DIAGNOSTICS])
        self.state = None
        self.create_timer(0.002, self._send_due)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'{topic} -> {self.output} with {self.injector.plan}')

    def _on_message(self, data):
        self.injector.receive(time.monotonic(), data)

    def _send_due(self):
        now = time.monotonic()
        state = 'blackout' if self.injector.in_blackout(now) else 'flowing'
        if state != self.state:
            self.state = state
            self.state_pub.publish(String(data=state))
        for data in self.injector.due(now):
            self.publisher.publish(data)  # serialized bytes pass as they came

    def _publish_diagnostics(self):
        status = diagnostic_status('fault_injector', OK, self.state or 'waiting',
                                   self.injector.counts)
        self.pub[contract.DIAGNOSTICS.name].publish(
            diagnostic_array([status], self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('fault_injector', __doc__.split('\n')[0], PARAMETERS, argv)
    return spin_node(FaultInjectorNode, argv)


if __name__ == '__main__':
    raise SystemExit(main())
