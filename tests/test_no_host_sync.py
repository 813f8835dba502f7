"""The hot loops never read a tensor back to the host: a static check of their source.

On CUDA, `.item()`, `.cpu()`, `.numpy()`, `.tolist()`, `nonzero`, `float()`/`int()`/
`bool()` of a tensor, a Python `if` on a tensor's value, and a copy from the host
(`torch.tensor(..., device=...)`) each wait for every kernel queued so far: inside the
control step's rollouts or an ICP iteration that stalls the GPU once per iteration. The
functions below are the control step and the batched ICP: those that loop (MPPI's
rollout, the ICP iterations, the contact rounds) and those that they call per iteration.
Each is parsed (ast) and fails on any of those reads. The CPU-only helpers that
deliberately go through numpy (`_masked_median_numpy`, `_threshold_selected_rows`) are
not listed: the functions here pick them only for CPU tensors.
"""

import ast
from pathlib import Path
import textwrap

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
HOT = {
    'bubble_perception/bubble_perception/icp.py': [
        'icp', '_median_limit', 'masked_median', '_masked_median_torch',
        'procrustes_columns', 'initial_pose', 'principal_axes', '_expanded',
        'signed_axis', 'start_axis', 'start_of_axes', 'start_turns',
        '_PlanarFit.pairs', '_PlanarFit.update', '_PlanarFit._extrapolate',
        '_PlanarFit.transform', '_Se3Fit.pairs', '_Se3Fit.update'],
    'bubble_perception/bubble_perception/closest_point_field.py': [
        'nearest_index', 'exact_closest', 'exact_closest_columns', 'onto_plane',
        'ClosestPointField.closest_in_plane', 'ClosestPointField.closest_columns',
        'ClosestPointField.voxels_of', 'ClosestPointField.voxels',
        'ClosestPointField._flat_index', 'ClosestPointField._rows',
        'ClosestPointField.plane_voxels'],
    'bubble_perception/bubble_perception/contact.py': [
        'in_contact', 'lowest_point', 'surface_distance', '_rotate_about_x',
        '_turn_and_slide', 'project_to_surface', '_slide_to_surface'],
    'bubble_perception/bubble_perception/pose_estimation.py': ['PoseEstimator.estimate'],
    'bubble_perception/bubble_perception/predicted.py': [
        'PredictedObservation.deformation', 'PredictedObservation.imprint'],
    'bubble_perception/bubble_perception/imprint.py': [
        'imprint_threshold', '_threshold_every_row', 'first_members', 'near_core', '_count'],
    'bubble_perception/bubble_perception/se3_torch.py': [
        'axis_angle_to_rotation', 'rotation_to_axis_angle', 'rotation_x', 'pose6_to_matrix',
        'matrix_to_pose6'],
    'bubble_mppi/bubble_mppi/mppi.py': [
        'MPPI.sample', 'MPPI._stepped_cost', 'MPPI.command', 'MPPI._update'],
    'bubble_mppi/bubble_mppi/controller.py': [
        'repeat_state', '_wrapped', 'MembraneController._rollout_cost',
        'MembraneController._read_predicted', 'MembraneController._observe_predicted',
        'MembraneController.observe_maps'],
    'bubble_mppi/bubble_mppi/costs.py': ['PivotingGoal.cost', 'DrawingGoal.cost'],
    'bubble_dynamics/bubble_dynamics/models.py': [
        'DynamicsModel.decode', 'DynamicsModel._next_grasp', 'DynamicsModel._inputs',
        'MembraneDynamics.step', 'LinearDynamics.step', 'ObjectPoseDynamics.step',
        'FixedModel.step', 'JacobianModel.step', 'Normalization.forward',
        'Normalization.inverse', 'PoseReadout.forward', 'DynamicsModel.read_out',
        'DynamicsModel.read_angle'],
    'bubble_dynamics/bubble_dynamics/poses.py': [
        'action_delta', 'robot_action', 'transform_error', 'tool_angles'],
}
READ_BACK = {'item', 'cpu', 'numpy', 'tolist', 'nonzero'}
TRUTH = {'any', 'all'}  # a Python truth value of these is a read back


def _functions(tree):
    """Return {qualified name: function node} of a module, methods as Class.method."""
    found = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found[node.name] = node
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    found[f'{node.name}.{item.name}'] = item
    return found


def _is_shape(node):
    """Return whether a node is `x.shape[...]`: a Python int on every device."""
    return (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Attribute)
            and node.value.attr == 'shape')


def _reads_a_value(expression):
    """Return whether an expression may be a tensor's value: a torch call, `.any()`, an index.

    Indices of `.shape` are Python ints; the hot functions index nothing else in a test.
    """
    for node in ast.walk(expression):
        if isinstance(node, ast.Subscript) and not _is_shape(node):
            return True
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and (
                node.func.attr in TRUTH or (isinstance(node.func.value, ast.Name)
                                            and node.func.value.id == 'torch')):
            return True
    return False


def host_reads(function):
    """Return 'line: what' for each read back to the host in a function node."""
    found = []
    for node in ast.walk(function):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr in READ_BACK:  # x.nonzero() and torch.nonzero(x) alike
                found.append(f'{node.lineno}: .{node.func.attr}()')
            # a copy from the host onto a device, which waits for the queued work as well
            if (node.func.attr == 'tensor' and isinstance(node.func.value, ast.Name)
                    and node.func.value.id == 'torch'
                    and any(k.arg == 'device' for k in node.keywords)):
                found.append(f'{node.lineno}: torch.tensor(..., device=)')
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ('float', 'int', 'bool')
                and any(_reads_a_value(arg) for arg in node.args)):
            found.append(f'{node.lineno}: {node.func.id}() of a tensor')
        if (isinstance(node, (ast.If, ast.While, ast.IfExp, ast.Assert))
                and _reads_a_value(node.test)):
            found.append(f'{node.lineno}: `{type(node).__name__.lower()}` on a value')
    return found


def _snippet_reads(source):
    tree = ast.parse(textwrap.dedent(source))
    return {name: host_reads(node) for name, node in _functions(tree).items()}


def test_the_check_catches_each_kind_of_read_back():
    reads = _snippet_reads("""
        def clean(x, count):
            total = x.sum() * 0
            for _ in range(count):
                total = total + torch.where(x > 0, x, 0).sum()
            if count > x.shape[0]:
                total = total * 2
            return total, int(round(0.5 * (x.shape[1] - 1)))

        def injected(x, count):
            for _ in range(count):
                if x.max().item() < 1e-6:
                    break
            return x

        def others(x):
            while not (x > 0).all():
                x = x + 1
            rows = torch.nonzero(x) + torch.tensor([1], device=x.device)
            if x[0]:
                x = x.cpu().numpy().tolist()
            return int(torch.argmax(x)), float(x[1]), bool(x.any()), rows
        """)
    what = {name: sorted(r.split(': ', 1)[1] for r in found) for name, found in reads.items()}
    assert what['clean'] == []
    assert what['injected'] == ['.item()']
    assert what['others'] == sorted([
        '`while` on a value', '.nonzero()', 'torch.tensor(..., device=)', '`if` on a value',
        '.cpu()', '.numpy()', '.tolist()', 'int() of a tensor', 'float() of a tensor',
        'bool() of a tensor'])


@pytest.mark.parametrize('module', sorted(HOT))
def test_the_hot_loops_do_not_read_back_to_the_host(module):
    path = SRC / module
    functions = _functions(ast.parse(path.read_text(), str(path)))
    missing = [name for name in HOT[module] if name not in functions]
    assert missing == [], f'{module}: renamed or removed? update HOT'
    offenders = {name: reads for name in HOT[module]
                 if (reads := host_reads(functions[name]))}
    assert offenders == {}
