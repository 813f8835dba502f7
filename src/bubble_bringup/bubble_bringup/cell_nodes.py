"""The cell's nodes, their parameter files and the camera drivers' remaps, as plain data.

One list serves every way the nodes are started: `launch/cell.launch.py` and
`launch/sim.launch.py` on the cell (launch_ros `Node`s), and the off-cell closed loop of the
demo and the tests (`python -m <module>` processes, there being no `launch` off the cell).
Each node starts with its file of `config/` (every parameter it declares, with its default),
then the caller's overrides, then the camera driver family's remaps, so that the launch
files and the tests run the same command line. No rclpy and no launch here.

The camera driver families are `bubble_msgs_py.drivers`' (docs/cell.md, "Wiring the
PicoFlexx drivers"). The deformation node takes depth and camera_info from the driver, and
so does the collector, which records them; the controller only camera_info.

The controller and the collector both command the arm and the gripper: a launch starts one
of them (`started_nodes`), the controller unless the collector is asked for.
"""

from dataclasses import dataclass

from bubble_bringup.arm_gate import BACKENDS as ARM_BACKENDS
from bubble_msgs_py import contract
from bubble_msgs_py.drivers import camera_family, camera_remaps
from bubble_msgs_py.process_group import node_environment, ros_args
from bubble_msgs_py.resources import config_file

PACKAGE = 'bubble_bringup'


@dataclass(frozen=True)
class CellNode:
    """One node of the cell.

    name: the node's name (as it names itself); package, executable: what `ros2 run`
    takes; module: what `python -m` takes; config: its parameter file in `config/` of
    bubble_bringup; camera_inputs: which of the cameras' 'depth' and 'camera_info' it
    reads, remapped to the driver's; checks_frames: it takes the cameras' frame ids
    (`left_frame`, `right_frame`) and checks them.
    """

    name: str
    package: str
    executable: str
    module: str
    config: str
    camera_inputs: tuple = ()
    checks_frames: bool = False

    @property
    def params_file(self):
        """The installed path of the node's parameter file."""
        return config_file(PACKAGE, self.config)


NODES = (
    CellNode('deformation', 'bubble_perception', 'deformation',
             'bubble_perception.deformation_node', 'deformation.yaml',
             ('depth', 'camera_info'), checks_frames=True),
    CellNode('pose_estimator', 'bubble_perception', 'pose_estimator',
             'bubble_perception.pose_estimator_node', 'pose_estimator.yaml'),
    CellNode('controller', 'bubble_mppi', 'controller', 'bubble_mppi.controller_node',
             'controller.yaml', ('camera_info',)),
    CellNode('arm_bridge', PACKAGE, 'arm_bridge', 'bubble_bringup.arm_bridge_node',
             'arm_bridge.yaml'),
    CellNode('gripper_bridge', PACKAGE, 'gripper_bridge', 'bubble_bringup.gripper_bridge_node',
             'gripper_bridge.yaml'),
    CellNode('collector', 'bubble_dynamics', 'collector', 'bubble_dynamics.collector_node',
             'collector.yaml', ('depth', 'camera_info')),
)
BY_NAME = {node.name: node for node in NODES}
# the nodes that command the arm and the gripper: a launch starts one, never both, whose
# commands would interleave on the same topics
COMMANDERS = ('controller', 'collector')
BRIDGES = ('arm_bridge', 'gripper_bridge')
# the lifecycle nodes: they take `autostart`, and stay unconfigured without it
MANAGED = ('controller', 'arm_bridge', 'gripper_bridge')


def camera_parameters(name, camera):
    """Return the parameters a camera family implies for node `name` (deformation's frames)."""
    family = camera_family(camera)
    if not BY_NAME[name].checks_frames or family.frames is None:
        return {}
    return {f'{side}_frame': family.frames[side] for side in contract.SIDES}


@dataclass(frozen=True)
class NodeStart:
    """How to start one cell node: its `CellNode`, file, parameters on top, remaps.

    parameters: {name: value} applied after the file, in order (later wins); remaps:
    {from: to} topic remappings.
    """

    node: CellNode
    params_file: object
    parameters: dict
    remaps: dict

    def ros_arguments(self):
        """Return `--ros-args --params-file FILE [-p k:=v ...] [-r a:=b ...]`."""
        args = ['--ros-args', '--params-file', str(self.params_file),
                *ros_args(self.parameters)[1:]]
        for source, target in self.remaps.items():
            args += ['-r', f'{source}:={target}']
        return args


def node_start(name, overrides=None, camera='contract', remaps=None):
    """Return the `NodeStart` of cell node `name`.

    overrides: {parameter: value} on top of the node's file and of what `camera` implies;
    camera: a family of `bubble_msgs_py.drivers.CAMERAS`, remapping the camera topics the
    node reads; remaps: more {from: to} topic remappings, after the camera's.
    """
    if name not in BY_NAME:
        raise ValueError(f'no cell node {name!r}; the cell nodes: {", ".join(BY_NAME)}')
    node = BY_NAME[name]
    parameters = {**camera_parameters(name, camera), **(overrides or {})}
    return NodeStart(node, node.params_file, parameters,
                     {**camera_remaps(camera, node.camera_inputs), **(remaps or {})})


def node_arguments(name, overrides=None, camera='contract', remaps=None):
    """Return the command-line arguments of cell node `name`, as `node_start` takes them."""
    return node_start(name, overrides, camera, remaps).ros_arguments()


def rviz_node_arguments():
    """Return the launch_ros `Node` keyword arguments of RViz with the cell's view.

    `rviz/cell.rviz`: both membranes' deformation images, the imprint, the tool pose
    markers, the arm's target and measured flange.
    """
    return {'package': 'rviz2', 'executable': 'rviz2', 'name': 'rviz2',
            'arguments': ['-d', str(config_file(PACKAGE, 'cell.rviz', 'rviz'))]}


def started_nodes(collector=False):
    """Return the names of the nodes a launch starts, in `NODES` order.

    Perception, the bridges and the controller; with `collector` (a bool or a launch
    argument's 'true'/'false') the collector in the controller's place.
    """
    left_out = 'controller' if as_bool(collector) else 'collector'
    return tuple(node.name for node in NODES if node.name != left_out)


def launch_node_arguments(overrides=None, camera='contract', names=None):
    """Return the launch_ros `Node` keyword arguments of the cell nodes, in `NODES` order.

    overrides: {node: {parameter: value}}; camera: as `node_start`'s; names: the nodes
    (default `started_nodes()`: the controller's cell). Each holds package, executable,
    name, parameters (the file, then a dict on top), remappings and the environment the
    suite's nodes start in (`process_group.NODE_ENVIRONMENT`, where the launching shell
    does not set it).
    """
    names = started_nodes() if names is None else names
    arguments = []
    for node in (node for node in NODES if node.name in names):
        start = node_start(node.name, (overrides or {}).get(node.name), camera)
        arguments.append({'package': node.package, 'executable': node.executable,
                          'name': node.name,
                          'parameters': [str(start.params_file), start.parameters],
                          'remappings': list(start.remaps.items()),
                          'additional_env': node_environment()})
    return arguments


def launch_overrides(task=None, model=None, autostart=False, arm_backend=None, bag=None):
    """Return {node: {parameter: value}} of the launch files' arguments.

    task goes to the controller and the collector, model to the controller, `autostart` to
    every lifecycle node, arm_backend to the arm bridge's `backend`, bag to the
    collector's; None (and a bag '') leaves the file's value. Values may be the launch
    arguments' strings (`autostart` 'true' or 'false').
    """
    autostart = as_bool(autostart)
    overrides = {name: {'autostart': autostart} for name in MANAGED}
    overrides['collector'] = {}
    if task is not None:
        overrides['controller']['task'] = overrides['collector']['task'] = task
    if bag:
        overrides['collector']['bag'] = bag
    if model is not None:
        overrides['controller']['model'] = model
    if arm_backend is not None:
        if arm_backend not in ARM_BACKENDS:
            raise ValueError(f'arm_backend {arm_backend!r} is not one of '
                             f'{", ".join(ARM_BACKENDS)}')
        overrides['arm_bridge']['backend'] = arm_backend
    return overrides


def as_bool(value):
    """Return a launch argument's 'true'/'false' (any case), or a bool, as a bool."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text not in ('true', 'false'):
        raise ValueError(f'{value!r} is neither true nor false')
    return text == 'true'


# s, the arm bridge's deadman against the simulated cell: on a loaded machine the simulated
# cell's streams stall for longer than a real driver's may (the bridge's default)
SIM_STATE_TIMEOUT_S = 2.0
# s of empty membranes before the simulated tool is fed: the deformation node comes up and
# averages its reference of the empty membranes meanwhile
SIM_TOOL_FED_AFTER_S = 10.0


# m the simulated flange may move between two of its poses: its arm's 0.05 m/s over a stall
# of SIM_STATE_TIMEOUT_S, twice over; a real driver's poses come every few milliseconds
SIM_MAX_POSE_JUMP_M = 0.2


def sim_overrides(arm_backend='pose'):
    """Return {node: {parameter: value}} of the cell nodes against the simulated cell."""
    return {'arm_bridge': {'backend': arm_backend, 'state_timeout': SIM_STATE_TIMEOUT_S,
                           'max_pose_jump': SIM_MAX_POSE_JUMP_M,
                           'tracking_timeout': 2 * SIM_STATE_TIMEOUT_S}}


def sim_cell_parameters(arm_backend='pose', **parameters):
    """Return the simulated cell's parameters for the bridges to sit in between, as on the cell.

    `interface` 'driver' (it speaks the drivers' topics) with the arm taking what the arm
    bridge's `arm_backend` sends; its camera topics stay the contract's (camera 'contract').
    `parameters` (task, tool, ...) on top.
    """
    if arm_backend not in ARM_BACKENDS:
        raise ValueError(f'arm_backend {arm_backend!r} is not one of {", ".join(ARM_BACKENDS)}')
    return {'interface': 'driver', 'arm_input': arm_backend, **parameters}


def calibration_overrides(path, names=None):
    """Return {node: {'calibration_file': path}} for the listed nodes (None: every node).

    Every node of the list takes its frames, limits and surface from one calibration file;
    a cell whose table or base is not the shipped file's gives them all its own (str or
    pathlib.Path). A `path` of None gives nothing.
    """
    if path is None:
        return {}
    return {name: {'calibration_file': str(path)} for name in (names or BY_NAME)
            if name in BY_NAME}


def merge(*layers):
    """Return {node: {parameter: value}} of per-node override layers, later ones winning.

    A layer, or a node's parameters in it, may be None (nothing).
    """
    merged = {}
    for layer in layers:
        for name, parameters in (layer or {}).items():
            merged[name] = {**merged.get(name, {}), **(parameters or {})}
    return merged
