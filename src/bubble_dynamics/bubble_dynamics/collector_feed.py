"""`collector_feed`: tell the collector that the tool is in the gripper.

On the cell a person feeds the tool between sequences, while the collector waits with the
gripper open; once the tool is in, this names it and lets the collection go on:

    collector_feed --tool stick_22 [--tool-id S22-B]

It sets the collector's `tool` parameter (with --tool) and `tool_id` (with --tool-id: the
copy's own label or serial), then calls its `~/tool_fed`
(std_srvs/Trigger) and prints the answer on one line: exit status 0 on success, 1 with
one 'error:' line when the service is not there within --timeout or refuses.
"""

import argparse
import time

from bubble_msgs_py.node_runner import cli_args
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import ExternalShutdownException
from std_srvs.srv import Trigger


class FeedError(Exception):
    """The feed did not go through; the message says why."""


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='collector_feed',
        description="Name the tool just fed (--tool) and call the collector's ~/tool_fed.")
    parser.add_argument('--tool', default=None, metavar='NAME',
                        help="sets the collector's tool parameter first")
    parser.add_argument('--tool-id', default=None, metavar='ID',
                        help="sets the collector's tool_id parameter first (a label or serial)")
    parser.add_argument('--node', default='/collector', help='the collector node')
    parser.add_argument('--timeout', type=float, default=10.0, metavar='S',
                        help='seconds to wait for each service and answer (default 10)')
    return parser.parse_args(argv)


def _call(node, client, request, timeout):
    deadline = time.monotonic() + timeout
    if not client.wait_for_service(timeout_sec=timeout):
        raise FeedError(f'no service {client.srv_name} within {timeout:g} s')
    future = client.call_async(request)
    while not future.done():
        if time.monotonic() > deadline:
            raise FeedError(f'no answer from {client.srv_name} within {timeout:g} s')
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.result()


def set_tool(node, name, tool, timeout, parameter='tool'):
    """Set the string parameter `parameter` of the node `name`; FeedError if refused."""
    client = node.create_client(SetParameters, f'{name}/set_parameters')
    value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=tool)
    request = SetParameters.Request(parameters=[Parameter(name=parameter, value=value)])
    result = _call(node, client, request, timeout).results[0]
    if not result.successful:
        raise FeedError(f'{name} refused {parameter} {tool!r}: {result.reason}')


def feed(node, name, timeout):
    """Call `name`/tool_fed; return its message; FeedError if refused."""
    client = node.create_client(Trigger, f'{name}/tool_fed')
    response = _call(node, client, Trigger.Request(), timeout)
    if not response.success:
        raise FeedError(f'{name} refused: {response.message}')
    return response.message


def main(argv=None):
    args = parse_args(cli_args(argv))
    name = '/' + args.node.strip('/')
    rclpy.init()
    node = rclpy.create_node('collector_feed')
    status = 1
    try:
        if args.tool is not None:
            set_tool(node, name, args.tool, args.timeout)
        if args.tool_id is not None:
            set_tool(node, name, args.tool_id, args.timeout, 'tool_id')
        print(f'collector_feed: {feed(node, name, args.timeout)}', flush=True)
        status = 0
    except FeedError as err:
        print(f'error: {err}', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    raise SystemExit(main())
