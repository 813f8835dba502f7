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


def test_mono8_images_give_the_same_dots_as_mono16(states):
    """pmd-royale-ros publishes an 8-bit grey image where pico_flexx_driver has mono16."""
    cell, ref_ir, ir, ref_depth, depth, deformation = states
    ref8, ir8 = ((image >> 8).astype(np.uint8) for image in (ref_ir, ir))
    result = dot_deformation(ref8, ir8, ref_depth, depth, cell.intrinsics)
    assert len(result.deformation) >= 0.9 * len(cell.ir['left'].dots)
    assert result.top_mean() == pytest.approx(deformation.max(), abs=0.0015)


def test_the_bag_reader_takes_mono8_and_refuses_other_ir_encodings(tmp_path):
    from bubble_msgs_py import contract
    from bubble_msgs_py.contract import ContractError
    from bubble_msgs_py.image import image_to_numpy, numpy_to_image
    image = numpy_to_image(np.zeros((171, 224), np.uint8), 'mono8')
    assert image_to_numpy(image, expect_encoding=contract.IR_ENCODINGS).dtype == np.uint8
    with pytest.raises(ContractError):
        image_to_numpy(numpy_to_image(np.zeros((171, 224), np.float32), '32FC1'),
                       expect_encoding=contract.IR_ENCODINGS)


def test_dots_of_a_distorted_camera_are_back_projected_through_the_lens():
    from bubble_perception.undistortion import Undistorter
    cell = SimulatedCell(CellConfig(tool_id='marker_20', initial_squeeze=0.007,
                                    initial_angle=0.0, distortion_model='rational_polynomial',
                                    distortion=(-0.45, 0.1)), seed=0)
    ref_depth = cell.empty_depth('left')
    ref_ir = cell.ir['left'].render(ref_depth, np.zeros((171, 224)), cell.rng)
    depth, deformation = cell.render_depth()['left']
    ir = cell.ir['left'].render(depth, deformation, cell.rng)
    result = dot_deformation(ref_ir, ir, ref_depth, depth, cell.intrinsics)
    assert len(result.deformation) >= 0.8 * len(cell.ir['left'].dots)
    assert result.top_mean() == pytest.approx(deformation.max(), abs=0.0015)
    corner = np.array([[20.0, 15.0]])
    assert np.abs(Undistorter().undistort_points(corner, cell.intrinsics) - corner).max() > 3
