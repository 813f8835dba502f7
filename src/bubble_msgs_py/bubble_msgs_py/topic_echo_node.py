"""`topic_echo`: print a one-line summary of each message on a topic.

Stands in for `ros2 topic echo` off the cell, summarising images and clouds rather than
printing their bytes:

    topic_echo /bubbles/left/depth/image_raw --count 5

The type comes from `--type`, else from the contract, else from the ROS graph; the QoS
adapts to the publishers' offers.
"""

import argparse
import time

from bubble_msgs_py.contract import ContractError, topic_by_name
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import cli_args
from bubble_msgs_py.qos import adapt_to_offers, from_rclpy, to_rclpy
from bubble_msgs_py.summary import summarize
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='topic_echo', description='Print one-line summaries of the messages on a topic.')
    parser.add_argument('topic')
    parser.add_argument('--type', default=None, help='message type, e.g. sensor_msgs/msg/Image')
    parser.add_argument('-n', '--count', type=int, default=0,
                        help='exit after this many messages (default: run until Ctrl-C)')
    parser.add_argument('--timeout', type=float, default=0.0, metavar='S',
                        help='exit with status 1 if the count is not reached in S seconds')
    return parser.parse_args(argv)


class TopicEcho(Node):
    """Subscribes to one topic, once its type and publishers are known, and prints."""

    def __init__(self, args):
        super().__init__('topic_echo')
        self._args = args
        self.received = 0
        self._echo_subscription = None
        self.create_timer(0.2, self._try_subscribe)

    def _try_subscribe(self):
        if self._echo_subscription is not None:
            return
        topic = self._args.topic
        offers = [from_rclpy(i.qos_profile) for i in self.get_publishers_info_by_topic(topic)]
        if not offers:
            return
        known = topic_by_name(topic)
        msg_type = self._args.type or (known.msg_type if known else None)
        if msg_type is None:
            types = dict(self.get_topic_names_and_types()).get(topic)
            msg_type = types[0] if types else None
        if msg_type is None:
            return
        self._echo_subscription = self.create_subscription(
            message_class(msg_type), topic, self._on_message, to_rclpy(adapt_to_offers(offers)))

    def _on_message(self, msg):
        self.received += 1
        print(f'{self._args.topic} #{self.received} {summarize(msg)}', flush=True)

    @property
    def done(self):
        return 0 < self._args.count <= self.received


def main(argv=None):
    args = parse_args(cli_args(argv))
    rclpy.init()
    node = TopicEcho(args)
    deadline = time.monotonic() + args.timeout if args.timeout > 0 else None
    status = 0
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
            if deadline is not None and time.monotonic() > deadline:
                print(f'topic_echo: {node.received} of {args.count} messages on {args.topic} '
                      f'within {args.timeout} s', flush=True)
                status = 1
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ContractError as err:
        print(f'error: {err}', flush=True)
        status = 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    raise SystemExit(main())
