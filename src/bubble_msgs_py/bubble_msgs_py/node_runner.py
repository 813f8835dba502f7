"""The Jazzy `main()` pattern shared by every executable: init, spin, clean shutdown."""

import argparse
import math
import re
import signal
import sys
import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from threadpoolctl import threadpool_limits

NODE_BLAS_THREADS = 1  # numpy's BLAS threads in each node (see spin_node)
SPIN_POLL_S = 0.02  # the longest spin_until's executor waits in one spin (s)


def cli_args(argv=None):
    """Return the command-line arguments without the `--ros-args ...` part."""
    return remove_ros_args(sys.argv if argv is None else argv)[1:]


def parse_node_args(prog, description, parameters, argv=None):
    """Parse a node's command line: only `--help` of its own, ROS arguments pass through.

    `parameters`, the node's `ParameterSpec`s, are listed in the help with how to set them
    (`--ros-args -p name:=value`).
    """
    lines = [f'  {spec.name} (default {spec.default!r}{_range_text(spec)}): '
             f'{spec.description}' for spec in parameters]
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='ROS parameters (set with --ros-args -p NAME:=VALUE):\n' + '\n'.join(lines))
    return parser.parse_args(cli_args(argv))


def _range_text(spec):
    if spec.choices is not None:
        return f', one of {", ".join(spec.choices)}'
    if spec.pattern is not None:
        return f', matching {spec.pattern}'
    return '' if spec.bounds is None else f', from {spec.bounds[0]!r} to {spec.bounds[1]!r}'


def parameter_descriptor(spec):
    """Return the rcl_interfaces ParameterDescriptor of a `ParameterSpec`.

    Bounds become an integer range for an integer default, a floating-point one for a
    float default; rclpy then refuses a value outside them when the node declares it.
    """
    descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.choices is not None:
        descriptor.additional_constraints = f'one of {", ".join(spec.choices)}'
    if spec.pattern is not None:
        descriptor.additional_constraints = f'matching {spec.pattern}'
    if spec.bounds is not None:
        low, high = spec.bounds
        if isinstance(spec.default, bool) or not isinstance(spec.default, (int, float)):
            raise TypeError(f'parameter {spec.name}: bounds need a number default')
        if isinstance(spec.default, int):
            descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
        else:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high))]
    return descriptor


def declare_parameters(node, parameters):
    """Declare a node's `ParameterSpec`s with their descriptors; return name -> value.

    A value set on the command line of the wrong type or outside the range raises
    rclpy's ParameterException here, and one outside a string parameter's choices or
    pattern a StartupError; `spin_node` turns either into one line.
    """
    for spec in parameters:
        node.declare_parameter(spec.name, spec.default, parameter_descriptor(spec))
        value = node.get_parameter(spec.name).value
        if spec.choices is not None and value not in spec.choices:
            raise StartupError(f'bad parameter: {spec.name} is {value!r}, not one of '
                               f'{", ".join(spec.choices)}')
        if spec.pattern is not None and (not isinstance(value, str)
                                         or re.fullmatch(spec.pattern, value) is None):
            raise StartupError(f'bad parameter: {spec.name} is {value!r}, which does not '
                               f'match {spec.pattern}')
    return lambda name: node.get_parameter(name).value


def spin_node(make_node, args=None, run=rclpy.spin, errors=(), on_signal=None):
    """Initialise rclpy, build a node with `make_node()`, spin it until Ctrl-C or SIGTERM.

    `run(node)` replaces the spinning for a node that drives its own loop; `errors` are
    further exception classes that end it with a one-line error. `on_signal(node, name)`,
    where given, runs on SIGINT or SIGTERM while the node can still publish (rclpy's own
    handlers would shut its context down first): the arm bridge sends its hold there. It
    runs between callbacks, never inside one: the signal only asks the spinning to stop,
    which `run(node, until)` does once `until()` is true (`spin_until`), so no callback is
    cut off half way, holding a lock or with the node's state half updated. The node is
    destroyed (its `destroy_node` runs its clean-up) and rclpy shut down on every way out.
    Returns the process exit status: 0, or 1 when the node failed to start or stopped on
    an error.
    """
    # every node of the suite shares the cores with the others: numpy's BLAS pool, one
    # thread per core and spinning in wait, would make each wait on the other processes
    threadpool_limits(limits=NODE_BLAS_THREADS, user_api='blas')
    rclpy.init(args=args, signal_handler_options=None if on_signal is None
               else SignalHandlerOptions.NO)
    node = None
    status = 0
    signalled = []

    def stop(signum, frame):
        if node is None:  # nothing to hold yet
            raise KeyboardInterrupt
        signalled.append(signal.Signals(signum).name)
    previous = {}
    if on_signal is not None:
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, stop)
    try:
        try:
            node = make_node()
        except ParameterException as err:  # a -p NAME:=VALUE of the wrong type or range
            raise StartupError(parameter_error(err)) from None
        if on_signal is None:
            run(node)
        else:
            run(node, lambda: bool(signalled))
            if signalled:
                on_signal(node, signalled[0])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, *errors) as err:
        print(f'error: {err}', file=sys.stderr)
        status = 1
    except Exception:  # noqa: B902 - sorted below
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM shut the context down while a callback was publishing: rclpy
        # raises from that publish; the shutdown asked for is what happened
    finally:
        for signum, handler in previous.items():  # a second signal: Python's own handling
            signal.signal(signum, handler)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def parameter_error(err):
    """Return the one-line text of rclpy's error for a parameter set on the command line."""
    text = ' '.join(str(err).split())
    integer = re.search(r"to '(-?\d+)' of type 'INTEGER', expecting type 'DOUBLE'", text)
    if isinstance(err, InvalidParameterTypeException) and integer:
        text += f' (a double is written with a decimal point: {integer.group(1)}.0)'
    return f'bad parameter: {text}'


def contract_publishers(node, topics):
    """Return {topic name: publisher} for contract `Topic`s, each with its type and QoS."""
    from bubble_msgs_py.msg_types import message_class
    from bubble_msgs_py.qos import to_rclpy
    return {topic.name: node.create_publisher(message_class(topic.msg_type), topic.name,
                                              to_rclpy(topic.qos)) for topic in topics}


class StartupError(Exception):
    """A node cannot start (bad argument, unreadable file); the text says why, in one line."""


def spin_until(node, predicate, timeout_s=None, what=None, error=TimeoutError):
    """Spin `node` until `predicate()`; after `timeout_s` (0 or None: never) raise `error`.

    For a node that drives its own protocol (the collector, calibrate_surface), and for
    `spin_node`'s stop on a signal: the error's text is "no `what` within `timeout_s` s".
    The executor returns to Python at least every SPIN_POLL_S, so `predicate` is checked,
    and a signal's handler runs, within that even when no callback is due.
    """
    deadline = time.monotonic() + (timeout_s or math.inf)
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    try:
        while not predicate():
            if time.monotonic() > deadline:
                raise error(f'no {what} within {timeout_s:g} s')
            executor.spin_once(timeout_sec=SPIN_POLL_S)
    finally:
        executor.remove_node(node)
