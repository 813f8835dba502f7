"""`calibrate_surface` against the simulated cell placed off the origin, through the bridges.

The simulated cell stands with its table 5 cm above base_link and its base turned 30
degrees, behind the arm and gripper bridges. Every node takes a calibration that is the
placement's but for its surface, 3 cm too low and tilted 2 degrees (the calibration in use
before the table was measured): the bridges' table limit and the pose estimator's contact
projection use that wrong surface too, as on a cell. `calibrate_surface` starts from it,
probes with the grasped marker and must write the table where the cell has it.
"""

import math
import shutil

from bubble_experiments.closed_loop import ClosedLoop
from bubble_msgs_py.calibration import calibration_path, load_calibration, read_document
from bubble_msgs_py.cell_limits import load_arm_limits, load_surface, Surface
from bubble_msgs_py.process_group import module_command, NodeProcess, ros_args
from bubble_msgs_py.se3 import axis_angle_to_matrix
from bubble_sim.placement import placed_calibration, placed_surface, placement
import numpy as np
import pytest
import yaml

PLACED = {'table_height': 0.05, 'base_yaw_deg': 30.0}
MODULE = 'bubble_bringup.calibrate_surface_node'
TIMEOUT_S = 300.0


@pytest.mark.ros
@pytest.mark.slow
def test_the_table_of_a_placed_cell_is_measured_through_the_bridges(tmp_path):
    sim = {'task': 'pivoting', 'tool': 'marker_20', 'seed': 0, 'initial_angle_deg': 20.0,
           'initial_grasp_angle_deg': 25.0, **PLACED}
    out, in_use = tmp_path / 'measured.yaml', tmp_path / 'in_use.yaml'
    truth, _ = placed_surface(placement(**PLACED))
    placed_calibration(placement(**PLACED), in_use)
    document = read_document(in_use)
    wrong = Surface(truth.point - [0.0, 0.0, 0.03],
                    axis_angle_to_matrix([0.0, math.radians(2.0), 0.0]) @ truth.normal)
    document['surface'] = {'point': wrong.point.tolist(), 'normal': wrong.normal.tolist()}
    in_use.write_text(yaml.safe_dump(document, sort_keys=False))
    with ClosedLoop(sim, {'model': 'jacobian', 'autostart': False}, interface='driver',
                    calibration=in_use) as loop:
        assert loop.start_with_empty_membranes(120.0, commanding=False)
        process = loop.group.start('calibrate_surface', module_command(MODULE, *ros_args(
            {'out_file': str(out), 'calibration_file': str(in_use), 'points': 3})))
        status = process.wait(TIMEOUT_S)
        assert status == 0, process.output[-4000:]
    assert 'Traceback' not in process.output
    measured = load_surface(out)
    assert abs(wrong.height(truth.point) - 0.03) < 1e-3  # the prior: 3 cm off
    assert abs(truth.height(measured.point)) < 0.002  # on the cell's table, within 2 mm
    # the cell's actions stay in the grasp plane (its x the world's, turned with the base):
    # the tilt along the probes' line is measured, the prior's across it is kept. Along
    # the 8 cm of three probes, contacts each within a millimetre or so (the averaged tip
    # estimate's error) tilt the line by up to about 2 degrees
    grasp_x = placement(**PLACED)[:3, :3] @ [1.0, 0.0, 0.0]
    line = np.cross(wrong.normal, grasp_x)
    line /= np.linalg.norm(line)
    assert abs(measured.normal @ line - truth.normal @ line) < math.sin(math.radians(3.0))
    assert abs(measured.normal @ grasp_x - wrong.normal @ grasp_x) < 1e-3
    assert 'the line observed' in process.output
    # the rest of the calibration is the one it started from, and it loads
    written, source = read_document(out), read_document(in_use)
    assert {k: v for k, v in written.items() if k != 'surface'} == \
        {k: v for k, v in source.items() if k != 'surface'}
    assert set(load_calibration(out)) == {'left', 'right'}
    np.testing.assert_allclose(load_arm_limits(out)[0].nominal_rotation,
                               load_arm_limits(in_use)[0].nominal_rotation)
    assert 'contact 3:' in process.output and 'written to' in process.output


@pytest.mark.ros
def test_it_never_writes_over_the_calibration_in_use_without_force(tmp_path):
    in_use = tmp_path / 'calibration.yaml'
    shutil.copy(calibration_path(), in_use)
    before = in_use.read_text()
    process = NodeProcess('calibrate_surface', module_command(MODULE, *ros_args(
        {'out_file': str(in_use), 'calibration_file': str(in_use)})))
    assert process.wait(60.0) == 1, process.output
    errors = [line for line in process.lines if line.startswith('error:')]
    assert len(errors) == 1 and 'the calibration in use' in errors[0] and 'force' in errors[0]
    assert in_use.read_text() == before and 'Traceback' not in process.output
