"""The controller as a managed node, as separate processes: nothing commands unless active.

The closed loop (sim_cell, deformation, pose_estimator, controller with the Jacobian model)
runs with the controller's `autostart` false, and the test drives its lifecycle through
/controller/change_state as `ros2 lifecycle set` does. While it holds, the tool pose
estimates keep coming, so an active controller would command: its silence is its state's.
The controller stamps its commands and its /diagnostics with its own clock, and those
stamps order what it sent against the transitions whatever the delivery's delays.
"""

from contextlib import contextmanager
import time

from bubble_dynamics.checkpoint import load_checkpoint, save_checkpoint, shipped_checkpoint
from bubble_experiments.closed_loop import ClosedLoop
from bubble_msgs_py.contract import (CARTESIAN_DELTA_CMD, DIAGNOSTICS, GRIPPER_WIDTH_CMD,
                                     TOOL_POSE)
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.process_group import module_command, NodeProcess, ros_args
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import time_to_ns
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64

SIM = {'task': 'pivoting', 'tool': 'marker_20', 'seed': 2, 'initial_angle_deg': 20.0,
       'initial_grasp_angle_deg': 25.0}
# the goal is the feed angle, and these tests watch the commands: never hold there
CONTROLLER = {'task': 'pivoting', 'model': 'jacobian', 'goal_angle_deg': 20.0, 'seed': 0,
              'goal_tolerance_deg': 0.0, 'autostart': False}
HOLD_REPORTS = 3  # diagnostics reports (one a second) a holding controller must stay silent
TIMEOUT = 120.0


class Lifecycle:
    """/controller/change_state and /controller/get_state from a node spun by `spin_until`."""

    def __init__(self, node, spin_until):
        self.spin_until = spin_until
        self.change = node.create_client(ChangeState, '/controller/change_state')
        self.get = node.create_client(GetState, '/controller/get_state')

    def _call(self, client, request):
        assert client.wait_for_service(timeout_sec=TIMEOUT), client.srv_name
        future = client.call_async(request)
        assert self.spin_until(future.done, TIMEOUT), f'no answer from {client.srv_name}'
        return future.result()

    def state(self):
        return self._call(self.get, GetState.Request()).current_state.id

    def transition(self, label):
        """Return whether a lifecycle transition succeeded; `label`: 'configure', 'activate'.

        By label, as `ros2 lifecycle set` does: one not available from the current state
        is refused.
        """
        return self._call(self.change, ChangeState.Request(
            transition=Transition(label=label))).success


@pytest.mark.ros
def test_the_controller_commands_only_between_activate_and_deactivate():
    with ClosedLoop(SIM, CONTROLLER) as loop:
        watcher = loop.watcher
        reports, deltas, widths, estimates = [], [], [], []

        def on_diagnostics(msg):
            reports.extend((time_to_ns(msg.header.stamp), status.message)
                           for status in msg.status if status.name == 'controller')
        watcher.create_subscription(DiagnosticArray, DIAGNOSTICS.name, on_diagnostics,
                                    to_rclpy(DIAGNOSTICS.qos))
        watcher.create_subscription(
            TransformStamped, CARTESIAN_DELTA_CMD.name,
            lambda msg: deltas.append(time_to_ns(msg.header.stamp)),
            to_rclpy(CARTESIAN_DELTA_CMD.qos))
        watcher.create_subscription(Float64, GRIPPER_WIDTH_CMD.name, widths.append,
                                    to_rclpy(GRIPPER_WIDTH_CMD.qos))
        watcher.create_subscription(message_class(TOOL_POSE.msg_type), TOOL_POSE.name,
                                    lambda msg: estimates.append(time.monotonic()),
                                    to_rclpy(TOOL_POSE.qos))
        lifecycle = Lifecycle(watcher, loop.spin_until)

        def holds(state, since_ns):
            """Return whether `state` was reported HOLD_REPORTS times after `since_ns`.

            The tool pose estimates must still be coming at the end.
            """
            def done():
                stamps = [stamp for stamp, message in reports
                          if message == state and stamp > since_ns]
                return len(stamps) >= HOLD_REPORTS and estimates and \
                    time.monotonic() - estimates[-1] < 1.0
            return loop.spin_until(done, TIMEOUT)

        def now_ns():
            return watcher.get_clock().now().nanoseconds

        def output():
            return loop.processes['controller'].output[-3000:]

        assert loop.start_with_empty_membranes(commanding=False), watcher.reporting
        assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert loop.spin_until(lambda: len(estimates) >= 5, TIMEOUT), 'no tool pose estimates'
        assert holds('unconfigured', now_ns()), (reports[-5:], output())
        assert not deltas and not widths and not watcher.steps

        assert lifecycle.transition('configure'), output()
        assert lifecycle.state() == State.PRIMARY_STATE_INACTIVE
        # configured, it has its command publishers: once the watcher hears them, silence
        # is the controller's, not discovery's
        assert loop.spin_until(lambda: all(
            watcher.count_publishers(topic.name) > 0
            for topic in (GRIPPER_WIDTH_CMD, CARTESIAN_DELTA_CMD)), TIMEOUT)
        assert holds('inactive', now_ns()), (reports[-5:], output())
        assert not deltas and not widths and not watcher.steps

        assert lifecycle.transition('activate'), output()
        assert lifecycle.state() == State.PRIMARY_STATE_ACTIVE
        assert loop.spin_until(lambda: len(deltas) >= 2, TIMEOUT), output()

        assert lifecycle.transition('deactivate'), output()
        deactivated = now_ns()
        assert lifecycle.state() == State.PRIMARY_STATE_INACTIVE
        sent = len(deltas)
        assert holds('inactive', deactivated), (reports[-5:], output())
        assert max(deltas) < deactivated, 'a command stamped after the deactivation'
        assert len(widths) == len(deltas) == sent, (len(widths), len(deltas), sent)

        # activated again: it acts afresh, nothing from before the activation is re-sent
        asked = now_ns()
        assert lifecycle.transition('activate'), output()
        assert loop.spin_until(lambda: len(deltas) > sent, TIMEOUT), output()
        assert all(stamp > asked for stamp in deltas[sent:]), (asked, deltas[sent:])


def lone_controller(*parameters):
    """Start a controller with no cell around it, the Jacobian model, `parameters` on top."""
    return NodeProcess('controller', module_command('bubble_mppi.controller_node', *ros_args(
        {'model': 'jacobian', **dict(parameters)})))


@contextmanager
def lone_lifecycle(context, *parameters):
    """Yield (process, Lifecycle, probe node) of a lone controller waiting unconfigured."""
    process = lone_controller(*parameters)
    node = Node('lifecycle_probe', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_until(predicate, timeout):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return predicate()
    try:
        assert process.wait_for_line('unconfigured: `ros2 lifecycle set', TIMEOUT), \
            process.output
        yield process, Lifecycle(node, spin_until), node
        assert process.process.poll() is None, process.output  # still there, waiting
        assert 'Traceback' not in process.output
    finally:
        node.destroy_node()
        process.stop()


@pytest.mark.ros
def test_a_configure_with_a_missing_checkpoint_fails_and_the_controller_stays_unconfigured(
        rclpy_context, tmp_path):
    missing = tmp_path / 'missing.pt'
    with lone_lifecycle(rclpy_context, ('checkpoint', missing)) as (process, lifecycle, _):
        assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not lifecycle.transition('configure')
        assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
        line = process.wait_for_line('configure failed', 10.0)
        assert line and str(missing) in line, process.output
        assert not lifecycle.transition('activate')  # not from unconfigured


@pytest.mark.ros
def test_a_readout_asked_of_a_checkpoint_without_one_fails_the_configure_in_one_line(
        rclpy_context, tmp_path):
    model, _ = load_checkpoint(shipped_checkpoint('pivoting', 'membrane'))
    model.readout = None  # as a checkpoint trained before the pose readout
    path = save_checkpoint(tmp_path / 'no_readout.pt', model, 'pivoting')
    with lone_lifecycle(rclpy_context, ('model', 'membrane'), ('checkpoint', path),
                        ('predicted_pose', 'readout')) as (process, lifecycle, _):
        assert not lifecycle.transition('configure')
        assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
        line = process.wait_for_line('configure failed', 10.0)
        assert line and 'no trained pose readout' in line and str(path) in line, \
            process.output


@pytest.mark.ros
def test_cleanup_drops_the_command_publishers_and_the_controller_configures_again(
        rclpy_context):
    with lone_lifecycle(rclpy_context) as (process, lifecycle, node):
        def publishers(count):
            return lifecycle.spin_until(lambda: all(
                node.count_publishers(topic.name) == count
                for topic in (GRIPPER_WIDTH_CMD, CARTESIAN_DELTA_CMD)), TIMEOUT)
        assert lifecycle.transition('configure'), process.output
        assert publishers(1)
        assert lifecycle.transition('cleanup'), process.output
        assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert publishers(0)
        for transition in ('configure', 'activate', 'deactivate', 'activate'):
            assert lifecycle.transition(transition), (transition, process.output)
        assert lifecycle.state() == State.PRIMARY_STATE_ACTIVE
        assert publishers(1)


@pytest.mark.ros
def test_with_autostart_a_missing_checkpoint_ends_the_controller_in_one_line(tmp_path):
    missing = tmp_path / 'missing.pt'
    process = lone_controller(('checkpoint', missing), ('autostart', True))
    assert process.wait(TIMEOUT) == 1, process.output
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and 'configure failed' in errors[0], process.output
    assert str(missing) in errors[0] and 'Traceback' not in process.output
