"""Every command at its `--smoke` size, as a subprocess: it exits 0 and writes what it should.

The benchmarks (through benchmarks/all.py, which runs each script), the experiment drivers
of bubble_experiments and benchmarks/results.py. Each smoke run is the real code path at
its smallest size; the checks are on what it wrote and printed, never on its timings.
"""

import json
import math
from pathlib import Path
import re
import shutil
import subprocess
import sys
import time

from bubble_dynamics.dataset import transitions_from_bag
from bubble_experiments.cli import JOURNAL
from bubble_experiments.evaluation_sets import HELD_OUT, TUNING
from bubble_mppi.controller import ControllerParams, PAPER_SIGMA_FRACTION
from bubble_mppi.controller_node import PARAMETERS as CONTROLLER_PARAMETERS
from bubble_mppi.costs import DrawingGoal, LIFT_OFF_WEIGHT, PIVOTING_PRESS_FORCE
from bubble_mppi.evaluation import DRAWING_BREAKDOWN, PIVOTING_BREAKDOWN
from bubble_mppi.goal_hold import DEFAULT_TOLERANCE_DEG
from bubble_msgs_py.pose import tool_angle
from bubble_msgs_py.se3 import pose6_to_matrix
from bubble_perception.icp import IcpParams
from bubble_perception.imprint import ImprintParams
from bubble_perception.pose_estimator_node import PARAMETERS as POSE_ESTIMATOR_PARAMETERS
from bubble_sim.placement import EXPERIMENT_PLACEMENT
import numpy as np
import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 480  # generous: a smoke run takes seconds to a minute or two on a loaded machine


def run(*args, timeout=TIMEOUT_S):
    """Run `python args...` in the repository; return the finished process (exit status 0)."""
    done = subprocess.run([sys.executable, *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, (f'exit status {done.returncode}\nstdout:\n'
                                  f'{done.stdout[-3000:]}\nstderr:\n{done.stderr[-3000:]}')
    return done


@pytest.fixture(scope='module')
def benchmarks(tmp_path_factory):
    path = tmp_path_factory.mktemp('benchmarks') / 'benchmarks.json'
    return path, run('benchmarks/all.py', '--smoke', '--json', path)


@pytest.fixture(scope='module')
def pivoting(tmp_path_factory):
    out = tmp_path_factory.mktemp('pivoting')
    return out, run('-m', 'bubble_experiments.pivoting', '--smoke', '--out', out)


@pytest.fixture(scope='module')
def pivoting_nodes(tmp_path_factory):
    """Run the pivoting smoke's first trial through the cell's nodes: jacobian, marker_20."""
    out = tmp_path_factory.mktemp('pivoting_nodes')
    return out, run('-m', 'bubble_experiments.pivoting', '--smoke', '--through', 'nodes',
                    '--tools', 'marker_20', '--methods', 'jacobian', '--out', out)


@pytest.fixture(scope='module')
def drawing_nodes(tmp_path_factory):
    """Run the drawing smoke's first drawing through the cell's nodes: jacobian, marker_20."""
    out = tmp_path_factory.mktemp('drawing_nodes')
    return out, run('-m', 'bubble_experiments.drawing', '--smoke', '--through', 'nodes',
                    '--tools', 'marker_20', '--methods', 'jacobian', '--out', out)


@pytest.fixture(scope='module')
def held_out(tmp_path_factory):
    """Run each experiment's smoke on one held-out tool, jacobian only: {task: (out, done)}."""
    runs = {}
    for task, tool in (('pivoting', HELD_OUT.smoke_tools[0]),
                       ('drawing', HELD_OUT.smoke_tools[1])):
        out = tmp_path_factory.mktemp(f'{task}_held_out')
        runs[task] = out, run('-m', f'bubble_experiments.{task}', '--smoke', '--set',
                              'held_out', '--tools', tool, '--methods', 'jacobian', '--out',
                              out)
    return runs


@pytest.fixture(scope='module')
def tuning(tmp_path_factory):
    """Sweep pivoting's jacobian at smoke size into <out>/tuning_pivoting: (out, done)."""
    out = tmp_path_factory.mktemp('tuning')
    return out, run('-m', 'bubble_experiments.tuning', '--task', 'pivoting', '--smoke',
                    '--out', out / 'tuning_pivoting')


@pytest.fixture(scope='module')
def drawing(tmp_path_factory):
    out = tmp_path_factory.mktemp('drawing')
    return out, run('-m', 'bubble_experiments.drawing', '--smoke', '--out', out)


@pytest.mark.slow
def test_every_benchmark_runs_at_smoke_size(benchmarks):
    path, done = benchmarks
    report = json.loads(path.read_text())
    # the default device, auto, is recorded as what it resolved to
    assert report['smoke'] and report['device'] == ('cuda' if torch.cuda.is_available()
                                                    else 'cpu')
    names = [b['name'] for b in report['benchmarks']]
    assert names == ['conversions', 'simulator', 'perception', 'control step (table 4)',
                     'arm bridge at 1 kHz', 'control step in the loop', 'replay (sample bag)']
    for bench in report['benchmarks']:
        assert bench['status'] == 0 and bench['rows'], bench
        assert f'[{bench["name"]}]' in done.stdout
    perception = '\n'.join(report['benchmarks'][2]['output'])
    assert 'membrane signature' in perception and 'exact' in perception
    # Open3D is optional: its row, or one line saying why it is missing
    assert 'Open3D' in perception
    control = '\n'.join(report['benchmarks'][3]['rows'])
    assert ' fast ' in control and ' exact ' in control and ' readout ' in control
    assert 'readout against fast ICP' in control
    assert 'keeps up' in '\n'.join(report['benchmarks'][4]['rows'])
    assert 'in the loop against isolated' in '\n'.join(report['benchmarks'][5]['rows'])
    assert 'x real time' in '\n'.join(report['benchmarks'][6]['rows'])


@pytest.mark.skipif(torch.cuda.is_available(), reason='this machine has CUDA')
def test_a_device_without_cuda_is_one_line_and_a_failure():
    for script in ('benchmarks/all.py', 'benchmarks/perception.py',
                   'benchmarks/control_step.py'):
        done = subprocess.run([sys.executable, script, '--device', 'cuda'], cwd=REPO,
                              capture_output=True, text=True, timeout=TIMEOUT_S)
        assert done.returncode != 0, script
        error = done.stderr.strip()
        assert 'CUDA is not available' in error and '\n' not in error, (script, error)


def assert_node_parameters(recorded, task):
    """Assert that an experiment's recorded node parameters are the nodes' own, typed alike."""
    declared = {'controller': CONTROLLER_PARAMETERS, 'pose_estimator': POSE_ESTIMATOR_PARAMETERS}
    assert set(recorded) == set(declared)
    for node, values in recorded.items():
        defaults = {spec.name: spec.default for spec in declared[node]}
        for name, value in values.items():
            assert name in defaults, (node, name)
            assert type(value) is type(defaults[name]), (node, name, value)
    assert recorded['controller']['task'] == task
    assert recorded['controller']['num_samples'] == 10  # the smoke size's, as run


@pytest.mark.slow
def test_pivoting_runs_at_smoke_size(pivoting):
    out, done = pivoting
    data = json.loads((out / 'results.json').read_text())
    assert data['smoke'] and data['runs'] == 1 and data['max_actions'] == 2
    assert (data['set'], data['seed'], data['tools']) == ('tuning', 0, list(TUNING.smoke_tools))
    assert data['goal'] == {'force': PIVOTING_PRESS_FORCE, 'lift_weight': LIFT_OFF_WEIGHT}
    assert data['perception'] == {'icp_start_noise': IcpParams.init_max_angle,
                                  'icp_min_axis_ratio': IcpParams.min_axis_ratio,
                                  'lost_imprint_cap': True,
                                  'goal_tolerance_deg': DEFAULT_TOLERANCE_DEG}
    assert_node_parameters(data['node_parameters'], 'pivoting')
    results = data['results']
    assert len(results) == 4  # 2 methods x (1 training + 1 unseen tool) x 1 run
    assert {(r['method'], r['split']) for r in results} == {
        (m, s) for m in ('membrane', 'jacobian') for s in ('train', 'unseen')}
    for result in results:
        assert 0.0 <= result['score_deg'] <= 180.0 and result['actions'] <= 2
    assert set(data['summary']) == {'membrane', 'jacobian'}
    assert (out / 'pivoting.png').stat().st_size > 10_000
    assert 'pivoting score (deg)' in done.stdout
    assert '4/4' in done.stderr  # the progress bar: runs done of runs planned
    assert 'how the runs ended' in done.stdout
    # per method the intervals, and membrane paired with jacobian run by run: two pairs are
    # too few for a verdict
    assert 'successes (Wilson) and mean score (bootstrap)' in done.stdout
    assert 'jacobian' in done.stdout.split('paired by trial')[1]
    assert '(2 pairs): too few pairs' in done.stdout
    assert {r['breakdown'] for r in results} <= set(PIVOTING_BREAKDOWN)
    assert sum(count for method in data['breakdown'].values() for split in method.values()
               for count in split.values()) == 4


@pytest.mark.slow
@pytest.mark.ros
def test_pivoting_runs_through_the_nodes_on_the_trials_it_runs_in_process(pivoting,
                                                                          pivoting_nodes):
    out, done = pivoting_nodes
    data = json.loads((out / 'results.json').read_text())
    assert data['through'] == 'nodes' and data['smoke']
    assert data['placement'] == dict(zip(('table_height', 'base_yaw_deg'),
                                         EXPERIMENT_PLACEMENT))
    [result] = data['results']
    twin = next(r for r in json.loads((pivoting[0] / 'results.json').read_text())['results']
                if r['method'] == 'jacobian' and r['tool'] == 'marker_20')
    assert (result['goal_deg'], result['start_deg']) == (twin['goal_deg'], twin['start_deg'])
    assert result['through'] == 'nodes' and 1 <= result['actions'] <= 2
    assert 0.0 <= result['score_deg'] <= 180.0 and result['breakdown'] in PIVOTING_BREAKDOWN
    # scored from the simulated cell's truth, which moved under the nodes' commands
    assert result['achieved_deg'] != pytest.approx(result['start_deg'], abs=0.1)
    for step in result['trace']:
        assert len(step['action']) == 4 and math.isfinite(step['true_before_deg'])
    assert 'pivoting score (deg)' in done.stdout


@pytest.mark.slow
@pytest.mark.ros
def test_drawing_runs_through_the_nodes_from_the_tip_it_starts_at_in_process(
        drawing, drawing_nodes):
    out, done = drawing_nodes
    data = json.loads((out / 'results.json').read_text())
    assert data['through'] == 'nodes'
    assert data['placement'] == dict(zip(('table_height', 'base_yaw_deg'),
                                         EXPERIMENT_PLACEMENT))
    assert_node_parameters(data['node_parameters'], 'drawing')
    [result] = data['results']
    twin = next(r for r in json.loads((drawing[0] / 'results.json').read_text())['results']
                if r['method'] == 'jacobian' and r['tool'] == 'marker_20')
    assert result['seed'] == twin['seed']
    # the line from the simulator's true tip, in the world the board lies in
    np.testing.assert_allclose(result['line'], twin['line'], atol=5e-4)
    assert result['through'] == 'nodes' and result['actions'] == 2
    assert result['error'] is None and result['breakdown'] in DRAWING_BREAKDOWN
    # the board camera's image shows the ink the nodes' commands drew
    assert result['coverage'] > 0.0 and 0.0 < result['score'] <= 1.0
    assert 'drawing score' in done.stdout


@pytest.mark.slow
@pytest.mark.parametrize('experiment', ['pivoting', 'drawing'])
def test_two_processes_give_the_results_of_one(experiment, pivoting, drawing, tmp_path):
    out, _ = {'pivoting': pivoting, 'drawing': drawing}[experiment]
    run('-m', f'bubble_experiments.{experiment}', '--smoke', '--jobs', '2', '--out', tmp_path)
    one = json.loads((out / 'results.json').read_text())['results']
    assert json.loads((tmp_path / 'results.json').read_text())['results'] == one


@pytest.mark.slow
def test_a_killed_experiment_resumes_from_the_runs_it_finished(pivoting, tmp_path):
    out, _ = pivoting
    command = [sys.executable, '-m', 'bubble_experiments.pivoting', '--smoke', '--out',
               tmp_path]
    journal = tmp_path / JOURNAL
    killed = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        # the settings line and one finished run
        while not (journal.exists() and len(journal.read_text().splitlines()) >= 2):
            assert killed.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        killed.kill()
        killed.wait()
    finished = len(journal.read_text().splitlines()) - 1
    assert not (tmp_path / 'results.json').exists()
    done = run(*command[1:])
    assert f'resuming, {finished} of 4 runs from {journal}' in done.stdout
    whole = json.loads((out / 'results.json').read_text())
    assert json.loads((tmp_path / 'results.json').read_text())['results'] == whole['results']
    assert not journal.exists()  # results.json holds every run


@pytest.mark.slow
def test_two_runs_of_an_experiment_compare_run_by_run(pivoting, drawing):
    out, _ = pivoting
    same = run('-m', 'bubble_experiments.compare', out, out / 'results.json')
    rows = [line for line in same.stdout.splitlines() if ' pairs ' in line]
    # two methods, each on a training and an unseen tool (and both): one pair per split
    assert len(rows) == 6 and all('new - old +0.000' in row for row in rows)
    assert all(row.endswith('too few pairs') for row in rows)
    assert 'lower is better' in same.stdout and 'not compared' not in same.stdout
    one = run('-m', 'bubble_experiments.compare', out, out, '--methods', 'jacobian')
    assert 'membrane' not in one.stdout and "(4 of the two's 8 runs are not compared" in one.stdout
    mixed = subprocess.run([sys.executable, '-m', 'bubble_experiments.compare', out,
                            drawing[0]], cwd=REPO, capture_output=True, text=True,
                           timeout=TIMEOUT_S)
    assert mixed.returncode != 0
    assert 'are not runs of one experiment (pivoting and drawing)' in mixed.stderr


@pytest.mark.slow
def test_an_experiment_evaluates_the_checkpoints_of_a_folder(pivoting, tmp_path):
    out, _ = pivoting
    shipped = json.loads((out / 'results.json').read_text())
    assert set(shipped['checkpoints']) == {'membrane', 'jacobian'}
    folder = tmp_path / 'models'
    folder.mkdir()
    missing = subprocess.run([sys.executable, '-m', 'bubble_experiments.pivoting', '--smoke',
                              '--checkpoints', folder], cwd=REPO, capture_output=True,
                             text=True, timeout=TIMEOUT_S)
    assert missing.returncode != 0
    assert f'no checkpoint {folder}/pivoting_membrane.pt' in missing.stderr
    for method in ('membrane', 'jacobian'):
        shutil.copy(shipped['checkpoints'][method]['path'], folder)
    run('-m', 'bubble_experiments.pivoting', '--smoke', '--checkpoints', folder,
        '--out', tmp_path / 'out')
    data = json.loads((tmp_path / 'out' / 'results.json').read_text())
    assert data['results'] == shipped['results']  # the same checkpoints, the same runs
    for method, record in data['checkpoints'].items():
        assert record['path'] == str(folder / f'pivoting_{method}.pt')
        assert record['sha256'] == shipped['checkpoints'][method]['sha256']


@pytest.mark.slow
def test_drawing_runs_at_smoke_size(drawing):
    out, done = drawing
    data = json.loads((out / 'results.json').read_text())
    assert data['args']['smoke'] == 'True' and data['args']['actions'] == '2'
    assert data['goal'] == {'force': DrawingGoal.force, 'lift_weight': LIFT_OFF_WEIGHT}
    assert data['perception'] == {'icp_start_noise': IcpParams.init_max_angle,
                                  'icp_min_axis_ratio': IcpParams.min_axis_ratio,
                                  'lost_imprint_cap': True,
                                  'goal_tolerance_deg': DEFAULT_TOLERANCE_DEG}
    assert_node_parameters(data['node_parameters'], 'drawing')
    results = data['results']
    assert len(results) == 4
    assert {(r['method'], r['split']) for r in results} == {
        (m, s) for m in ('membrane', 'jacobian') for s in ('train', 'unseen')}
    for result in results:
        assert 0.0 <= result['score'] <= 1.0 and 0.0 <= result['coverage'] <= 1.0
    assert set(data['score']) == {'membrane', 'jacobian'}
    assert (out / 'drawing.png').stat().st_size > 10_000
    assert 'coverage of the evaluation line' in done.stdout and '4/4' in done.stderr
    assert 'how the drawings ended' in done.stdout
    assert {r['breakdown'] for r in results} <= set(DRAWING_BREAKDOWN)


@pytest.mark.slow
def test_pivoting_cost_check_runs_at_smoke_size():
    done = run('-m', 'bubble_experiments.pivoting_cost_check', '--smoke')
    assert '12 random actions' in done.stdout and 'correlation' in done.stdout
    assert done.stdout.count('the ten best-ranked actions reach') == 2
    assert 'membrane: ' in done.stdout and 'gain k' in done.stdout
    jacobian = run('-m', 'bubble_experiments.pivoting_cost_check', '--smoke', '--method',
                   'jacobian', '--tool', 'spatula', '--icp-iterations', '5')
    assert 'jacobian: ' in jacobian.stdout and 'turn (from the start)' in jacobian.stdout
    readout = run('-m', 'bubble_experiments.pivoting_cost_check', '--smoke',
                  '--predicted-pose', 'readout', '--sources')
    assert 'membrane: ' in readout.stdout and 'lifting the grasp 2 mm or less' in readout.stdout
    # the sources' last row is the path the controller took: the same error as its rollout
    rollout = re.search(r'turn \(from the start\), RMS error ([\d.]+)', readout.stdout)
    source = re.search(r'readout of the predicted states +([\d.]+)', readout.stdout)
    # (each printed to 2 decimals: the same number may round either way of a last digit)
    assert rollout and source and abs(float(rollout[1]) - float(source[1])) <= 0.0101, \
        readout.stdout
    assert "ICP of the cell's next maps, wrench and grasp" in readout.stdout


@pytest.mark.slow
def test_tuning_sweeps_a_method_on_the_tuning_set_and_resumes(tuning):
    folder, done = tuning[0] / 'tuning_pivoting', tuning[1]
    tuned = json.loads((folder / 'tuned.json').read_text())
    assert tuned['set'] == 'tuning' and list(tuned['methods']) == ['jacobian']
    row = tuned['methods']['jacobian']
    assert list(row['scores']) == ['shared', 'sigma_fraction=0.05']
    assert row['best'] in row['scores'] and row['score'] == row['scores'][row['best']]
    for name in row['scores']:
        data = json.loads((folder / 'jacobian' / name / 'results.json').read_text())
        assert data['set'] == 'tuning' and {r['method'] for r in data['results']} == {
            'jacobian'}
    assert json.loads((folder / 'jacobian' / 'sigma_fraction=0.05' / 'results.json')
                      .read_text())['params']['sigma_fraction'] == 0.05
    assert done.stdout.count('tuning: ') == 2 and 'best setting' in done.stdout
    # a second run keeps what the first wrote: it reruns nothing
    again = run('-m', 'bubble_experiments.tuning', '--task', 'pivoting', '--smoke', '--out',
                folder)
    assert 'tuning: ' not in again.stdout
    assert json.loads((folder / 'tuned.json').read_text()) == tuned


@pytest.mark.slow
@pytest.mark.ros
def test_dynamics_collects_and_trains_at_smoke_size(tmp_path):
    done = run('-m', 'bubble_experiments.dynamics', '--smoke', '--out', tmp_path)
    for task in ('pivoting', 'drawing'):
        assert (tmp_path / 'train' / f'{task}_marker_15' / 'metadata.yaml').exists()
    # the readouts' bags start as B.1 says, the tool meeting the table at 45 degrees
    first = transitions_from_bag(tmp_path / 'readout' / 'pivoting_marker_15').subset(
        torch.tensor([0]))
    in_hand = tool_angle(pose6_to_matrix(first.tool_pose[0].numpy()))
    assert abs(math.degrees(abs(in_hand + float(first.grasp_pose[0, 3]))) - 45.0) < 5.0
    assert not (tmp_path / 'readout' / 'drawing_marker_15').exists()
    assert not (tmp_path / 'unseen').exists()
    report = json.loads((tmp_path / 'models' / 'report.json').read_text())
    for task in ('pivoting', 'drawing'):  # both train on the procedural tools too
        assert (tmp_path / 'procedural' / f'{task}_capsule_0' / 'metadata.yaml').exists()
        assert (tmp_path / 'held_out' / f'{task}_ellipsoid_0' / 'metadata.yaml').exists()
        assert 'held_out' in report['tasks'][task]['membrane']
    assert report['config']['dynamics_epochs'] == 1
    assert report['config']['autoencoder_epochs'] == 1
    for task in ('pivoting', 'drawing'):
        assert set(report['tasks'][task]) == {'membrane', 'linear', 'object_pose', 'fixed',
                                              'jacobian'}
        assert (tmp_path / 'models' / f'{task}_membrane.pt').exists()
    assert '90/90' in done.stderr  # collection: transitions done of planned
    assert 'more for the readouts' in done.stdout
    assert 'trained 10/10 models' in done.stderr


@pytest.mark.slow
@pytest.mark.ros
def test_soak_runs_at_smoke_size(tmp_path):
    done = run('-m', 'bubble_experiments.soak', '--smoke', '--out', tmp_path)
    report = json.loads((tmp_path / 'soak.json').read_text())
    assert len(report['windows']) == 4  # 20 s in 5 s windows
    assert all(report['windows'][-1]['alive'].values())
    assert report['bag']['messages'] > 0 and not report['bag']['recovered']
    assert 'memory: no process grew' in done.stdout and '4/4' in done.stderr


@pytest.mark.slow
@pytest.mark.ros
def test_demo_runs_at_smoke_size():
    done = run('-m', 'bubble_experiments.demo', '--smoke')
    assert '2 actions' in done.stdout and re.search(r'demo: step +\d+: action', done.stdout)
    assert 'final error' in done.stdout


@pytest.mark.slow
def test_results_are_written_from_existing_runs(tmp_path, benchmarks, pivoting, drawing,
                                                pivoting_nodes, drawing_nodes, held_out,
                                                tuning):
    docs = tmp_path / 'docs'
    # --smoke: the ablations, which are not given, run at their smallest; the last of each
    # task, with every change switched off, names every option of ABLATIONS
    run('benchmarks/results.py', '--smoke', '--benchmarks', benchmarks[0], '--pivoting',
        pivoting[0], '--drawing', drawing[0], '--pivoting-nodes', pivoting_nodes[0],
        '--drawing-nodes', drawing_nodes[0], '--pivoting-held-out', held_out['pivoting'][0],
        '--drawing-held-out', held_out['drawing'][0], '--tuning', tuning[0],
        '--ablations', tmp_path / 'ablations',
        '--ablation', 'pivoting_paper', '--ablation', 'drawing_paper_sigma_no_lift',
        '--out', tmp_path / 'runs', '--docs', docs)
    text = (docs / 'results.md').read_text()
    cpu = next(line.split(':', 1)[1].strip() for line in
               Path('/proc/cpuinfo').read_text().splitlines()
               if line.startswith('model name'))
    assert cpu in text and f'torch {torch.__version__}' in text
    commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO,
                            capture_output=True, text=True).stdout.strip()
    assert f'Commit {commit}' in text
    for heading in ('## Pivoting', '## Drawing', '## Benchmarks', '### perception'):
        assert heading in text
    # on the tuning set, a row in each experiment's table of intervals, its breakdown of how
    # runs ended, pivoting's table of predicted turns and drawing's of coverage; jacobian's
    # paired with membrane and through the nodes too; on the held-out set, jacobian's alone,
    # at the shared setting and at its best, beside its row of the tuning sweep
    assert text.count('### Tuning set (seed 0)') == 2
    assert text.count(f'### Held-out set (seed {HELD_OUT.seed}): ') == 2
    for method, rows in (('membrane', 6), ('jacobian', 24)):
        assert len(re.findall(rf'^\| {method} \|', text, re.MULTILINE)) == rows
    # one pair each (the smoke's jacobian and membrane on their training tool and seed, and
    # on the unseen one): a difference, no verdict
    assert len(re.findall(r'^\| jacobian \| 2 \| [-+][\d.]+ \[[-+][\d.]+, [-+][\d.]+\] \| '
                          r'too few pairs \|$', text, re.MULTILINE)) == 2, text
    assert 'How the runs ended' in text and 'How the drawings ended' in text
    assert 'Turn per action' in text
    # each through-nodes run beside its in-process twin
    assert re.search(r'^\| jacobian \| 1 \| [\d.]+ \| [\d.]+ \(\d successes\) \| '
                     r'[-+][\d.]+ \+- nan \| - \|$', text, re.MULTILINE), text
    assert re.search(r'^\| jacobian \| 1 \| [\d.]+ \| [\d.]+ \(1 drawn\) \| '
                     r'[-+][\d.]+ \+- nan \| - \|$', text, re.MULTILINE), text
    assert '`drawing_experiment --through nodes`' in text
    # the ablations' tables: each experiment's row, then the ablation's, labelled with the
    # settings each run recorded
    assert text.count('What each change') == 2
    defaults = ControllerParams()  # ours, which the last ablations switch off
    assert defaults.wrench_offset
    assert defaults.map_imprint_floor != ImprintParams.min_deformation
    assert defaults.icp_min_axis_ratio
    ours = (f'sigma {defaults.sigma_fraction:g}, '
            f'map imprint floor {defaults.map_imprint_floor * 1e3:g} mm, '
            f'ICP from the prior axis below a variance ratio of {defaults.icp_min_axis_ratio:g}')
    paper = (f'sigma {PAPER_SIGMA_FRACTION:g}, no wrench offset, '
             f'map imprint floor {ImprintParams.min_deformation * 1e3:g} mm, '
             'ICP always from the main axis, no width cap on a lost imprint')
    lifting, unlifted = f'lift-off penalty {LIFT_OFF_WEIGHT:g} / m^2', 'no lift-off penalty'
    # each row also names what it changes from the row above: pivoting's paper row changes
    # every setting, so that cell is its whole label too; drawing's keeps the goal force
    rows = [(ours, PIVOTING_PRESS_FORCE, lifting, 1), (paper, 0.0, unlifted, 2),
            (ours, DrawingGoal.force, lifting, 1), (paper, DrawingGoal.force, unlifted, 1)]
    for sampling, force, lift, count in rows:
        assert text.count(f'| {sampling}, goal force {force:g} N, {lift} |') == count, (
            sampling, force, lift)
    assert text.count('| nothing (the experiment above) |') == 2
    assert text.count(f'| {paper}, {unlifted} |') == 1  # drawing's change cell
    assert sorted(p.name for p in (tmp_path / 'ablations').iterdir()) == [
        'drawing_paper_sigma_no_lift', 'pivoting_paper']
    # the held-out set at each method's best setting on the tuning set: pivoting's sweep is
    # the fixture's, drawing's missing one is run; a method whose best is not the shared
    # setting reruns the held-out trials at it, the others keep their shared runs
    assert text.count("Each method's own best setting") == 2
    assert text.count(f'### Held-out set (seed {HELD_OUT.seed}), each method at its own best '
                      'setting on the tuning set') == 2
    for task in ('pivoting', 'drawing'):
        tuned = json.loads((tuning[0] / f'tuning_{task}' / 'tuned.json').read_text())
        best = tuned['methods']['jacobian']['best']
        folder = tmp_path / 'runs' / f'{task}_held_out_at_best'
        data = json.loads((folder / 'results.json').read_text())
        assert data['settings'] == {'jacobian': best} and data['set'] == 'held_out'
        source = held_out[task][0] if best == 'shared' else folder / 'jacobian'
        assert data['results'] == json.loads((source / 'results.json').read_text())['results']
        assert (folder / 'jacobian' / 'results.json').exists() == (best != 'shared')
        assert f'| jacobian | {best} |' in text
    for figure in ('results_pivoting.png', 'results_drawing.png',
                   'results_pivoting_held_out.png', 'results_drawing_held_out.png',
                   'results_pivoting_held_out_at_best.png',
                   'results_drawing_held_out_at_best.png'):
        assert f']({figure})' in text and (docs / figure).stat().st_size > 10_000


def test_every_command_has_a_smoke_run_here():
    # a new benchmark script or experiment driver is smoke-tested or this fails: a crash in
    # one that nothing runs would go unnoticed
    scripts = {p.name for p in (REPO / 'benchmarks').glob('*.py')} - {'timing.py'}
    run_by_all = set(re.findall(r"\('(\w+\.py)', (?:True|False)",
                                (REPO / 'benchmarks/all.py').read_text()))
    assert scripts == run_by_all | {'all.py', 'results.py'}
    package = REPO / 'src/bubble_experiments/bubble_experiments'
    drivers = {p.stem for p in package.glob('*.py') if 'def main(' in p.read_text()}
    tested = set(re.findall(r"'bubble_experiments\.(\w+)'", Path(__file__).read_text()))
    assert drivers == tested
