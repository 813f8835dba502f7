"""`bag_play`: publish a bag's messages on their topics with the recorded timing.

Stands in for `ros2 bag play` off the cell and takes its common arguments:

    bag_play BAG [--rate 2.0] [--loop] [--topics /a /b] [--start-offset 1.5]
                 [-d 1.0] [--remap /old:=/new ...] [--reliable]

Messages go out as recorded bytes, never decoded, on publishers whose QoS follows the
offers recorded in the bag; `--reliable` makes every publisher reliable instead, so that a
reliable subscriber (an evaluation that must see every frame) misses none: a best-effort
stream drops frames whenever the receiver falls behind. At the end of the bag it waits (up
to `DRAIN_TIMEOUT_S`) until reliable subscribers have every message. Killed recordings (no
metadata) play too, from what `BagReader` salvages.
"""

import argparse
import dataclasses
import time

from bubble_msgs_py.bag import BagError, BagReader
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.node_runner import cli_args
from bubble_msgs_py.qos import adapt_to_offers, to_rclpy
from bubble_msgs_py.stamp import NS_PER_S
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

# Longest single sleep, so that Ctrl-C and SIGTERM are noticed promptly.
MAX_SLEEP_S = 0.1
# At the end of the bag, how long reliable subscribers get to acknowledge every message, and
# how long the publishers' writer threads (Fast DDS publishes asynchronously) get to send
# the last best-effort ones: a process that exits right after its last publish loses it.
DRAIN_TIMEOUT_S = 5.0
LINGER_S = 0.5


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='bag_play', description='Play back a rosbag2 bag (MCAP storage).')
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('-r', '--rate', type=float, default=1.0,
                        help='playback speed factor (default 1.0)')
    parser.add_argument('-l', '--loop', action='store_true', help='play the bag in a loop')
    parser.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                        help='play only these topics')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='start this many seconds into the bag')
    parser.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                        help='wait this long before playing (lets subscribers connect)')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='publish topic FROM as TO')
    parser.add_argument('--reliable', action='store_true',
                        help='publish every topic reliable, whatever the recorded QoS')
    args = parser.parse_args(argv)
    if args.rate <= 0:
        parser.error('--rate must be positive')
    if args.start_offset < 0 or args.delay < 0:
        parser.error('--start-offset and --delay cannot be negative')
    try:
        args.remap = dict(item.split(':=', 1) for item in args.remap)
    except ValueError:
        parser.error('--remap takes FROM:=TO pairs')
    return args


class BagPlayer(Node):
    """Publishes the messages of a bag at their recorded pace (scaled by `rate`)."""

    def __init__(self, reader, args):
        super().__init__('bag_player')
        self._reader, self._args = reader, args
        self._topics = args.topics if args.topics else sorted(reader.topics)
        self._replay_publishers = {}
        for topic in self._topics:
            info = reader.topics[topic]
            spec = adapt_to_offers(info.offered_qos)
            if args.reliable:
                spec = dataclasses.replace(spec, reliability='reliable')
            qos = to_rclpy(spec)
            name = args.remap.get(topic, topic)
            self._replay_publishers[topic] = self.create_publisher(
                message_class(info.msg_type), name, qos)
        self.published = 0

    def play_once(self):
        """Publish the bag once, in time order; return False if interrupted."""
        first = None
        start_wall = None
        offset_ns = int(self._args.start_offset * NS_PER_S)
        for message in self._reader.messages(self._topics, raw=True):
            if first is None:
                first = message.timestamp_ns
            elapsed_bag_ns = message.timestamp_ns - first - offset_ns
            if elapsed_bag_ns < 0:
                continue
            if start_wall is None:
                start_wall = time.monotonic()
            due = start_wall + elapsed_bag_ns / NS_PER_S / self._args.rate
            if not _sleep_until(due):
                return False
            self._replay_publishers[message.topic].publish(message.data)
            self.published += 1
        return True

    def drain(self):
        """Wait until the published messages are delivered (see DRAIN_TIMEOUT_S, LINGER_S).

        Returns False where a reliable subscriber has not acknowledged them all in time.
        """
        timeout = Duration(seconds=DRAIN_TIMEOUT_S)
        # every publisher waited for, not only those up to the first that timed out
        acked = [publisher.wait_for_all_acked(timeout)
                 for publisher in self._replay_publishers.values()]
        _sleep_until(time.monotonic() + LINGER_S)
        return all(acked)


def _sleep_until(deadline):
    while rclpy.ok():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return True
        time.sleep(min(remaining, MAX_SLEEP_S))
    return False


def main(argv=None):
    args = parse_args(cli_args(argv))
    try:
        reader = BagReader(args.bag)
        if args.topics:
            missing = sorted(set(args.topics) - set(reader.topics))
            if missing:
                raise BagError(f'{args.bag}: no topic(s) {missing} in the bag')
    except BagError as err:
        print(f'error: {err}', flush=True)
        return 1
    for note in reader.warnings:
        print(f'warning: {note}', flush=True)
    rclpy.init()
    player = None
    status = 0
    try:
        player = BagPlayer(reader, args)
        if _sleep_until(time.monotonic() + args.delay):
            while player.play_once() and args.loop:
                pass
            if rclpy.ok() and not player.drain():
                print('warning: a reliable subscriber did not acknowledge every message in '
                      f'{DRAIN_TIMEOUT_S:g} s', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (BagError, ContractError) as err:
        print(f'error: {err}', flush=True)
        status = 1
    finally:
        if player is not None:
            print(f'bag_play: published {player.published} messages from {args.bag}',
                  flush=True)
            player.destroy_node()
        reader.close()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    raise SystemExit(main())
