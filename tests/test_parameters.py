"""Node parameters: one source of each default, declared with descriptors."""

import importlib
import importlib.util
from pathlib import Path

from bubble_bringup.arm_bridge_node import PARAMETERS as ARM_BRIDGE_PARAMETERS
from bubble_bringup.gripper_bridge_node import PARAMETERS as GRIPPER_BRIDGE_PARAMETERS
from bubble_dynamics.collector_node import PARAMETERS as COLLECTOR_PARAMETERS
from bubble_mppi.controller import ControllerParams
from bubble_mppi.controller_node import PARAMETERS as CONTROLLER_PARAMETERS
from bubble_msgs_py.node_runner import declare_parameters, parameter_descriptor
from bubble_msgs_py.parameters import ParameterSpec
from bubble_msgs_py.process_group import module_command, NodeProcess
from bubble_perception.deformation_node import PARAMETERS as DEFORMATION_PARAMETERS
from bubble_perception.pose_estimator_node import PARAMETERS as POSE_ESTIMATOR_PARAMETERS
from helpers import parameter_file_problems
import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'src/bubble_bringup/config'
# every cell node's parameter file, with what the node declares
PARAMETER_FILES = {
    'deformation': DEFORMATION_PARAMETERS,
    'pose_estimator': POSE_ESTIMATOR_PARAMETERS,
    'controller': CONTROLLER_PARAMETERS,
    'arm_bridge': ARM_BRIDGE_PARAMETERS,
    'gripper_bridge': GRIPPER_BRIDGE_PARAMETERS,
    'collector': COLLECTOR_PARAMETERS,
}


@pytest.mark.parametrize('node', PARAMETER_FILES)
def test_a_parameter_file_holds_exactly_the_declared_parameters_and_defaults(node):
    assert parameter_file_problems(CONFIG / f'{node}.yaml', PARAMETER_FILES[node]) == []


def test_the_file_check_catches_an_undeclared_a_missing_and_a_mistyped_parameter(tmp_path):
    path = tmp_path / 'pose_estimator.yaml'
    document = yaml.safe_load((CONFIG / 'pose_estimator.yaml').read_text())
    listed = document['/**']['ros__parameters']
    listed['iteration'] = listed.pop('iterations')  # a typo: the node keeps its default
    listed['seed'] = 0.0
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    assert parameter_file_problems(path, POSE_ESTIMATOR_PARAMETERS) == [
        'iteration: not declared by the node', 'iterations: missing',
        'seed: 0.0, the node declares 0']


def test_the_controller_core_defaults_are_the_node_defaults():
    declared = {spec.name: spec.default for spec in CONTROLLER_PARAMETERS}
    core = ControllerParams()
    assert declared['num_samples'] == core.num_samples and declared['lambda'] == core.lambda_
    assert declared['seed'] == core.seed and declared['icp_mode'] == core.icp_mode


def test_a_descriptor_carries_description_range_and_read_only():
    integer = parameter_descriptor(ParameterSpec('n', 3, 'count', (1, 9)))
    assert integer.description == 'count' and integer.read_only
    assert (integer.integer_range[0].from_value, integer.integer_range[0].to_value) == (1, 9)
    real = parameter_descriptor(ParameterSpec('x', 0.5, 'fraction', (0.0, 1.0), False))
    assert not real.read_only and real.floating_point_range[0].to_value == 1.0
    with pytest.raises(TypeError):
        parameter_descriptor(ParameterSpec('s', 'text', 'a string', (0, 1)))


def test_declared_parameters_refuse_out_of_range_and_read_only_changes(rclpy_context):
    from rclpy.parameter import Parameter
    node = Node('parameter_probe', context=rclpy_context)
    try:
        value = declare_parameters(node, [
            ParameterSpec('n', 3, 'count', (1, 9)),
            ParameterSpec('rate', 2.0, 'Hz', (0.5, 4.0), read_only=False)])
        assert value('n') == 3 and value('rate') == 2.0
        descriptor = node.describe_parameter('n')
        assert descriptor.type == ParameterType.PARAMETER_INTEGER and descriptor.read_only
        assert not node.set_parameters([Parameter('n', value=4)])[0].successful
        assert not node.set_parameters([Parameter('rate', value=9.0)])[0].successful
        assert node.set_parameters([Parameter('rate', value=3.0)])[0].successful
        assert value('rate') == 3.0
        with pytest.raises(ParameterException):
            node.declare_parameter('m', 5, parameter_descriptor(
                ParameterSpec('m', 5, 'count', (6, 9))))
    finally:
        node.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('setting', ['mode:=Blocking', 'icp_mode:=nearest', 'task:=juggling'])
def test_a_string_parameter_outside_its_choices_ends_the_controller_in_one_line(setting):
    # an unknown mode would otherwise fall through to a branch: 'Blocking' commanded every
    # 50 ms without waiting for the cell to settle
    name = setting.split(':=')[0]
    process = NodeProcess('controller', module_command(
        'bubble_mppi.controller_node', '--ros-args', '-p', setting))
    assert process.wait(60) == 1
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and f'bad parameter: {name} is' in errors[0], process.output
    assert 'not one of' in errors[0] and 'Traceback' not in process.output


@pytest.mark.ros
@pytest.mark.parametrize('executable, module, device', [
    ('controller', 'bubble_mppi.controller_node', 'gpu'),
    ('pose_estimator', 'bubble_perception.pose_estimator_node', 'cuda:7'),
], ids=['not-a-device', 'no-such-cuda-device'])
def test_a_device_torch_cannot_use_ends_the_node_in_one_line(executable, module, device):
    # 'cuda:N' has too many values for choices: the form is a pattern, the rest is checked
    # when the node resolves the name (no CUDA here, or fewer than 8 devices)
    process = NodeProcess(executable, module_command(module, '--ros-args', '-p',
                                                     f'device:={device}'))
    assert process.wait(60) == 1
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and 'bad parameter:' in errors[0], process.output
    assert device in errors[0] and 'Traceback' not in process.output


def test_the_parameter_reference_in_docs_is_written_from_the_declarations():
    """docs/nodes.md is what docs/nodes.py writes from every node's PARAMETERS today."""
    script = Path(__file__).parents[1] / 'docs' / 'nodes.py'
    spec = importlib.util.spec_from_file_location('nodes_reference', script)
    reference = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(reference)
    text = reference.render()
    assert reference.OUT.read_text() == text, 'docs/nodes.md is stale: run python docs/nodes.py'
    for name, _, module in reference.NODES:
        for parameter in importlib.import_module(module).PARAMETERS:
            assert f'| `{parameter.name}` |' in text, (name, parameter.name)
