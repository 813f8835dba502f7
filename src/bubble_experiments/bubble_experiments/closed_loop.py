"""The closed loop against the simulated cell, as separate processes over DDS.

`ClosedLoop` starts `sim_cell`, `deformation`, `pose_estimator` and `controller` (there
is no `launch` off the cell), and with `interface='driver'` the simulated cell speaks the
real drivers' interfaces and `arm_bridge` and `gripper_bridge` stand between it and the
rest, as on the cell. The cell's nodes start as `bubble_bringup.cell_nodes` says, as the
launch files start them: each with its parameter file, the loop's parameters after it
(later wins). It captures the membranes' reference once every node reports,
and watches the controller's steps (/controller/step), every command it sends, every
node's /diagnostics and the simulated cell's ground truth (/sim/tool_pose). Nodes can be
killed and restarted with the same command line (the fault tests and the soak do).
`run_closed_loop` runs it for a number of actions.
"""

from dataclasses import dataclass, field
import json
import math
import signal
import tempfile
import time

from bubble_bringup import cell_nodes
from bubble_experiments.sim_collection import SIM_CELL_MODULE
from bubble_mppi.evaluation import PivotingTrial
from bubble_msgs_py import contract
from bubble_msgs_py.action import commands_to_action
from bubble_msgs_py.image import image_to_numpy
from bubble_msgs_py.pose import pose_stamped_to_matrix, tool_angle
from bubble_msgs_py.process_group import module_command, ProcessGroup, ros_args
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.stamp import time_to_ns
from bubble_perception.pose_estimator_node import IMPRINT_TOO_SMALL
from bubble_sim.placement import placed_calibration_file
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, TransformStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger

# a diagnostics report's goal (6 significant digits) is the one asked for within this
GOAL_MATCH_DEG = 0.01
NODES = ('sim_cell', 'deformation', 'pose_estimator', 'controller')
INTERFACES = ('contract', 'driver')


@dataclass
class LoopResult:
    """What a closed-loop run did: its steps, start and final true angles (deg)."""

    steps: list = field(default_factory=list)
    start_angle: float = math.nan
    final_angle: float = math.nan
    goal_angle: float = math.nan
    output: str = ''
    hold: str = ''  # why the controller held before its last action, if it did
    in_grasp: bool = None  # whether the simulated tool was in the grasp at the end
    start_tip: np.ndarray = None  # (3,) m, sim_world: the true tip before the first command
    final_tip: np.ndarray = None  # (3,) m, sim_world: the true tip at the end
    board: np.ndarray = None  # (H, W, 3) uint8: the board camera's last image, if it sends

    @property
    def final_error(self):
        return abs(self.final_angle - self.goal_angle)


class Watcher(Node):
    """Keeps the true tool angle, every controller step and command, and the diagnostics.

    `commands`: (monotonic arrival s, action (4,)) per command pair; `steps`: the step
    records with 'arrival_s', 'true_angle_deg_before', 'true_tip_before' (m, sim_world)
    and 'true_in_grasp_before' added (in blocking mode: the settled cell after the action
    before); `tip`: the latest true tip (3,), `start_tip` the last one before the first
    command; `board`: the board camera's latest image message; `diagnostics`: the latest
    {key: value} per status name (`hold()`: the controller's reason to hold, if any);
    `reporting`: who has reported; `in_grasp`: whether the simulated tool is in the grasp
    (False too before it is fed), `dropped`: whether a tool that was held has left it.
    Stamps (ns, the simulated cell's clock): `truth_stamp` of the latest ground truth,
    `reference_stamps` {side: latest reference depth}, `estimate_stamp` of the latest
    tool pose estimate, `too_small_stamp` of the latest report in which the pose estimator
    had dropped more imprints as too small than in its report before (None: none yet).
    """

    def __init__(self):
        super().__init__('closed_loop_watcher')
        self.angle, self.steps, self.reporting = None, [], set()
        self.tip = self.start_tip = self.board = None
        self.commands, self.diagnostics, self._width = [], {}, None
        self.in_grasp, self.held = None, False
        self.truth_stamp, self.estimate_stamp = None, None
        self.too_small_stamp, self._too_small = None, 0
        self.reference_stamps = dict.fromkeys(contract.SIDES)
        self.create_subscription(PoseStamped, contract.SIM_TOOL_POSE.name, self._on_truth,
                                 to_rclpy(contract.SIM_TOOL_POSE.qos))
        self.create_subscription(PoseStamped, contract.TOOL_POSE.name, self._on_estimate,
                                 to_rclpy(contract.TOOL_POSE.qos))
        self.create_subscription(PointStamped, contract.SIM_TOOL_TIP.name, self._on_tip,
                                 to_rclpy(contract.SIM_TOOL_TIP.qos))
        self.create_subscription(Image, contract.SIM_BOARD_IMAGE.name, self._on_board,
                                 to_rclpy(contract.SIM_BOARD_IMAGE.qos))
        for side in contract.SIDES:
            self.create_subscription(
                Image, contract.REFERENCE_DEPTH[side].name,
                lambda msg, side=side: self._on_reference(side, msg),
                to_rclpy(contract.REFERENCE_DEPTH[side].qos))
        self.create_subscription(Bool, contract.SIM_TOOL_IN_GRASP.name, self._on_in_grasp,
                                 to_rclpy(contract.SIM_TOOL_IN_GRASP.qos))
        self.create_subscription(String, contract.CONTROLLER_STEP.name, self._on_step,
                                 to_rclpy(contract.CONTROLLER_STEP.qos))
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name,
                                 self._on_diagnostics, to_rclpy(contract.DIAGNOSTICS.qos))
        self.create_subscription(Float64, contract.GRIPPER_WIDTH_CMD.name, self._on_width,
                                 to_rclpy(contract.GRIPPER_WIDTH_CMD.qos))
        self.create_subscription(TransformStamped, contract.CARTESIAN_DELTA_CMD.name,
                                 self._on_delta, to_rclpy(contract.CARTESIAN_DELTA_CMD.qos))
        self.reset = self.create_client(Trigger, contract.SIM_CELL_RESET)
        self.capture = self.create_client(Trigger, contract.CAPTURE_REFERENCE)
        # the managed nodes' lifecycle services
        self.change_state = {name: self.create_client(ChangeState, f'/{name}/change_state')
                             for name in cell_nodes.MANAGED}

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.reporting.add(status.name)
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            if status.name == 'pose_estimator':
                self._on_estimator_report(self.diagnostics[status.name])

    def _on_estimator_report(self, values):
        count = int(values.get(f'count {IMPRINT_TOO_SMALL}', 0))
        # a restarted estimator counts from 0 again
        if count > self._too_small or 0 < count < self._too_small:
            self.too_small_stamp = self.truth_stamp
        self._too_small = count

    def hold(self, goal_deg=None):
        """Return why the controller holds after its latest step ('' while it does not).

        `goal_deg`: only a hold at this goal counts (a report from before a new goal does not).
        """
        report = self.diagnostics.get('controller', {})
        if report.get('steps') != str(len(self.steps)):
            return ''
        if goal_deg is not None and not abs(float(report.get('goal_deg', 'nan'))
                                            - goal_deg) <= GOAL_MATCH_DEG:
            return ''
        return report.get('hold', '')

    def _on_in_grasp(self, msg):
        self.in_grasp = bool(msg.data)
        self.held = self.held or self.in_grasp

    @property
    def dropped(self):
        """True once a tool that was held has left the grasp."""
        return self.held and self.in_grasp is False

    def out_of_view(self, seconds):
        """Return True if no pose estimate came for `seconds` (simulated) of too small imprints.

        The pose estimator can drop every imprint as too small while the simulated cell
        still counts the tool as held (a shallow hold, far across the membranes), and a
        person would feed it again.
        A pose estimator that is down drops nothing, so its silence does not count.
        """
        return (self.estimate_stamp is not None and self.too_small_stamp is not None
                and self.too_small_stamp > self.estimate_stamp
                and self.truth_stamp - self.estimate_stamp > seconds * 1e9)

    def _on_truth(self, msg):
        self.angle = math.degrees(tool_angle(pose_stamped_to_matrix(msg)))
        self.truth_stamp = time_to_ns(msg.header.stamp)

    def _on_tip(self, msg):
        self.tip = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not self.commands:
            self.start_tip = self.tip

    def _on_board(self, msg):
        self.board = msg

    def _on_estimate(self, msg):
        self.estimate_stamp = time_to_ns(msg.header.stamp)

    def _on_reference(self, side, msg):
        self.reference_stamps[side] = time_to_ns(msg.header.stamp)

    def perceives_since(self, stamp):
        """Return True once both references are newer than `stamp` (ns), an estimate newer yet."""
        references = list(self.reference_stamps.values())
        return (stamp is not None and None not in references and min(references) > stamp
                and self.estimate_stamp is not None and self.estimate_stamp > max(references))

    def _on_step(self, msg):
        record = json.loads(msg.data)
        record['true_angle_deg_before'] = self.angle
        record['true_tip_before'] = None if self.tip is None else self.tip.tolist()
        record['true_in_grasp_before'] = self.in_grasp
        record['arrival_s'] = time.monotonic()
        self.steps.append(record)

    def _on_width(self, msg):
        self._width = msg

    def _on_delta(self, msg):
        # the controller sends the width, then the delta: one command pair
        if self._width is not None:
            self.commands.append((time.monotonic(), commands_to_action(self._width, msg)))
            self._width = None


class ClosedLoop:
    """The four processes and a watcher, as a context manager (rclpy's default context).

    Args:
        sim, controller: ROS parameters of sim_cell and controller, on top of the loop's
            (the simulated cell's controller is activated at start-up: `autostart` true).
        deformation, pose_estimator: ROS parameters of those nodes (e.g. deformation's
            reference_file).
        controller_remaps: {topic: new topic} remappings of the controller's inputs.
        extra: {name: argv} more processes (e.g. a fault injector), started first.
        env: extra environment variables of the processes.
        interface: 'contract' (the simulated cell speaks the contract) or 'driver' (the
            drivers' interfaces, through the bridges, activated at start-up).
        arm_backend: with 'driver', the arm bridge's and the cell's `pose` or `twist`.
        arm_bridge: with 'driver', ROS parameters of the arm bridge (e.g. its limits).

    A `sim` with `table_height` or `base_yaw_deg` places the cell's world in base_link
    (`bubble_sim.placement`): every node that takes a calibration file then takes the one
    written for that placement, in a folder of the loop's own, or `calibration` where given
    (a cell whose calibration is not quite the cell).
    """

    def __init__(self, sim, controller, deformation=None, controller_remaps=None, extra=None,
                 echo=False, env=None, interface='contract', arm_backend='pose',
                 arm_bridge=None, pose_estimator=None, calibration=None):
        if interface not in INTERFACES:
            raise ValueError(f'interface {interface!r} is not one of {INTERFACES}')
        self.driver = interface == 'driver'
        if self.driver:
            sim = cell_nodes.sim_cell_parameters(arm_backend, **sim)
        self.nodes = NODES + (cell_nodes.BRIDGES if self.driver else ())
        self.folder = tempfile.TemporaryDirectory(prefix='bubble_loop_')
        if calibration is None:
            calibration = placed_calibration_file(
                sim.get('table_height', 0.0), sim.get('base_yaw_deg', 0.0), self.folder.name)
        placed = cell_nodes.calibration_overrides(calibration, self.nodes)
        # as sim.launch.py starts them: the lifecycle nodes active at once, the arm bridge
        # with the simulated cell's deadman; then the caller's parameters
        overrides = cell_nodes.merge(
            cell_nodes.launch_overrides(autostart=True), cell_nodes.sim_overrides(arm_backend),
            placed,
            {'deformation': deformation, 'pose_estimator': pose_estimator,
             'controller': controller, 'arm_bridge': arm_bridge})
        remaps = {'controller': controller_remaps}
        self.commands = {'sim_cell': module_command(SIM_CELL_MODULE, *ros_args(
            {'tool_fed_after': 2.5, 'depth_rate': 10.0, 'ir_rate': 0.0, 'board_rate': 0.0,
             **sim}))}
        for name in (name for name in self.nodes if name in cell_nodes.BY_NAME):
            self.commands[name] = module_command(
                cell_nodes.BY_NAME[name].module, *cell_nodes.node_arguments(
                    name, overrides.get(name), 'contract', remaps.get(name)))
        self.extra, self.echo, self.env = dict(extra or {}), echo, env
        self.processes = {}

    def __enter__(self):
        rclpy.init()
        self.watcher = Watcher()
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.watcher)
        self.group = ProcessGroup(env=self.env, echo=self.echo)
        try:
            for name, argv in {**self.extra, **self.commands}.items():
                self.processes[name] = self.group.start(name, argv)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        self.group.stop()
        self.watcher.destroy_node()
        rclpy.try_shutdown()
        self.folder.cleanup()

    def spin_until(self, predicate, timeout):
        """Spin the watcher until `predicate()` or `timeout` s; return predicate()."""
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def spin(self, seconds):
        """Spin the watcher for `seconds`."""
        self.spin_until(lambda: False, seconds)

    def start_with_empty_membranes(self, timeout=120.0, commanding=True):
        """Once every node reports, empty the membranes and capture the reference.

        Processes come up at their own pace (DDS discovery takes seconds), so the
        simulated cell's first empty seconds may pass before the deformation node
        listens: reset the cell (empty membranes for `tool_fed_after` again) and ask for
        a fresh reference. The watcher waits for the controller's step and command
        publishers as well as its reports: the controller may act as soon as the tool is
        back in hand, and a step published before the watcher's subscription matched it
        would be lost. `commanding` false: the controller is left unconfigured, without
        command publishers yet.

        Then it waits for the new reference and for a tool pose estimate made against it,
        once the tool is fed again: until then, the latest estimate may be one measured
        against the reference taken at start-up, which under load may have been taken
        with the tool already in hand. Returns True if every node reported and the
        estimate came.
        """
        deadline = time.monotonic() + timeout
        remaining = lambda: max(deadline - time.monotonic(), 1.0)  # noqa: E731
        watched = (contract.CONTROLLER_STEP.name,) + (
            (contract.GRIPPER_WIDTH_CMD.name, contract.CARTESIAN_DELTA_CMD.name)
            if commanding else ())
        reported = self.spin_until(
            lambda: set(self.nodes) <= self.watcher.reporting
            and all(self.watcher.count_publishers(topic) > 0 for topic in watched), timeout)
        captured_after = None
        for client in (self.watcher.reset, self.watcher.capture):
            if client.wait_for_service(timeout_sec=10.0):
                captured_after = self.watcher.truth_stamp  # after the reset, before capture
                future = client.call_async(Trigger.Request())
                self.spin_until(future.done, remaining())
        return reported and self.spin_until(
            lambda: self.watcher.perceives_since(captured_after), remaining())

    def refeed(self, timeout=20.0):
        """Reset the simulated cell (the tool fed again, as the user would); True if done.

        The reset puts the simulated arm back at its start at once, which no real arm does:
        through the bridges, the arm bridge is deactivated first and activated after, so
        that its equilibrium starts again at the arm's measured pose.
        """
        if not self.watcher.reset.wait_for_service(timeout_sec=timeout):
            return False
        if self.driver and not self.transition('arm_bridge', 'deactivate', timeout):
            return False
        self.watcher.in_grasp, self.watcher.held = None, False
        # the reset restarts the simulated clock
        self.watcher.estimate_stamp = self.watcher.too_small_stamp = None
        future = self.watcher.reset.call_async(Trigger.Request())
        if not self.spin_until(future.done, timeout):
            return False
        deadline = time.monotonic() + timeout
        while self.driver and not self.transition('arm_bridge', 'activate', timeout):
            # refused until the arm is measured again after the reset
            if time.monotonic() > deadline:
                return False
            self.spin(0.1)
        return True

    def switch_on_controller(self, timeout=60.0):
        """Configure the controller, wait until its commands reach the watcher, activate it.

        True if both transitions succeeded. The command publishers come with `configure`;
        activating only once the watcher sees them keeps the first command from going out
        before the watcher's subscriptions matched.
        """
        deadline = time.monotonic() + timeout
        remaining = lambda: max(deadline - time.monotonic(), 1.0)  # noqa: E731
        if not self.transition('controller', 'configure', remaining()):
            return False
        self.spin_until(lambda: all(self.watcher.count_publishers(topic.name) > 0
                                    for topic in (contract.GRIPPER_WIDTH_CMD,
                                                  contract.CARTESIAN_DELTA_CMD)),
                        remaining())
        return self.transition('controller', 'activate', remaining())

    def transition(self, name, label, timeout=20.0):
        """Drive managed node `name`'s lifecycle by transition label; True if it succeeded."""
        client = self.watcher.change_state[name]
        if not client.wait_for_service(timeout_sec=timeout):
            return False
        future = client.call_async(ChangeState.Request(transition=Transition(label=label)))
        return self.spin_until(future.done, timeout) and future.result().success

    def restart(self, name, signum=signal.SIGTERM, timeout=10.0, forget_timeout=40.0):
        """Stop process `name` with `signum` (SIGKILL: at once) and start it again.

        A process killed outright leaves its DDS participant in the others' view until its
        lease runs out (Fast DDS: 20 s). A successor that comes up meanwhile takes the dead
        one's ports, and Fast DDS 2.14 can then leave it matched but fed by some writers
        only (eProsima/Fast-DDS#5469, over UDP as over shared memory). So, as a supervisor
        with a respawn delay would, the successor starts once the watcher's graph has
        forgotten the dead node, or after `forget_timeout` s.
        """
        process = self.processes[name]
        process.stop(timeout=timeout, signum=signum)
        if signum == signal.SIGKILL:
            self.spin_until(lambda: name not in self.watcher.get_node_names(), forget_timeout)
        self.processes[name] = self.group.start(name, (self.commands | self.extra)[name])
        return self.processes[name]

    def alive(self):
        """Return {name: True while the process runs}."""
        return {name: p.process.poll() is None for name, p in self.processes.items()}


def run_closed_loop(task='pivoting', tool='marker_20', goal_deg=0.0, steps=8,
                    model='membrane', seed=0, initial_angle_deg=45.0, echo=False,
                    on_step=None, timeout_s=300.0, controller_parameters=None, setup=None,
                    interface='contract', arm_backend='pose', table_height=0.0,
                    base_yaw_deg=0.0, pose_estimator_parameters=None, sim_parameters=None):
    """Run the loop for `steps` actions, or until the controller holds; return a `LoopResult`.

    Pivoting starts as appendix B.3 does: the tool at `initial_angle_deg` in hand, the
    grasp turned so that the tool meets the table at +-45 degrees toward the goal.
    `on_step(record, watcher)` is called as each action's step record arrives;
    `setup(watcher)` before the processes start (to add subscriptions to the watcher).
    `interface` and `arm_backend` as `ClosedLoop`'s; `table_height` (m) and `base_yaw_deg`
    place the cell's world in base_link; `controller_parameters`,
    `pose_estimator_parameters` and `sim_parameters` go on top of those nodes' own (a
    `board_rate` above 0 gives the result the board camera's last image).
    """
    sim = {'task': task, 'tool': tool, 'seed': seed, 'initial_angle_deg': initial_angle_deg,
           'initial_grasp_angle_deg': (PivotingTrial(initial_angle_deg, goal_deg).grasp_deg
                                       if task == 'pivoting' else 0.0),
           'table_height': table_height, 'base_yaw_deg': base_yaw_deg,
           **(sim_parameters or {})}
    # switched on once the reference is captured with the tool fed afresh (below): an action
    # taken before would be spent on the cell the harness is about to reset
    controller = {'task': task, 'model': model, 'goal_angle_deg': goal_deg,
                  'max_steps': steps, 'seed': seed, 'autostart': False,
                  **(controller_parameters or {})}
    result = LoopResult(goal_angle=goal_deg)
    with ClosedLoop(sim, controller, echo=echo, interface=interface,
                    arm_backend=arm_backend, pose_estimator=pose_estimator_parameters) as loop:
        watcher = loop.watcher
        if setup is not None:
            setup(watcher)
        deadline = time.monotonic() + timeout_s
        loop.start_with_empty_membranes(timeout_s, commanding=False)
        loop.switch_on_controller(max(deadline - time.monotonic(), 1.0))
        seen = 0
        while len(watcher.steps) < steps and time.monotonic() < deadline:
            loop.executor.spin_once(timeout_sec=0.05)
            if result.start_angle != result.start_angle and watcher.angle is not None:
                result.start_angle = watcher.angle
            while seen < len(watcher.steps):
                if on_step is not None:
                    on_step(watcher.steps[seen], watcher)
                seen += 1
            result.hold = watcher.hold(goal_deg)
            if result.hold or not loop.alive()['controller']:
                break
        loop.spin(3.0)  # the last action's motion
        result.steps, result.final_angle = watcher.steps, watcher.angle
        result.in_grasp = watcher.in_grasp
        result.start_tip, result.final_tip = watcher.start_tip, watcher.tip
        if watcher.board is not None:
            result.board = image_to_numpy(watcher.board, 'rgb8').copy()
        result.output = loop.processes['controller'].output
    if result.final_angle is None:
        result.final_angle = math.nan
    return result
