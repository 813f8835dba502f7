"""`bag_record`: subscribe to topics and write them into a rosbag2 MCAP bag.

Stands in for `ros2 bag record` off the cell and takes its common arguments:

    bag_record -o DIR /topic_a /topic_b      # or --topics /topic_a /topic_b
    bag_record -a -o DIR                     # every topic, as it appears
    bag_record --preset cell -o DIR          # what training and replay need from a cell
    bag_record --preset cell --list          # those topics, for `ros2 bag record`

Each topic is subscribed once a publisher of it is discovered, with QoS adapted to the
publishers' offers (as rosbag2 does), and its messages are stored serialized, as
received, stamped with the receive time. Chunks reach the file at least every
`--flush-interval` seconds; SIGINT or SIGTERM closes the bag properly, and after a
SIGKILL `BagReader` still recovers every flushed chunk.
"""

import argparse
from collections import Counter
from functools import partial
import re
import time

from bubble_msgs_py.bag import BagError, BagWriter
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.drivers import CAMERAS, DEFAULT_CAMERA, record_preset, RECORD_PRESETS
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import cli_args, spin_node, StartupError
from bubble_msgs_py.qos import adapt_to_offers, from_rclpy, to_rclpy
from rclpy.node import Node

# Recorded only when named: ROS's own bookkeeping topics.
HIDDEN_BY_DEFAULT = ('/rosout', '/parameter_events')
DISCOVERY_PERIOD_S = 0.5
PROGRESS_PERIOD_S = 5.0


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='bag_record', description='Record topics into a rosbag2 bag (MCAP storage).')
    parser.add_argument('topic_list', nargs='*', metavar='TOPIC', help='topics to record')
    parser.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                        help='topics to record (same as the positional form)')
    parser.add_argument('-a', '--all', action='store_true', help='record every topic')
    parser.add_argument('--preset', choices=RECORD_PRESETS, default=None,
                        help="also record a preset's topics: 'cell' (a real cell's drivers, "
                             "/tf, commands) or 'sim' (the simulated cell, ground truth)")
    parser.add_argument('--camera', choices=tuple(CAMERAS), default=DEFAULT_CAMERA,
                        help="the depth cameras' driver family of --preset cell "
                             '(default %(default)s)')
    parser.add_argument('--list', action='store_true',
                        help='print the topics to record, one per line, and exit')
    parser.add_argument('-e', '--regex', default=None,
                        help='also record topics matching this regular expression')
    parser.add_argument('-x', '--exclude-regex', default=None,
                        help='do not record topics matching this regular expression')
    parser.add_argument('-o', '--output', default=None,
                        help='bag directory to create (default: rosbag2_<date>-<time>)')
    parser.add_argument('-s', '--storage', default='mcap', choices=['mcap'],
                        help='storage plugin; only mcap is available off the cell')
    parser.add_argument('--include-hidden-topics', action='store_true',
                        help='with --all or --regex, also record /rosout and /parameter_events')
    parser.add_argument('--no-compression', action='store_true',
                        help='store MCAP chunks uncompressed (default: zstd)')
    parser.add_argument('--flush-interval', type=float, default=1.0, metavar='S',
                        help='longest time a message stays in memory before it reaches the '
                             'file, seconds (default 1.0)')
    args = parser.parse_args(argv)
    preset = record_preset(args.preset, args.camera) if args.preset else []
    args.topics = list(dict.fromkeys(args.topic_list + args.topics + preset))
    if not (args.topics or args.all or args.regex):
        parser.error('name topics to record, or use --all, --regex or --preset')
    if args.output is None:
        args.output = time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    return args


class BagRecorder(Node):
    """Subscribes to the wanted topics as they appear and writes every message to a bag."""

    def __init__(self, args):
        super().__init__('bag_recorder')
        self._args = args
        self._include = re.compile(args.regex) if args.regex else None
        self._exclude = re.compile(args.exclude_regex) if args.exclude_regex else None
        try:
            self._writer = BagWriter(args.output, compress=not args.no_compression,
                                     flush_period_s=args.flush_interval)
        except BagError as err:
            raise StartupError(err) from None
        self._recorded = {}
        self._skipped = set()
        self.counts = Counter()
        self._discover()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(PROGRESS_PERIOD_S, self._report)
        self.get_logger().info(f'recording to {args.output}')

    def _wanted(self, topic):
        if topic in self._args.topics:
            return True
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if topic in HIDDEN_BY_DEFAULT and not self._args.include_hidden_topics:
            return False
        return self._args.all or bool(self._include and self._include.search(topic))

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._skipped or not self._wanted(topic):
                continue
            msg_type = types[0]
            offers = [from_rclpy(info.qos_profile)
                      for info in self.get_publishers_info_by_topic(topic)]
            if not offers:
                continue  # a subscriber only; wait for a publisher to learn its QoS
            try:
                msg_class = message_class(msg_type)
                self._writer.add_topic(topic, msg_type, offers)
            except (ContractError, BagError) as err:
                self.get_logger().warning(f'not recording {topic}: {err}')
                self._skipped.add(topic)
                continue
            self._recorded[topic] = self.create_subscription(
                msg_class, topic, partial(self._on_message, topic),
                to_rclpy(adapt_to_offers(offers)), raw=True)
            self.get_logger().info(f'subscribed to {topic} [{msg_type}]')

    def _on_message(self, topic, data):
        self._writer.write(topic, self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def _report(self):
        if self.counts:
            self.get_logger().info(f'{sum(self.counts.values())} messages on '
                                   f'{len(self.counts)} topics so far')

    def destroy_node(self):
        self._writer.close()
        total = sum(self.counts.values())
        print(f'bag_record: wrote {total} messages on {len(self._recorded)} topics to '
              f'{self._args.output}', flush=True)
        for topic in sorted(self._recorded):
            print(f'  {topic}: {self.counts[topic]}', flush=True)
        super().destroy_node()


def main(argv=None):
    args = parse_args(cli_args(argv))
    if args.list:
        print('\n'.join(args.topics))
        return 0
    return spin_node(lambda: BagRecorder(args))


if __name__ == '__main__':
    raise SystemExit(main())
