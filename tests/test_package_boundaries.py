"""The packages that run on the real cell never import or start the simulator.

Everything that drives `bubble_sim` lives in `bubble_experiments`; the product packages
must work on a cell where `bubble_sim` is not installed at all.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
PRODUCT = ('bubble_msgs_py', 'bubble_perception', 'bubble_dynamics', 'bubble_mppi',
           'bubble_bringup')
HARNESS = ('bubble_sim', 'bubble_experiments')


def references(path):
    """Return the harness packages that a module imports or names in a string literal.

    Docstrings (bare string expressions) may name them; code strings may not, since a
    module name in a string is how a process of the simulator would be started.
    """
    tree = ast.parse(path.read_text(), str(path))
    docstrings = {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.Expr)}
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docstrings):
            names = node.value.replace('/', ' ').replace('.', ' ').split()
        found |= {name.split('.')[0] for name in names} & set(HARNESS)
    return found


def test_the_check_sees_an_import_and_a_module_string(tmp_path):
    module = tmp_path / 'm.py'
    module.write_text('"""Docs may name bubble_sim."""\nimport os\n')
    assert references(module) == set()
    module.write_text('from bubble_sim.cell import SimulatedCell\n')
    assert references(module) == {'bubble_sim'}
    module.write_text("COMMAND = ['-m', 'bubble_sim.sim_cell_node']\n")
    assert references(module) == {'bubble_sim'}


@pytest.mark.parametrize('package', PRODUCT)
def test_product_packages_do_not_use_the_simulator(package):
    offenders = {}
    for path in sorted((SRC / package / package).rglob('*.py')):
        found = references(path)
        if found:
            offenders[str(path.relative_to(SRC))] = sorted(found)
    assert offenders == {}
    manifest = (SRC / package / 'package.xml').read_text()
    for harness in HARNESS:
        assert f'>{harness}<' not in manifest
