"""The cell's bring-up: one node list, one parameter file per node, the launch files.

`bubble_bringup.cell_nodes` is what cell.launch.py, sim.launch.py and the off-cell closed
loop start. There is no `launch` off the cell, so the launch files run here against
stand-ins of `launch` and `launch_ros` that keep what they are given; the nodes start as
processes with the command line `cell_nodes` builds, as the closed loop starts them.
"""

import ast
from pathlib import Path
import py_compile
import re
import signal
import sys
import types

from bubble_bringup import cell_nodes
from bubble_msgs_py import contract, drivers, process_group
from bubble_msgs_py.cell_limits import load_surface, load_task_frame
from bubble_msgs_py.node_runner import declare_parameters
from bubble_msgs_py.process_group import module_command, NodeProcess, parameter_value
from bubble_msgs_py.qos import to_rclpy
from bubble_sim.placement import placed_surface, placement
from diagnostic_msgs.msg import DiagnosticArray
from helpers import parameter_file_problems, spin_until
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
import yaml

# what a graph query raises for a node that the graph does not know (yet)
NODE_NOT_IN_GRAPH = rclpy_implementation.NodeNameNonExistentError

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'src'
CONFIG = SRC / 'bubble_bringup/config'
LAUNCH = SRC / 'bubble_bringup/launch'
LAUNCH_FILES = sorted(LAUNCH.glob('*.launch.py'))
START_TIMEOUT = 120.0  # s: torch's import and DDS discovery on a loaded machine


def declared_parameters(node):
    """Return the `ParameterSpec`s of a cell node, from its module's PARAMETERS."""
    module = __import__(node.module, fromlist=['PARAMETERS'])
    return module.PARAMETERS


def console_scripts(package):
    """Return {executable: 'module:function'} from a package's setup.py."""
    text = (SRC / package / 'setup.py').read_text()
    return dict(re.findall(r"'(\w+) = ([\w.]+:\w+)'", text))


def file_parameters(path):
    return yaml.safe_load(Path(path).read_text())['/**']['ros__parameters']


# --- the node list names what exists ------------------------------------------------------

def test_every_package_executable_module_and_file_the_node_list_names_exists():
    assert [node.name for node in cell_nodes.NODES] == [
        'deformation', 'pose_estimator', 'controller', 'arm_bridge', 'gripper_bridge',
        'collector']
    for node in cell_nodes.NODES:
        assert (SRC / node.package / 'package.xml').is_file(), node.package
        assert console_scripts(node.package).get(node.executable) == f'{node.module}:main'
        assert (CONFIG / node.config).is_file() and node.params_file == CONFIG / node.config
    # every file in config/ belongs to a node
    assert sorted(p.name for p in CONFIG.glob('*.yaml')) == sorted(
        node.config for node in cell_nodes.NODES)


@pytest.mark.parametrize('node', cell_nodes.NODES, ids=lambda node: node.name)
def test_no_file_holds_a_parameter_its_node_does_not_declare(node):
    assert parameter_file_problems(node.params_file, declared_parameters(node)) == []


def test_the_launch_files_compile_and_name_existing_executables(tmp_path):
    assert [p.name for p in LAUNCH_FILES] == ['cell.launch.py', 'sim.launch.py']
    for path in LAUNCH_FILES:
        py_compile.compile(str(path), cfile=str(tmp_path / f'{path.name}c'), doraise=True)
        # a Node spelt out in the file (the simulated cell): its package's console script
        for call in ast.walk(ast.parse(path.read_text())):
            keywords = {k.arg: k.value for k in getattr(call, 'keywords', ())}
            if isinstance(call, ast.Call) and 'package' in keywords:
                package = ast.literal_eval(keywords['package'])
                assert ast.literal_eval(keywords['executable']) in console_scripts(package)
    setup = (SRC / 'bubble_bringup/setup.py').read_text()
    assert "('share/' + package_name + '/launch', glob('launch/*.launch.py'))" in setup


# --- the camera driver families -----------------------------------------------------------

def readme_wiring(family_topic):
    """Return the (-r and -p) pairs of docs/cell.md's deformation command for a driver family.

    `family_topic`: a word of its topics ('pico_flexx', 'pmd'): the command whose remaps
    name it.
    """
    section = (REPO / 'docs/cell.md').read_text().split('## Wiring the PicoFlexx drivers')[1]
    section = section.split('\n## ')[0]
    for block in re.findall(r'```sh\n(.*?)```', section, re.S):
        remaps = dict(re.findall(r'-r (\S+):=(\S+)', block))
        if remaps and all(f'/{family_topic}_' in target for target in remaps.values()):
            return remaps, dict(re.findall(r'-p (\w+_frame):=(\S+)', block))
    raise AssertionError(f'no docs/cell.md command for {family_topic}')


def remaps_and_parameters(arguments):
    """Return ({from: to}, {name: value}) of a `--ros-args ...` list."""
    pairs = {'-r': {}, '-p': {}}
    for flag, value in zip(arguments, arguments[1:]):
        if flag in pairs:
            name, _, to = value.partition(':=')
            pairs[flag][name] = to
    return pairs['-r'], pairs['-p']


@pytest.mark.parametrize('camera, topic_word', [('pico_flexx', 'pico_flexx'),
                                                ('pmd_royale', 'pmd')])
def test_a_driver_family_remaps_to_the_documented_topics_and_frames(camera, topic_word):
    documented_remaps, documented_frames = readme_wiring(topic_word)
    remaps, parameters = remaps_and_parameters(
        cell_nodes.node_arguments('deformation', camera=camera))
    assert remaps == documented_remaps
    expected = {'pico_flexx': {f'{side}_frame': f"'pico_flexx_{side}_optical_frame'"
                               for side in contract.SIDES},
                'pmd_royale': {'left_frame': "''", 'right_frame': "''"}}[camera]
    assert parameters == expected
    assert {name: value.strip("'") for name, value in expected.items()
            if value != "''"} == documented_frames
    # the controller reads camera_info only, remapped the same way
    remaps, parameters = remaps_and_parameters(
        cell_nodes.node_arguments('controller', camera=camera))
    assert remaps == {topic: to for topic, to in documented_remaps.items()
                      if topic.endswith('/camera_info')} and len(remaps) == 2
    assert parameters == {}
    # the collector records depth and camera_info as the driver sends them; no frame checks
    assert remaps_and_parameters(cell_nodes.node_arguments('collector', camera=camera)) == (
        documented_remaps, {})
    for name in ('pose_estimator', 'arm_bridge', 'gripper_bridge'):
        assert remaps_and_parameters(cell_nodes.node_arguments(name, camera=camera)) == ({}, {})


def test_the_contract_family_changes_nothing_and_an_unknown_one_is_refused():
    for node in cell_nodes.NODES:
        assert cell_nodes.node_arguments(node.name) == [
            '--ros-args', '--params-file', str(node.params_file)]
    with pytest.raises(ValueError, match='pico_flexx'):
        cell_nodes.node_arguments('deformation', camera='kinect')
    with pytest.raises(ValueError, match='no cell node'):
        cell_nodes.node_arguments('sim_cell')


def test_overrides_and_remaps_come_after_the_file_in_order():
    arguments = cell_nodes.node_arguments(
        'deformation', {'left_frame': 'mine', 'reference_file': '', 'reference_frames': 5},
        camera='pico_flexx', remaps={'/gripper/width': '/other/width'})
    assert arguments[:3] == ['--ros-args', '--params-file',
                             str(cell_nodes.BY_NAME['deformation'].params_file)]
    remaps, parameters = remaps_and_parameters(arguments)
    # the caller's left_frame replaces the family's
    assert parameters == {'left_frame': "'mine'",
                          'right_frame': "'pico_flexx_right_optical_frame'",
                          'reference_file': "''", 'reference_frames': '5'}
    assert list(remaps)[-1] == '/gripper/width' and len(remaps) == 5
    assert arguments.index('-r') > max(i for i, a in enumerate(arguments) if a == '-p')


def test_a_parameter_value_is_written_as_yaml_that_ros_reads_back_as_given():
    assert [parameter_value(v) for v in (True, False, 3, 0.5, 1e-05)] == [
        'true', 'false', '3', '0.5', '1e-05']
    # strings quoted: '1.0' and 'on' stay strings, '' is an empty string
    assert [parameter_value(v) for v in ('fast', '1.0', '', "it's")] == [
        "'fast'", "'1.0'", "''", "'it''s'"]
    assert parameter_value(['a', 'b']) == "['a', 'b']"


def test_the_launch_arguments_go_to_the_nodes_that_take_them():
    overrides = cell_nodes.launch_overrides('drawing', 'linear', 'True', 'twist')
    assert overrides['controller'] == {'autostart': True, 'task': 'drawing', 'model': 'linear'}
    assert overrides['arm_bridge'] == {'autostart': True, 'backend': 'twist'}
    assert overrides['gripper_bridge'] == {'autostart': True}
    assert overrides['collector'] == {'task': 'drawing'}
    assert cell_nodes.launch_overrides(bag='data/day2')['collector'] == {'bag': 'data/day2'}
    assert cell_nodes.launch_overrides(bag='')['collector'] == {}
    assert 'deformation' not in overrides
    with pytest.raises(ValueError):
        cell_nodes.launch_overrides(autostart='maybe')
    with pytest.raises(ValueError):
        cell_nodes.launch_overrides(arm_backend='joint')


# --- the launch files, against stand-ins of launch and launch_ros --------------------------

class Recorded:
    """An action of the stand-in `launch`: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch_stand_ins(monkeypatch):
    """Put modules `launch`, `launch.actions`, `launch_ros.actions` in sys.modules."""
    launch = types.ModuleType('launch')
    launch.LaunchDescription = lambda entities: list(entities)
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument = type('DeclareLaunchArgument', (Recorded,), {})
    actions.OpaqueFunction = type('OpaqueFunction', (Recorded,), {})
    actions.LogInfo = type('LogInfo', (Recorded,), {})
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = type('Node', (Recorded,), {})
    launch.actions, launch_ros.actions = actions, ros_actions
    for name, module in (('launch', launch), ('launch.actions', actions),
                         ('launch_ros', launch_ros), ('launch_ros.actions', ros_actions)):
        monkeypatch.setitem(sys.modules, name, module)


def run_launch_file(path, **arguments):
    """Return ({argument: default}, [Node kwargs]) of a launch file given `arguments`.

    Its logged lines go to `run_launch_file.logged`.
    """
    source = compile(path.read_text(), str(path), 'exec')
    namespace = {'__name__': path.stem.replace('.', '_')}
    exec(source, namespace)  # noqa: S102 - the launch file, as `ros2 launch` loads it
    entities = namespace['generate_launch_description']()
    declared = {e.args[0] if e.args else e.kwargs['name']: e for e in entities
                if type(e).__name__ == 'DeclareLaunchArgument'}
    defaults = {name: e.kwargs['default_value'] for name, e in declared.items()}
    for name, e in declared.items():
        choices = e.kwargs.get('choices')
        assert choices is None or defaults[name] in choices, name
    assert set(arguments) <= set(declared)
    context = types.SimpleNamespace(launch_configurations={**defaults, **arguments})
    [opaque] = [e for e in entities if type(e).__name__ == 'OpaqueFunction']
    actions = opaque.kwargs['function'](context)
    run_launch_file.logged = [a.kwargs['msg'] for a in actions if type(a).__name__ == 'LogInfo']
    return defaults, [a.kwargs for a in actions if type(a).__name__ == 'Node']


def test_the_cell_launch_file_starts_the_node_list_with_files_overrides_and_remaps(
        launch_stand_ins):
    defaults, nodes = run_launch_file(LAUNCH / 'cell.launch.py')
    assert defaults == {'camera': 'pico_flexx', 'task': 'pivoting', 'model': 'membrane',
                        'autostart': 'false', 'arm_backend': 'pose', 'collector': 'false',
                        'bag': '', 'rviz': 'false'}
    # the controller's cell: every node but the collector
    assert [(n['package'], n['executable'], n['name']) for n in nodes] == [
        (node.package, node.executable, node.name) for node in cell_nodes.NODES
        if node.name != 'collector']
    by_name = {n['name']: n for n in nodes}
    for node in cell_nodes.NODES[:-1]:
        assert by_name[node.name]['parameters'][0] == str(node.params_file)
    assert dict(by_name['deformation']['remappings']) == drivers.camera_remaps('pico_flexx')
    assert by_name['deformation']['parameters'][1] == {
        'left_frame': 'pico_flexx_left_optical_frame',
        'right_frame': 'pico_flexx_right_optical_frame'}
    # every node starts in the suite's node environment (as far as the shell leaves it open)
    assert all(n['additional_env'] == process_group.node_environment() for n in nodes)
    for name in cell_nodes.MANAGED:
        assert by_name[name]['parameters'][1]['autostart'] is False
    _, nodes = run_launch_file(LAUNCH / 'cell.launch.py', camera='pmd_royale', task='drawing',
                               model='linear', autostart='true', arm_backend='twist')
    by_name = {n['name']: n for n in nodes}
    assert by_name['controller']['parameters'][1] == {'autostart': True, 'task': 'drawing',
                                                      'model': 'linear'}
    assert by_name['arm_bridge']['parameters'][1] == {'autostart': True, 'backend': 'twist'}
    assert dict(by_name['controller']['remappings']) == {
        f'/bubbles/{side}/depth/camera_info': f'/pmd_{side}/camera_info'
        for side in contract.SIDES}


def test_the_cell_launch_file_starts_the_collector_in_the_controllers_place(
        launch_stand_ins):
    # both would command the arm: the collector replaces the controller, the rest stays
    _, nodes = run_launch_file(LAUNCH / 'cell.launch.py', collector='true', task='drawing',
                               bag='/data/day2')
    assert [n['name'] for n in nodes] == [
        'deformation', 'pose_estimator', 'arm_bridge', 'gripper_bridge', 'collector']
    collector = nodes[-1]
    assert (collector['package'], collector['executable']) == ('bubble_dynamics', 'collector')
    assert collector['parameters'] == [str(CONFIG / 'collector.yaml'),
                                       {'task': 'drawing', 'bag': '/data/day2'}]
    assert dict(collector['remappings']) == drivers.camera_remaps('pico_flexx')
    by_name = {n['name']: n for n in nodes}
    for name in cell_nodes.BRIDGES:  # nothing moves until a person activates the bridges
        assert by_name[name]['parameters'][1]['autostart'] is False
    _, nodes = run_launch_file(LAUNCH / 'sim.launch.py', collector='true')
    assert [n['name'] for n in nodes] == ['sim_cell'] + list(cell_nodes.started_nodes(True))
    assert 'controller' not in cell_nodes.started_nodes('True')
    assert 'collector' not in cell_nodes.started_nodes()
    with pytest.raises(ValueError):
        cell_nodes.started_nodes('yes')


def test_the_sim_launch_file_puts_the_bridges_between_the_simulated_cell_and_the_rest(
        launch_stand_ins):
    defaults, nodes = run_launch_file(LAUNCH / 'sim.launch.py', tool='marker_15')
    assert defaults['autostart'] == 'true' and 'camera' not in defaults
    assert [n['name'] for n in nodes] == ['sim_cell'] + list(cell_nodes.started_nodes())
    sim = nodes[0]
    assert (sim['package'], sim['executable']) == ('bubble_sim', 'sim_cell')
    assert sim['parameters'][0] == {'interface': 'driver', 'arm_input': 'pose',
                                    'task': 'pivoting', 'tool': 'marker_15',
                                    'tool_fed_after': cell_nodes.SIM_TOOL_FED_AFTER_S,
                                    'table_height': 0.0, 'base_yaw_deg': 0.0}
    by_name = {n['name']: n for n in nodes[1:]}
    assert all(n['remappings'] == [] for n in by_name.values())  # the contract's cameras
    for name in cell_nodes.MANAGED:
        assert by_name[name]['parameters'][1]['autostart'] is True
    assert by_name['arm_bridge']['parameters'][1]['state_timeout'] == \
        cell_nodes.SIM_STATE_TIMEOUT_S
    _, nodes = run_launch_file(LAUNCH / 'sim.launch.py', arm_backend='twist')
    assert nodes[0]['parameters'][0]['arm_input'] == 'twist'
    assert nodes[4]['parameters'][1]['backend'] == 'twist'
    assert all('calibration_file' not in n['parameters'][1] for n in nodes[1:])
    assert run_launch_file.logged == []


def test_the_sim_launch_file_places_the_world_and_gives_every_node_its_calibration(
        launch_stand_ins):
    _, nodes = run_launch_file(LAUNCH / 'sim.launch.py', table_height='0.05',
                               base_yaw_deg='30')
    sim = nodes[0]['parameters'][0]
    assert (sim['table_height'], sim['base_yaw_deg']) == (0.05, 30.0)
    [path] = {n['parameters'][1]['calibration_file'] for n in nodes[1:]}
    assert path in run_launch_file.logged[0]
    surface, frame = load_surface(path), load_task_frame(path)
    expected_surface, expected_frame = placed_surface(placement(0.05, 30.0))
    np.testing.assert_allclose(surface.point, expected_surface.point, atol=1e-9)
    np.testing.assert_allclose(surface.normal, expected_surface.normal, atol=1e-9)
    np.testing.assert_allclose(frame, expected_frame, atol=1e-8)
    with pytest.raises(ValueError, match="table_height:='high' is not a number"):
        run_launch_file(LAUNCH / 'sim.launch.py', table_height='high')


# --- the files in their nodes, with real rclpy ---------------------------------------------

def test_a_later_argument_wins_over_the_file_as_the_closed_loop_relies_on(rclpy_context,
                                                                          tmp_path):
    # rcl reads --params-file and -p into one table in command-line order
    changed = tmp_path / 'pose_estimator.yaml'
    document = yaml.safe_load((CONFIG / 'pose_estimator.yaml').read_text())
    document['/**']['ros__parameters']['iterations'] = 7
    changed.write_text(yaml.safe_dump(document))
    spec = declared_parameters(cell_nodes.BY_NAME['pose_estimator'])
    cases = [
        (['--params-file', str(changed)], 7, 'fast'),
        (cell_nodes.node_arguments('pose_estimator', {'iterations': 9, 'mode': 'exact'})[1:],
         9, 'exact'),
        (['-p', 'iterations:=9', '--params-file', str(changed)], 7, 'fast'),
    ]
    for arguments, iterations, mode in cases:
        context = rclpy.context.Context()
        rclpy.init(args=['probe', '--ros-args', *arguments], context=context)
        try:
            node = Node('pose_estimator', context=context)
            value = declare_parameters(node, spec)
            assert (value('iterations'), value('mode')) == (iterations, mode), arguments
            node.destroy_node()
        finally:
            rclpy.shutdown(context=context)


class Probe(Node):
    """Hears /diagnostics, asks a node for its parameters and lifecycle state."""

    def __init__(self, context):
        super().__init__('bringup_probe', context=context)
        self.reporting = set()
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name,
                                 lambda msg: self.reporting.update(s.name for s in msg.status),
                                 to_rclpy(contract.DIAGNOSTICS.qos))

    def call(self, service_type, name, request, timeout=30.0):
        client = self.create_client(service_type, name)
        assert client.wait_for_service(timeout_sec=timeout), name
        future = client.call_async(request)
        assert spin_until(self, future.done, timeout), name
        return future.result()

    def parameters(self, node, names):
        response = self.call(GetParameters, f'/{node}/get_parameters',
                             GetParameters.Request(names=list(names)))
        return {name: parameter_value_to_python(value)
                for name, value in zip(names, response.values)}


def start_node(node, arguments):
    return NodeProcess(node.name, module_command(node.module, *arguments))


@pytest.mark.ros
@pytest.mark.parametrize('node', cell_nodes.NODES, ids=lambda node: node.name)
def test_a_node_starts_with_its_file_and_the_default_camera_remaps(node, rclpy_context,
                                                                   tmp_path):
    # as cell.launch.py starts it by default; a value of the wrong type in the file would
    # end the node at start-up. The collector writes its bag under tmp_path.
    overrides = {'bag': str(tmp_path / 'bag')} if node.name == 'collector' else {}
    process = start_node(node, cell_nodes.node_arguments(node.name, overrides,
                                                         camera=drivers.DEFAULT_CAMERA))
    probe = Probe(rclpy_context)
    try:
        assert spin_until(probe, lambda: node.name in probe.reporting
                          or process.process.poll() is not None, START_TIMEOUT), \
            process.output[-3000:]
        assert process.process.poll() is None, process.output[-3000:]
        listed = file_parameters(node.params_file)
        expected = {**listed, **cell_nodes.camera_parameters(node.name,
                                                             drivers.DEFAULT_CAMERA),
                    **overrides}
        assert probe.parameters(node.name, list(listed)) == expected
        if node.name in cell_nodes.MANAGED:  # autostart false: waits for a person
            state = probe.call(GetState, f'/{node.name}/get_state', GetState.Request())
            assert state.current_state.id == State.PRIMARY_STATE_UNCONFIGURED
        remaps = drivers.camera_remaps(drivers.DEFAULT_CAMERA, node.camera_inputs)

        def subscribed():
            # the node's parameters and reports can reach the probe before its entry in the
            # probe's graph does: until then, it subscribes to nothing the probe can see
            try:
                return {topic for topic, _ in probe.get_subscriber_names_and_types_by_node(
                    node.name, '/')}
            except NODE_NOT_IN_GRAPH:
                return set()
        assert spin_until(probe, lambda: set(remaps.values()) <= subscribed(), 30.0), \
            subscribed()
        assert not set(remaps) & subscribed()
    finally:
        probe.destroy_node()
        status = process.stop(signum=signal.SIGINT)
    assert status == 0, process.output[-3000:]
    assert 'Traceback' not in process.output, process.output[-3000:]


@pytest.mark.ros
def test_a_node_ignores_an_undeclared_parameter_in_its_file_and_the_file_check_catches_it(
        rclpy_context, tmp_path):
    node = cell_nodes.BY_NAME['pose_estimator']
    path = tmp_path / 'pose_estimator.yaml'
    document = yaml.safe_load(node.params_file.read_text())
    listed = document['/**']['ros__parameters']
    listed['iteration'] = 7  # meant as iterations
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    process = start_node(node, ['--ros-args', '--params-file', str(path)])
    probe = Probe(rclpy_context)
    try:
        assert spin_until(probe, lambda: node.name in probe.reporting, START_TIMEOUT), \
            process.output[-3000:]
        # rclpy drops the override of a parameter nobody declares, without a word
        assert probe.parameters(node.name, ['iterations'])['iterations'] == 20
    finally:
        probe.destroy_node()
        assert process.stop(signum=signal.SIGINT) == 0, process.output[-3000:]
    assert 'iteration' not in process.output
    assert parameter_file_problems(path, declared_parameters(node)) == [
        'iteration: not declared by the node']


def _topics(tree):
    """Yield every display's topic entry ({'Value': name, ...}) of an RViz config tree."""
    if isinstance(tree, dict):
        if isinstance(tree.get('Topic'), dict):
            yield tree['Class'], tree['Topic']
        for value in tree.values():
            yield from _topics(value)
    elif isinstance(tree, list):
        for value in tree:
            yield from _topics(value)


def test_the_rviz_view_shows_only_topics_the_suite_publishes_with_their_qos(launch_stand_ins):
    path = SRC / 'bubble_bringup/rviz/cell.rviz'
    config = yaml.safe_load(path.read_text())
    published = {topic.name: topic for topic in contract.all_topics()}
    # the pose estimator's private ~/markers, under its node name
    markers = '/pose_estimator/markers'
    shown = {topic['Value']: (kind, topic) for kind, topic in _topics(config)}
    assert {'/bubbles/left/deformation', '/bubbles/right/deformation', '/bubbles/imprint',
            markers, '/arm/target_pose', '/arm/grasp_pose'} <= set(shown)
    for name, (kind, topic) in shown.items():
        assert name in published or name == markers, f'{name} is published by no node'
        if name in published:
            expected = published[name].qos.reliability
            assert topic['Reliability Policy'].lower().replace(' ', '_') == expected, name
    assert config['Visualization Manager']['Global Options']['Fixed Frame'] == (
        contract.BASE_FRAME)
    assert any(d['Class'] == 'rviz_default_plugins/TF'
               for d in config['Visualization Manager']['Displays'])  # the measured flange
    _, nodes = run_launch_file(LAUNCH / 'cell.launch.py', rviz='true')
    assert nodes[-1]['executable'] == 'rviz2'
    assert Path(nodes[-1]['arguments'][1]).read_text() == path.read_text()
    _, nodes = run_launch_file(LAUNCH / 'cell.launch.py')
    assert all(n['executable'] != 'rviz2' for n in nodes)
