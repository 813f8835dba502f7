"""Build tf2_msgs and control_msgs from their definitions and install them into a venv.

    python interfaces/build.py --venv .venv [--build-dir DIR] [--jobs 2] [--force] [--verbose]
    python interfaces/build.py --venv .venv --check    (exit 0: up to date, 1: not; no build)

PyPI has no wheels of tf2_msgs and control_msgs, so this builds both ament_cmake packages
(interfaces/tf2_msgs, interfaces/control_msgs) with cmake, the PyPI ROS wheels' rosidl
generators and ament_cmake (pinned in requirements.txt) and Debian's cmake and g++,
and installs them into the venv's prefix the way the wheels lay out theirs: libraries in
<venv>/lib (the ros_wheels_bootstrapper .pth puts it on LD_LIBRARY_PATH when Python starts),
Python packages in the venv's site-packages, definitions and the ament index under
<venv>/share. A plain `<venv>/bin/python -c 'from tf2_msgs.msg import TFMessage'` then works.

Cached: the build is skipped when the venv's stamp (<venv>/.interfaces-stamp) holds the same
key (a hash of everything under interfaces/ that the build reads, the venv's ROS wheel and
numpy versions, its Python, cmake and the C++ compiler) and every file it installed is still
there. Each venv gets a build of its own, since the Python extensions compile against that
venv's numpy headers. Needs no network.
"""

import argparse
import fcntl
import hashlib
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
# In build order; each depends only on packages of the PyPI wheels.
PACKAGES = ('tf2_msgs', 'control_msgs')
PROJECT_INCLUDE = HERE / 'cmake' / 'drop_missing_include_dirs.cmake'
STAMP = '.interfaces-stamp'
LOCK = '.interfaces-lock'
# What the venv must import once installed (checked before the stamp is written).
SMOKE = ('from tf2_msgs.msg import TFMessage, TF2Error; '
         'from tf2_msgs.action import LookupTransform; '
         'from tf2_msgs.srv import FrameGraph; '
         'from control_msgs.msg import GripperCommand; '
         'from control_msgs.action import GripperCommand, ParallelGripperCommand')
# Run by the venv's Python: the versions of its ROS wheels, numpy and Python.
VERSIONS = ('import importlib.metadata as m, json, sys; '
            'print(json.dumps({"python": sys.version, "distributions": sorted('
            '(d.metadata["Name"].lower().replace("_", "-"), d.version) '
            'for d in m.distributions() if d.metadata["Name"] and '
            '(d.metadata["Name"].lower().startswith("ros") or '
            'd.metadata["Name"].lower() in ("numpy", "catkin-pkg", "empy", "lark-parser")))}))')


def parse_args(argv):
    """Return the command line's options."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--venv', type=Path, default=REPO / '.venv',
                        help='the virtual environment to install into (default .venv)')
    parser.add_argument('--build-dir', type=Path, default=None,
                        help='where cmake builds (default build/interfaces/<venv name>)')
    parser.add_argument('--jobs', type=int, default=2, help='cmake --build -j (default 2)')
    parser.add_argument('--force', action='store_true', help='build even when up to date')
    parser.add_argument('--verbose', action='store_true', help="show cmake's output")
    parser.add_argument('--check', action='store_true',
                        help='only say whether the venv is up to date (exit 0) or not (1)')
    return parser.parse_args(argv)


def build_env(venv):
    """Return the environment for cmake and the venv's Python: this venv's tools first."""
    env = dict(os.environ)
    # Let the venv's ros_wheels_bootstrapper set LD_LIBRARY_PATH for its own Python, and keep
    # the libraries of the venv that runs this script (when another one) off it.
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    own = Path(sys.prefix).absolute()
    if own != venv:
        kept = [p for p in env.get('LD_LIBRARY_PATH', '').split(os.pathsep)
                if p and not Path(p).absolute().is_relative_to(own)]
        env['LD_LIBRARY_PATH'] = os.pathsep.join(kept)
    for name in ('PYTHONPATH', 'PYTHONHOME'):
        env.pop(name, None)
    env['PATH'] = os.pathsep.join([str(venv / 'bin'), env.get('PATH', '')])
    env['AMENT_PREFIX_PATH'] = str(venv)
    env['CMAKE_PREFIX_PATH'] = str(venv)
    return env


def first_line(command, env):
    """Return the first line that `command` prints ('' when it cannot be run)."""
    try:
        out = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return ''
    return (out.stdout.strip().splitlines() or [''])[0]


def definition_files():
    """Return every file under interfaces/ that the build reads, sorted."""
    files = [HERE / 'build.py', PROJECT_INCLUDE]
    for package in PACKAGES:
        files += [p for p in (HERE / package).rglob('*')
                  if p.is_file() and '__pycache__' not in p.parts]
    return sorted(set(files))


def cache_key(venv, env):
    """Return the hash of the definitions, the venv's wheel versions and the toolchain."""
    digest = hashlib.sha256()
    for path in definition_files():
        digest.update(str(path.relative_to(HERE)).encode() + b'\0')
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    versions = subprocess.run([str(venv / 'bin' / 'python'), '-c', VERSIONS], env=env,
                              capture_output=True, text=True, check=True).stdout
    digest.update(versions.encode())
    for tool in (['cmake', '--version'], ['c++', '--version'], ['cc', '--version']):
        digest.update(first_line(tool, env).encode() + b'\0')
    digest.update(str(venv).encode())
    return digest.hexdigest()


def read_stamp(venv):
    """Return the venv's stamp ({} when there is none or it is unreadable)."""
    try:
        return json.loads((venv / STAMP).read_text())
    except (OSError, ValueError):
        return {}


def up_to_date(stamp, key):
    """Return whether the stamp has this key and every file it installed is still there."""
    files = stamp.get('files') or []
    return stamp.get('key') == key and bool(files) and all(os.path.lexists(f) for f in files)


def remove_installed(stamp):
    """Remove what an earlier build installed, so that no dropped definition lingers."""
    for name in stamp.get('files') or []:
        path = Path(name)
        if path.is_file() or path.is_symlink():
            path.unlink()


def run(command, log, env, verbose, cwd=None):
    """Run a command, its output into `log` (and the terminal when verbose); raise on failure."""
    with open(log, 'a') as out:
        out.write('$ ' + ' '.join(str(c) for c in command) + '\n')
        out.flush()
        if verbose:
            result = subprocess.run(command, env=env, cwd=cwd)
        else:
            result = subprocess.run(command, env=env, cwd=cwd, stdout=out,
                                    stderr=subprocess.STDOUT)
    if result.returncode != 0:
        if not verbose:
            sys.stderr.write(''.join(Path(log).read_text().splitlines(True)[-60:]))
        raise SystemExit(f'interfaces: {command[0]} failed (exit {result.returncode}); '
                         f'full log: {log}')


def build_package(package, venv, build_root, jobs, env, verbose):
    """Configure, build and install one package from nothing; return the files installed."""
    build = build_root / package
    shutil.rmtree(build, ignore_errors=True)
    build.mkdir(parents=True)
    log = build / 'build.log'
    run(['cmake', '-S', str(HERE / package), '-B', str(build),
         '-DCMAKE_BUILD_TYPE=Release',
         '-DBUILD_TESTING=OFF',
         f'-DCMAKE_INSTALL_PREFIX={venv}',
         f'-DCMAKE_PREFIX_PATH={venv}',
         f'-DPython3_EXECUTABLE={venv / "bin" / "python"}',
         f'-DCMAKE_PROJECT_INCLUDE={PROJECT_INCLUDE}'], log, env, verbose)
    run(['cmake', '--build', str(build), f'-j{jobs}'], log, env, verbose)
    run(['cmake', '--install', str(build)], log, env, verbose)
    return (build / 'install_manifest.txt').read_text().split()


def main(argv=None):
    """Build and install the interface packages into the venv unless they are up to date."""
    args = parse_args(argv)
    venv = args.venv.absolute()
    if not (venv / 'bin' / 'python').exists():
        raise SystemExit(f'interfaces: {venv} is no virtual environment (no bin/python)')
    for tool in ('cmake', 'c++'):
        if shutil.which(tool) is None:
            raise SystemExit(f'interfaces: {tool} not found (apt-get install cmake g++)')
    for package in ('ament_cmake', 'rosidl_default_generators', 'ament_cmake_ros'):
        if not (venv / 'share' / package / 'cmake').is_dir():
            raise SystemExit(f'interfaces: no {package} in {venv}: pip install -r '
                             f'{(REPO / "requirements.txt").relative_to(REPO)} first')
    name = venv.name.lstrip('.') or 'venv'
    build_root = (args.build_dir or REPO / 'build' / 'interfaces' / name).absolute()
    env = build_env(venv)
    with open(venv / LOCK, 'w') as lock:
        # One build per venv at a time; a second one waits, then finds it up to date.
        fcntl.flock(lock, fcntl.LOCK_EX)
        key = cache_key(venv, env)
        stamp = read_stamp(venv)
        if args.check or (not args.force and up_to_date(stamp, key)):
            fresh = up_to_date(stamp, key)
            print(f'interfaces: {", ".join(PACKAGES)} {"up" if fresh else "not up"} to date '
                  f'in {venv}')
            return 0 if fresh else 1
        start = time.monotonic()
        remove_installed(stamp)
        (venv / STAMP).unlink(missing_ok=True)
        files = []
        for package in PACKAGES:
            print(f'interfaces: building {package} into {venv} ({build_root / package})',
                  flush=True)
            files += build_package(package, venv, build_root, args.jobs, env, args.verbose)
        check = subprocess.run([str(venv / 'bin' / 'python'), '-c', SMOKE], env=env,
                               capture_output=True, text=True)
        if check.returncode != 0:
            raise SystemExit('interfaces: installed, but the venv cannot import them:\n'
                             + check.stderr[-3000:])
        (venv / STAMP).write_text(json.dumps({'key': key, 'files': sorted(set(files))},
                                             indent=1) + '\n')
        print(f'interfaces: {", ".join(PACKAGES)} built and installed in '
              f'{time.monotonic() - start:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
