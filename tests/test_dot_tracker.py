"""The A.1 sensor evaluation: dots detected, tracked, and the top-5 % deformation."""

from pathlib import Path

from bubble_perception.dot_tracker import detect_dots, dot_deformation, main
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
import pytest

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'pivoting_marker_20'


@pytest.fixture(scope='module')
def states():
    cell = SimulatedCell(CellConfig(tool_id='marker_20', initial_squeeze=0.007,
                                    initial_angle=0.0), seed=0)
    flat = np.zeros((171, 224))
    ref_depth = cell.cameras['left'].depth_image(flat, cell.rng)
    ref_ir = cell.ir['left'].render(ref_depth, flat, cell.rng)
    depth, deformation = cell.render_depth()['left']
    ir = cell.ir['left'].render(depth, deformation, cell.rng)
    return cell, ref_ir, ir, ref_depth, depth, deformation


def test_dots_are_found_and_their_deformation_measured(states):
    cell, ref_ir, ir, ref_depth, depth, deformation = states
    assert len(detect_dots(ref_ir)) >= 0.9 * len(cell.ir['left'].dots)
    result = dot_deformation(ref_ir, ir, ref_depth, depth, cell.intrinsics)
    assert len(result.deformation) >= 0.9 * len(cell.ir['left'].dots)
    assert result.top_mean() == pytest.approx(deformation.max(), abs=0.0015)
    assert np.median(result.deformation) < 0.002  # most dots lie away from the contact


def test_the_executable_reads_files_and_bags(states, tmp_path, capsys):
    cell, ref_ir, ir, ref_depth, depth, _ = states
    names = ['ref_ir', 'ir', 'ref_depth', 'depth']
    for name, image in zip(names, (ref_ir, ir, ref_depth, depth)):
        np.save(tmp_path / f'{name}.npy', image)
    assert main(['--reference-ir', str(tmp_path / 'ref_ir.npy'), '--deformed-ir',
                 str(tmp_path / 'ir.npy'), '--reference-depth', str(tmp_path / 'ref_depth.npy'),
                 '--deformed-depth', str(tmp_path / 'depth.npy')]) == 0
    assert 'top 5% mean deformation' in capsys.readouterr().out
    assert main(['--bag', str(BAG)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) >= 10 and all('dots, top 5% mean deformation' in line for line in lines)
    assert main(['--bag', str(BAG.parent / 'README.md')]) == 1
    assert 'not an MCAP file' in capsys.readouterr().out
