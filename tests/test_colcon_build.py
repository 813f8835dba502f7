"""The workspace builds with colcon, and every executable is where `ros2 run` looks."""

import importlib.metadata
import os
from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (REPO / 'src').iterdir() if (p / 'package.xml').exists())


def console_scripts(package):
    """Return the executables a package declares, from its installed metadata."""
    entry_points = importlib.metadata.distribution(package).entry_points
    return sorted(ep.name for ep in entry_points if ep.group == 'console_scripts')


@pytest.fixture(scope='module')
def install_base(tmp_path_factory):
    base = tmp_path_factory.mktemp('colcon')
    colcon = Path(sys.executable).with_name('colcon')
    result = subprocess.run(
        [str(colcon), '--log-base', str(base / 'log'), 'build', '--base-paths', str(REPO / 'src'),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install'),
         '--event-handlers', 'console_direct-'],
        cwd=base, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return base / 'install'


def test_every_package_is_built_and_indexed(install_base):
    assert PACKAGES == ['bubble_bringup', 'bubble_dynamics', 'bubble_experiments',
                        'bubble_mppi', 'bubble_msgs_py', 'bubble_perception', 'bubble_sim']
    for package in PACKAGES:
        prefix = install_base / package
        assert (prefix / 'share/ament_index/resource_index/packages' / package).exists()
        assert (prefix / 'share' / package / 'package.xml').exists()
    assert (install_base / 'bubble_msgs_py/share/bubble_msgs_py/config/calibration.yaml').exists()


def test_executables_resolve_like_ros2_run_and_answer_help(install_base):
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(str(install_base / p) for p in PACKAGES)
    site = f'lib/python{sys.version_info.major}.{sys.version_info.minor}/site-packages'
    env['PYTHONPATH'] = os.pathsep.join(str(install_base / p / site) for p in PACKAGES)
    found = []
    for package in PACKAGES:
        # ros2 run: the package prefix from the ament index, then lib/<package>/<exe>.
        lookup = subprocess.run(
            [sys.executable, '-c', 'import sys; from ament_index_python.packages import '
             'get_package_prefix; print(get_package_prefix(sys.argv[1]))', package],
            env=env, capture_output=True, text=True, check=True)
        for executable in console_scripts(package):
            path = Path(lookup.stdout.strip()) / 'lib' / package / executable
            assert path.is_file() and os.access(path, os.X_OK), path
            result = subprocess.run([str(path), '--help'], env=env, capture_output=True,
                                    text=True, timeout=60)
            assert result.returncode == 0, result.stderr
            assert 'usage:' in result.stdout
            found.append(executable)
    assert {'bag_record', 'bag_play', 'topic_echo', 'depth_test_pattern'} <= set(found)
