"""Managed (lifecycle) nodes: nothing commands the cell until a person activates it.

`ManagedNode` is an rclpy `LifecycleNode` (`/<node>/change_state`, `/<node>/get_state`)
whose transitions call `configure_node`, `activate_node`, `deactivate_node` and
`cleanup_node`. A `StartupError` raised while configuring fails the transition with its one
line on the log, and the node stays unconfigured. Commands go out on lifecycle publishers
(`create_lifecycle_publisher`), which publish only while the node is active.

A node starts unconfigured, waiting for `ros2 lifecycle set /<node> configure` and
`... activate`, unless its `autostart` parameter is true: the demo, the tests and the
simulated-cell setups set it, and a node that cannot configure then exits with the line.
"""

from bubble_msgs_py.node_runner import spin_until, StartupError
from bubble_msgs_py.parameters import ParameterSpec
import rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

AUTOSTART = ParameterSpec(
    'autostart', False, 'configure and activate at start-up; false: wait for '
    '`ros2 lifecycle set /<node> configure` and `activate`')

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class ManagedNode(LifecycleNode):
    """A lifecycle node whose transitions are plain methods; see the module docstring."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.transition_error = None
        # rclpy raises inside the service (and the node dies) for a transition id that the
        # current state does not offer; a request by label is refused cleanly
        service = self._service_change_state
        change_state = service.callback

        def refuse_unavailable(request, response):
            offered = {t[0] for t in self._state_machine.available_transitions}
            if not request.transition.label and request.transition.id not in offered:
                self.get_logger().warning(
                    f'transition {request.transition.id} refused: not available from '
                    f'{self.lifecycle_state()}')
                response.success = False
                return response
            return change_state(request, response)
        service.callback = refuse_unavailable

    def configure_node(self):
        """Load files and models, make publishers; raise StartupError with one line."""

    def activate_node(self):
        """Start commanding; raise StartupError to refuse."""

    def deactivate_node(self):
        """Hold: stop commanding (lifecycle publishers stop on their own)."""

    def cleanup_node(self):
        """Forget what `configure_node` loaded."""

    def on_configure(self, state):
        return self._transition('configure', self.configure_node)

    def on_activate(self, state):
        result = self._transition('activate', self.activate_node)
        return super().on_activate(state) if result == SUCCESS else result

    def on_deactivate(self, state):
        result = self._transition('deactivate', self.deactivate_node)
        return super().on_deactivate(state) if result == SUCCESS else result

    def on_cleanup(self, state):
        return self._transition('cleanup', self.cleanup_node)

    def _transition(self, name, method):
        try:
            method()
        except StartupError as err:
            self.transition_error = f'{name} failed: {err}'
            self.get_logger().error(self.transition_error)
            return FAILURE
        self.transition_error = None
        return SUCCESS

    def lifecycle_state(self):
        """Return the lifecycle state's label: 'unconfigured', 'inactive', 'active', ..."""
        return self._state_machine.current_state[1]

    def is_active(self):
        """Return whether the node is in the active state."""
        return self.lifecycle_state() == 'active'


def start_managed(node, autostart, activate=True):
    """Configure and activate `node` now if `autostart`; else log how to.

    `activate` False: configure only; the node activates itself when it can (the arm
    bridge, once the arm is measured).

    Raises:
        StartupError: autostart and a transition failed; its one line.
    """
    if not autostart:
        name = node.get_fully_qualified_name()
        node.get_logger().info(f'unconfigured: `ros2 lifecycle set {name} configure`, '
                               'then `activate`')
        return
    triggers = (node.trigger_configure, node.trigger_activate)[:2 if activate else 1]
    for trigger in triggers:
        if trigger() != SUCCESS:
            raise StartupError(node.transition_error or 'lifecycle transition failed')


def spin_managed(node, activate=True, until=None):
    """`spin_node`'s run for a managed node: start it as its `autostart` says, then spin.

    `until`: spin only until it returns true (`spin_node`'s stop on a signal).
    """
    start_managed(node, node.get_parameter(AUTOSTART.name).value, activate)
    if until is None:
        rclpy.spin(node)
    else:
        spin_until(node, until)
