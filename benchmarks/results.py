"""`make results`: the benchmarks and the paper's two experiments, written to docs/results.md.

    .venv/bin/python benchmarks/results.py [--smoke] [--device cuda]
        [--pivoting DIR] [--drawing DIR] [--pivoting-held-out DIR] [--drawing-held-out DIR]
        [--no-held-out] [--tuning DIR] [--no-tuning] [--ablations DIR] [--ablation TASK_NAME ...]
        [--existing-ablations | --no-ablations]
        [--benchmarks JSON] [--out data] [--docs docs]

Runs benchmarks/all.py (`--json`), the pivoting experiment at `--pivoting-runs` (10, as
`make pivoting`) and the drawing experiment at `--drawing-runs` (5, as `make drawing`),
every method and tool of the tuning set, then both again on the held-out set (`--set
held_out`: bubble_experiments.evaluation_sets) into `<task>_held_out`, into --out;
`--smoke` runs each at its smallest instead (a check
that the chain works: its numbers mean nothing) into a temporary folder. An experiment's
existing output folder (`--pivoting data/pivoting`, `--drawing data/drawing`: its
results.json and figure) or a benchmark JSON of all.py is used as it is instead of a rerun;
the full experiments take 10 to 25 minutes each.

On the held-out set, every method is also run at its own best setting: the one the tuning
sweep (`make tuning`: bubble_experiments.tuning, the same budget for every method) found
best on the tuning set, read from `<--tuning>/tuning_<task>/tuned.json` (the sweep is run
where it is missing, at smoke size with `--smoke`). The methods whose best is not the
shared setting rerun the held-out trials at it into `<task>_held_out_at_best/<method>`,
and the section pairs membrane at its best with each baseline at its best.

The ablations, being what settings were chosen by, run on the tuning set only: they rerun
both experiments with our changes to the paper's controller switched
off one more at a time (`ABLATIONS`: the width cap on a lost imprint, the ICP start of
imprints with no main axis, the maps' imprint floor, the wrench offset, the sampling noise,
the lift-off penalty, the pivoting goal wrench's pressing force), into
`<task>_<name>` folders beside the experiments' (or of `--ablations DIR`, where those that
exist are used as they are), and table what each change does to every method;
`--ablation TASK_NAME` (repeated, e.g. pivoting_paper) takes only those.

Beside each in-process experiment, a subset of its runs goes through the cell's nodes over
DDS (`<task>_experiment --through nodes`: the simulated cell behind the bridges), the
membrane and jacobian methods, `--through-nodes-runs` (2) runs per tool, the same trials as
the first runs in process, into `pivoting_nodes` and `drawing_nodes` (`--pivoting-nodes
DIR`, `--drawing-nodes DIR`: existing ones; `--through-nodes-runs 0` leaves them out); its
table pairs each run with its in-process twin.

docs/results.md holds: the commit (`+dirty` when the tree had changes), the date, the CPU
model and core count, the torch version; every benchmark's output (absolute times on that
CPU, and ratios against each baseline measured in the same run); per experiment and
evaluation set the method x split table (the mean score with its 95 % bootstrap interval,
the successes with their Wilson interval: bubble_experiments.intervals), membrane less
each other method paired run by run with its interval, said to be ahead only where the
interval excludes zero, and the figure, copied into docs/; and the ablations' table.
"""

import argparse
import datetime
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile

from bubble_experiments.evaluation_sets import SETS
from bubble_experiments.intervals import MIN_PAIRS
from bubble_experiments.report import (breakdown_splits, figure, interval_table,
                                       paired_table, SPLIT_LABELS, summary, table_splits)
from bubble_experiments.tuning import at_best, confirm_interval, SHARED
from bubble_mppi.controller import PAPER_SIGMA_FRACTION
from bubble_perception.icp import IcpParams
from bubble_perception.imprint import ImprintParams
import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
# Our changes to the paper's controller, switched off one more at a time, the last kept
# first: {task: ((name, options), ...)}; the last pivoting row is the paper's cost and
# sampling (its goal wrench, which the paper leaves open, zero). Drawing's goal wrench
# pressed from the start.
_NO_CAP = ('--no-lost-imprint-cap',)
_MAIN_AXIS = (*_NO_CAP, '--icp-axis-ratio', '0')
_PAPER_FLOOR = (*_MAIN_AXIS, '--map-imprint-floor', f'{ImprintParams.min_deformation:g}')
_NO_OFFSET = (*_PAPER_FLOOR, '--no-wrench-offset')
_PAPER_SIGMA = (*_NO_OFFSET, '--sigma-fraction', str(PAPER_SIGMA_FRACTION))
ABLATIONS = {
    'pivoting': (('no_lost_imprint_cap', _NO_CAP),
                 ('main_axis_start', _MAIN_AXIS),
                 ('paper_map_floor', _PAPER_FLOOR),
                 ('no_wrench_offset', _NO_OFFSET),
                 ('paper_sigma', _PAPER_SIGMA),
                 ('paper_sigma_no_lift', (*_PAPER_SIGMA, '--lift-weight', '0')),
                 ('paper', (*_PAPER_SIGMA, '--lift-weight', '0', '--press-force', '0'))),
    'drawing': (('no_lost_imprint_cap', _NO_CAP),
                ('main_axis_start', _MAIN_AXIS),
                ('paper_map_floor', _PAPER_FLOOR),
                ('no_wrench_offset', _NO_OFFSET),
                ('paper_sigma', _PAPER_SIGMA),
                ('paper_sigma_no_lift', (*_PAPER_SIGMA, '--lift-weight', '0'))),
}


def run(command):
    """Run `command` (its output shown as it comes); exit with its status if it fails."""
    print('results: ' + ' '.join(str(c) for c in command), flush=True)
    status = subprocess.call([str(c) for c in command])
    if status != 0:
        sys.exit(f'results: failed with exit status {status}: {" ".join(map(str, command))}')


def git(*args):
    return subprocess.run(['git', '-C', str(REPO), *args], capture_output=True,
                          text=True).stdout.strip()


def stamp():
    """Return {commit, date, cpu, cores, torch} of this machine and checkout."""
    commit = git('rev-parse', '--short', 'HEAD') or 'unknown'
    if git('status', '--porcelain', '--untracked-files=no'):
        commit += '+dirty'
    cpu = 'unknown'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import torch
    return {'commit': commit,
            'date': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'),
            'cpu': cpu, 'cores': os.cpu_count(), 'torch': torch.__version__}


def shown(path):
    """Return `path` relative to the repository when it lies inside it."""
    path = Path(path).resolve()
    return path.relative_to(REPO) if path.is_relative_to(REPO) else path


SET_HEADINGS = {'tuning': 'Tuning set', 'held_out': 'Held-out set'}


def set_heading(data, qualifier=None):
    """Return the '### ...' line that names a results.json's evaluation set and seed.

    qualifier: said of the runs after the seed instead of the set's purpose.
    """
    name = data.get('set', 'tuning')  # runs from before the sets existed ran the tuning set
    seed = data.get('seed', data.get('args', {}).get('seed'))
    if qualifier:
        return f'### {SET_HEADINGS[name]} (seed {seed}), {qualifier}'
    return f'### {SET_HEADINGS[name]} (seed {seed}): {SETS[name].purpose}'


def interval_table_lines(table, score_label, count_label, digits, count_interval=True):
    """Return a table of `report.interval_table`'s {method: {split: intervals}}.

    Per split, a column of the mean score with its interval and one of the count ('k / n',
    with its Wilson interval where `count_interval`); '-' where a method has no run there.
    """
    splits = table_splits(table)
    header = ' | '.join(f'{score_label}, {SPLIT_LABELS[s]} | {count_label}, {SPLIT_LABELS[s]}'
                        for s in splits)
    lines = [f'| method | {header} |', '|---|' + '---|---|' * len(splits)]
    for method, row in table.items():
        cells = []
        for split in splits:
            if split not in row:
                cells += ['-', '-']
                continue
            count = row[split]['count']
            counted = f'{round(count.estimate * count.n)} / {count.n}'
            cells += [row[split]['score'].text(digits),
                      f'{counted} ({count.text(2)})' if count_interval else counted]
        lines.append(f'| {method} | ' + ' | '.join(cells) + ' |')
    return lines


def interval_lines(task, results):
    """Return the table of each method's score and count per split, with 95 % intervals.

    The score's mean with its bootstrap interval, the runs that ended as `SCORING[task]`
    counts with their Wilson interval (bubble_experiments.intervals).
    """
    scoring = SCORING[task]
    ending, counted = scoring['counted']
    table = interval_table(results, scoring['score'], lambda r: r['breakdown'] == ending)
    return interval_table_lines(table, 'score', counted, scoring['digits'])


def paired_lines(task, results):
    """Return the table of membrane less each method over the same trials, with verdicts."""
    scoring = SCORING[task]
    paired = paired_table(results, scoring['score'], scoring['higher_is_better'])
    if not paired:
        return []
    better = 'higher' if scoring['higher_is_better'] else 'lower'
    lines = ['', f'Membrane less each method, run by run on the same trials (same tool, same '
             f'seed; {better} scores are better): the mean difference with its 95 % bootstrap '
             "interval; 'ahead' or 'behind' only where the interval excludes zero, and of "
             f'{MIN_PAIRS} pairs or more.', '',
             '| method | pairs | membrane less method | membrane is |', '|---|---|---|---|']
    for method, (difference, verdict) in paired.items():
        lines.append(f'| {method} | {difference.n} | '
                     f'{difference.text(scoring["digits"], signed=True)} | {verdict} |')
    return lines


def experiment_lines(task, folder, docs, figure_name, heading=None):
    """Return an experiment's section for one evaluation set: its size, tables and figure.

    heading: the section's '### ...' line (default: the set's, `set_heading`).
    """
    data = json.loads((folder / 'results.json').read_text())
    results = data['results']
    runs = data.get('runs', data.get('args', {}).get('runs'))
    tools = ', '.join(dict.fromkeys(r['tool'] for r in results))
    size = (f'{runs} run(s) per tool and method, tools {tools}, MPPI N = '
            f'{data["params"]["num_samples"]}' + (' (smoke size)' if data.get('smoke') or
                                                  data.get('args', {}).get('smoke') == 'True'
                                                  else ''))
    lines = ['', heading or set_heading(data), '', f'From `{shown(folder)}`: {size}.', '']
    lines += interval_lines(task, results)
    lines += paired_lines(task, results)
    if task == 'pivoting':
        lines += breakdown_lines(data, 'How the runs ended')
        lines += turn_lines(data)
    else:
        coverage = interval_table(results, 'coverage', lambda r: bool(r['in_grasp']))
        lines += ['', 'Coverage of the evaluation line (mean, 95 % bootstrap interval), and '
                  'drawings whose tool was still in the grasp at the end:', '']
        lines += interval_table_lines(coverage, 'coverage', 'in grasp', 2,
                                      count_interval=False)
        lines += breakdown_lines(data, 'How the drawings ended (lift-off: the nib off the '
                                 'board after more than 2 actions)')
    lines += figure_lines(folder / f'{task}.png', docs, figure_name,
                          f'{task} score per method')
    return lines


TASK_HEADINGS = {
    'pivoting': ['## Pivoting (appendix B.3)', '', 'Score: |goal - achieved| of the true final '
                 'tool angle (deg, lower is better); success: within 4 degrees of the goal.'],
    'drawing': ['## Drawing (appendix B.2)', '', 'Score: the share of the drawn pixels on the '
                'evaluation line, |D_meas AND D_goal| / |D_meas| (higher is better); coverage: '
                'the share of the line drawn. B.2 defines no success; drawn: the tool still in '
                'the grasp, the nib on the board, something drawn.'],
}


NODES_METHODS = ('membrane', 'jacobian')
# how each experiment is scored and its through-nodes runs pair with their in-process twins:
# the fields that name the same trial, the score (its decimals, and whether higher is
# better), and the ending counted beside it
SCORING = {
    'pivoting': {'trial': ('tool', 'goal_deg', 'start_deg'), 'score': 'score_deg',
                 'digits': 1, 'counted': ('success', 'successes'), 'higher_is_better': False,
                 'ends': "only the controller's own goal hold ends a run; each is scored "
                         "where B.3's stop by the truth would have ended it, as in process"},
    'drawing': {'trial': ('tool', 'seed'), 'score': 'score', 'digits': 2,
                'counted': ('drawn', 'drawn'), 'higher_is_better': True,
                'ends': 'the line starts at the true tip before the first command and the '
                        "board camera's last image is scored, as in process"},
}


def paired_scores(task, process, nodes):
    """Return {method: [(in-process score, through-nodes score)]} of the same trials.

    Runs pair by method and `SCORING[task]`'s trial fields; `process` and `nodes` are the
    experiments' result lists.
    """
    fields, score = ('method', *SCORING[task]['trial']), SCORING[task]['score']
    twins = {tuple(r[f] for f in fields): r for r in process}
    pairs = {}
    for result in nodes:
        twin = twins.get(tuple(result[f] for f in fields))
        if twin is not None:
            pairs.setdefault(result['method'], []).append((twin[score], result[score]))
    return pairs


def through_nodes_lines(task, process_folder, nodes_folder):
    """Return the table of an experiment's through-nodes runs against their in-process twins.

    Per method: the pairs, each path's mean score, the through-nodes runs that ended as
    `SCORING[task]` counts, and the mean paired difference (nodes less process) with its
    standard error; they agree where the mean difference is within two standard errors
    (with one pair, or none: not judged).
    """
    pairing = SCORING[task]
    process = json.loads((process_folder / 'results.json').read_text())['results']
    data = json.loads((nodes_folder / 'results.json').read_text())
    pairs = paired_scores(task, process, data['results'])
    lines = ['', f'Through the nodes (from `{shown(nodes_folder)}`): the same trials run '
             "through the cell's nodes over DDS, the simulated cell behind the bridges "
             f'(`{task}_experiment --through nodes`), against their in-process twins above. '
             f'Through the nodes {pairing["ends"]}.', '',
             '| method | pairs | score in process | score through nodes | nodes - process '
             '(mean +- s.e.) | agree |', '|---|---|---|---|---|---|']
    ending, counted = pairing['counted']
    ended = {m: sum(r['breakdown'] == ending for r in data['results'] if r['method'] == m)
             for m in pairs}
    digits = pairing['digits']
    for method, rows in pairs.items():
        ours, theirs = np.array(rows).T
        difference = theirs - ours
        error = difference.std(ddof=1) / math.sqrt(len(rows)) if len(rows) > 1 else math.nan
        agree = ('-' if not math.isfinite(error) else
                 'yes' if abs(difference.mean()) <= 2 * error else 'no')
        lines.append(f'| {method} | {len(rows)} | {ours.mean():.{digits}f} | '
                     f'{theirs.mean():.{digits}f} ({ended[method]} {counted}) | '
                     f'{difference.mean():+.{digits}f} +- {error:.{digits}f} | {agree} |')
    if not pairs:
        lines.append('| (no runs pair with the in-process ones) | | | | | |')
    return lines + ['']


def breakdown_lines(data, title):
    """Return a table of how many runs of each method ended each way, split by split.

    The categories in the experiment's order (its results.json's `breakdown`).
    """
    if 'breakdown' not in data:
        return []  # runs written before the experiments recorded it
    table = data['breakdown']
    categories = list(next(iter(table.values())))
    splits = breakdown_splits(table)
    lines = ['', f'{title} ({" / ".join(SPLIT_LABELS[s] for s in splits)}):', '',
             '| method | ' + ' | '.join(categories) + ' |',
             '|---|' + '---|' * len(categories)]
    for method, row in table.items():
        cells = [' / '.join(str(row[c][split]) for split in splits) for c in categories]
        lines.append(f'| {method} | ' + ' | '.join(cells) + ' |')
    return lines


def turn_lines(data):
    """Return the table of predicted against true turns per action (report.turns)."""
    if not data.get('turns'):
        return []  # runs written before the experiment recorded predictions
    splits = table_splits(data['turns'])
    lines = ['', f'Turn per action ({" / ".join(SPLIT_LABELS[s] for s in splits)}): the '
             "model's predicted turn "
             '(its predicted angle less the estimate it started from) against the true one; '
             'the gain k fits turn = k predicted turn over the actions predicted to turn 2 '
             'degrees or more (above 1: the model under-predicts how far the tool turns).', '',
             '| method | actions | gain k | RMS error (deg) | mean predicted turn (deg) | '
             'mean true turn (deg) |', '|---|---|---|---|---|---|']
    for method, row in data['turns'].items():
        cells = [' / '.join('-' if split not in row else str(row[split][key]) if key == 'actions'
                            else f'{row[split][key]:.2f}' for split in splits)
                 for key in ('actions', 'gain', 'rms_deg', 'mean_predicted_deg',
                             'mean_turn_deg')]
        lines.append(f'| {method} | ' + ' | '.join(cells) + ' |')
    return lines


def settings_label(data):
    """Return a row label from a results.json's sampling and goal settings."""
    sigma = f'sigma {data["params"]["sigma_fraction"]:g}'
    iterations = data['params'].get('iterations', 1)
    if iterations != 1:
        sigma += f', {iterations} MPPI iterations'
    if data['params'].get('predicted_pose', 'icp') != 'icp':
        sigma += f', predicted pose by {data["params"]["predicted_pose"]}'
    if not data['params'].get('wrench_offset', False):
        sigma += ', no wrench offset'
    # runs from before these settings existed had the paper's values
    floor = data['params'].get('map_imprint_floor', ImprintParams.min_deformation)
    sigma += f', map imprint floor {floor * 1e3:g} mm'
    if data['params'].get('width_nominal', 'middle') != 'middle':
        sigma += f', nominal width at the {data["params"]["width_nominal"]}'
    noise = data.get('perception', {}).get('icp_start_noise', IcpParams.init_max_angle)
    if noise != IcpParams.init_max_angle:
        sigma += f', live ICP start within {math.degrees(noise):g} deg'
    # runs from before the ratio existed started every fit at the main axis (A.3)
    ratio = data.get('perception', {}).get('icp_min_axis_ratio', 0.0)
    sigma += (f', ICP from the prior axis below a variance ratio of {ratio:g}' if ratio
              else ', ICP always from the main axis')
    # runs from before the cap existed sampled the whole band without a pose too
    if not data.get('perception', {}).get('lost_imprint_cap', False):
        sigma += ', no width cap on a lost imprint'
    goal = data.get('goal')
    if goal is None:
        return f'{sigma}, goal settings not recorded'
    lift = (f'lift-off penalty {goal["lift_weight"]:g} / m^2' if goal['lift_weight']
            else 'no lift-off penalty')
    return f'{sigma}, goal force {goal["force"]:g} N, {lift}'


def ablation_lines(task, folders):
    """Return the table of each method's results in the experiment and its ablations.

    folders: the experiment's output folder first, then its ablations' (missing ones are
    left out). Pivoting cells: successes and mean score, training / unseen tools;
    drawing cells: mean coverage and drawings with the nib lifted, training / unseen.
    """
    rows = [json.loads((f / 'results.json').read_text()) for f in folders
            if (f / 'results.json').exists()]
    if len(rows) < 2:
        return []
    methods = list(dict.fromkeys(r['method'] for r in rows[0]['results']))
    if task == 'pivoting':
        what = 'successes training / unseen (mean score, deg)'
    else:
        what = 'coverage training / unseen (drawings with the nib lifted)'
    lines = [f"What each change to the paper's controller does ({what}; the first row is "
             'the experiment above, each next one the same runs with one more change switched '
             'off, named by the settings it changes):', '',
             '| change from the row above | ' + ' | '.join(methods) + ' | settings |',
             '|---|' + '---|' * (len(methods) + 1)]
    previous = None
    for data in rows:
        label = settings_label(data)
        ended = data['breakdown']
        if task == 'pivoting':
            table, fmt, count = summary(data['results']), '{:.1f}', 'success'
        else:
            table, fmt, count = summary(data['results'], 'coverage'), '{:.2f}', 'lift-off'
        cells, splits = [], breakdown_splits(ended)
        for method in methods:
            means = ' / '.join(fmt.format(table[method][s][0]) if s in table[method] else '-'
                               for s in splits)
            counts = ' / '.join(str(ended[method][count][s]) for s in splits)
            cells.append(f'{counts} ({means})' if task == 'pivoting' else f'{means} ({counts})')
        lines.append(f'| {label_change(previous, label)} | ' + ' | '.join(cells)
                     + f' | {label} |')
        previous = label
    return lines + ['']


def label_change(previous, label):
    """Return the settings of `label` (settings_label) that `previous` does not have."""
    if previous is None:
        return 'nothing (the experiment above)'
    was = set(previous.split(', '))
    return ', '.join(part for part in label.split(', ') if part not in was) or 'nothing'


def figure_lines(source, docs, name, alt):
    if not source.exists():
        return ['', f'(no figure: {source} is missing)', '']
    shutil.copyfile(source, docs / name)
    return ['', f'![{alt}]({name})', '']


def benchmark_section(path, info):
    data = json.loads(path.read_text())
    lines = ['## Benchmarks', '',
             f'From `benchmarks/all.py` on {data["device"]}'
             + (' at smoke size (the numbers mean nothing)' if data['smoke'] else '')
             + f'; absolute times on {info["cpu"]} ({info["cores"]} cores). Ratios (`x ours`, '
             '`x fast`, `vs paper`) are against the baseline measured in the same run.', '']
    for bench in data['benchmarks']:
        lines += [f'### {bench["name"]}', '', '```']
        lines += bench.get('output') or bench['rows']
        if bench['status'] != 0:
            lines += [f'FAILED (exit status {bench["status"]})', *bench['errors']]
        lines += ['```', '']
    return lines


def held_out_at_best(task, tuned, shared_folder, folder, size, jobs):
    """Run the held-out set at each method's own best setting; return `folder`.

    tuned: a tuning sweep's tuned.json data. Each method whose best setting on the tuning
    set is not the shared one runs the held-out trials of `shared_folder`'s run (the same
    tools, runs and seed) at that setting into `folder/<method>` (kept where it exists);
    the others keep their shared runs. `folder/results.json` and its figure join them
    (tuning.at_best).
    """
    shared = json.loads((shared_folder / 'results.json').read_text())
    methods = dict.fromkeys(r['method'] for r in shared['results'])
    best_runs, settings = {}, {}
    for method, row in tuned['methods'].items():
        if method not in methods or row['best'] == SHARED:
            continue
        run_folder = folder / method
        if not (run_folder / 'results.json').exists():
            run_experiment(task, [*size, '--set', 'held_out', '--tools', *shared['tools'],
                                  '--methods', method, *row['options']], jobs, run_folder)
        best_runs[method] = json.loads((run_folder / 'results.json').read_text())
        settings[method] = row['best']
    data = at_best(shared, best_runs, settings)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / 'results.json').write_text(json.dumps(data, indent=2))
    figure(folder / f'{task}.png', data['results'], SCORING[task]['score'],
           f'{task} score, each method at its best setting')
    return folder


def tuning_lines(task, folder):
    """Return the table of a tuning sweep's best setting per method against the shared one."""
    tuned = json.loads((folder / 'tuned.json').read_text())
    better = 'higher' if SCORING[task]['higher_is_better'] else 'lower'
    digits = SCORING[task]['digits']
    rows = next(iter(tuned['methods'].values()), {'scores': {}})
    runs = ('smoke-size runs' if tuned['runs'] == 'smoke'
            else f'{tuned["runs"]} run(s) per tool')
    confirm = tuned.get('confirm_runs', 0)
    second = (f'; a best that is not the shared setting is rerun with the shared one at '
              f'{confirm} runs per tool and kept only where it is ahead run by run there'
              if confirm else '')
    lines = ['', f"Each method's own best setting, from the tuning sweep on the tuning set "
             f'(`tuning_sweep --task {task}`, `{shown(folder)}`: the same {len(rows["scores"])} '
             f'settings and {runs} of each for every method; the best by mean score, {better} '
             f'is better{second}):', '',
             '| method | best setting | mean score at it | at the shared setting | '
             "the sweep's best less the shared, confirming runs |", '|---|---|---|---|---|']
    for method, row in tuned['methods'].items():
        check = row.get('confirm')
        checked = (f'{check["setting"]}: {confirm_interval(check).text(digits, signed=True)}'
                   f' ({check["pairs"]} pairs), {check["verdict"]}' if check else '-')
        lines.append(f'| {method} | {row["best"]} | {row["score"]:.{digits}f} | '
                     f'{row["shared_score"]:.{digits}f} | {checked} |')
    return lines


def run_experiment(task, options, jobs, folder):
    """Run one experiment (`bubble_experiments.<task>` with these options) into `folder`."""
    run([sys.executable, '-m', f'bubble_experiments.{task}', *options, '--jobs', jobs,
         '--out', folder])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--smoke', action='store_true',
                        help='every benchmark and experiment at its smallest')
    parser.add_argument('--device', default='auto',
                        help='torch device of the benchmarks (default auto: CUDA where '
                        'available)')
    parser.add_argument('--pivoting-runs', type=int, default=10, help='runs per tool')
    parser.add_argument('--drawing-runs', type=int, default=5, help='runs per tool')
    parser.add_argument('--jobs', type=int, default=2,
                        help='processes the experiments split their runs over')
    parser.add_argument('--pivoting', type=Path, help='existing pivoting output folder')
    parser.add_argument('--drawing', type=Path, help='existing drawing output folder')
    parser.add_argument('--pivoting-held-out', type=Path,
                        help='existing output folder of pivoting on the held-out set')
    parser.add_argument('--drawing-held-out', type=Path,
                        help='existing output folder of drawing on the held-out set')
    parser.add_argument('--no-held-out', action='store_true',
                        help='leave the held-out set out')
    parser.add_argument('--tuning', type=Path,
                        help='folder of the tuning sweeps, tuning_<task>/tuned.json (default: '
                        '--out); a missing sweep is run (`make tuning`)')
    parser.add_argument('--no-tuning', action='store_true',
                        help="leave out the held-out set at each method's best setting")
    parser.add_argument('--ablations', type=Path,
                        help='folder of existing ablation runs (<task>_<name>; default: '
                        "beside the experiments')")
    which = parser.add_mutually_exclusive_group()
    which.add_argument('--no-ablations', action='store_true', help='leave the ablations out')
    parser.add_argument('--ablation', action='append', metavar='TASK_NAME',
                        choices=[f'{task}_{name}' for task, rows in ABLATIONS.items()
                                 for name, _ in rows],
                        help='only this ablation, <task>_<name> of ABLATIONS (repeat for more; '
                        'default: all)')
    which.add_argument('--existing-ablations', action='store_true',
                       help='table the ablation runs that exist, run none of the missing')
    parser.add_argument('--through-nodes-runs', type=int, default=2,
                        help='runs per tool of each experiment through the nodes (0: none)')
    parser.add_argument('--pivoting-nodes', type=Path,
                        help='existing output folder of pivoting --through nodes')
    parser.add_argument('--drawing-nodes', type=Path,
                        help='existing output folder of drawing --through nodes')
    parser.add_argument('--benchmarks', type=Path, help='existing JSON of benchmarks/all.py')
    parser.add_argument('--out', type=Path,
                        help='folder of the runs (default: data, or a temporary one with '
                        '--smoke)')
    parser.add_argument('--docs', type=Path, default=REPO / 'docs',
                        help='where results.md and its figures go')
    args = parser.parse_args(argv)
    info = stamp()  # before anything is written: the tree as it was run
    out = args.out or (Path(tempfile.mkdtemp(prefix='results_smoke_')) if args.smoke
                       else REPO / 'data')
    out.mkdir(parents=True, exist_ok=True)
    size = ['--smoke'] if args.smoke else []
    bench = args.benchmarks
    if bench is None:
        bench = out / 'benchmarks.json'
        # a failing benchmark fails `results` after its table is written below
        status = subprocess.call([sys.executable, str(HERE / 'all.py'), *size, '--device',
                                  args.device, '--json', str(bench)])
        if not bench.exists():
            sys.exit(f'results: benchmarks/all.py failed (exit status {status})')
    folders = {}
    for task, given, runs in (('pivoting', args.pivoting, args.pivoting_runs),
                              ('drawing', args.drawing, args.drawing_runs)):
        sized = ['--smoke'] if args.smoke else ['--runs', runs]
        folders[task] = [given or out / task]
        if given is None:
            run_experiment(task, sized, args.jobs, folders[task][0])
        if args.no_ablations:
            continue
        root = args.ablations or folders[task][0].parent
        for name, options in ABLATIONS[task]:
            folder = root / f'{task}_{name}'
            if args.ablation and folder.name not in args.ablation:
                continue
            if not (folder / 'results.json').exists() and not args.existing_ablations:
                run_experiment(task, [*sized, *options], args.jobs, folder)
            folders[task].append(folder)
    held_out = {'pivoting': args.pivoting_held_out, 'drawing': args.drawing_held_out}
    for task, runs in (('pivoting', args.pivoting_runs), ('drawing', args.drawing_runs)):
        if held_out[task] is None and not args.no_held_out:
            held_out[task] = out / f'{task}_held_out'
            sized = ['--smoke'] if args.smoke else ['--runs', runs]
            run_experiment(task, [*sized, '--set', 'held_out'], args.jobs, held_out[task])
    tuning, best = {}, {}
    for task in held_out if not args.no_tuning else ():
        if held_out[task] is None:
            continue
        tuning[task] = (args.tuning or out) / f'tuning_{task}'
        if not (tuning[task] / 'tuned.json').exists():
            run([sys.executable, '-m', 'bubble_experiments.tuning', '--task', task, *size,
                 '--jobs', args.jobs, '--out', tuning[task]])
        tuned = json.loads((tuning[task] / 'tuned.json').read_text())
        sized = size or ['--runs', {'pivoting': args.pivoting_runs,
                                    'drawing': args.drawing_runs}[task]]
        best[task] = held_out_at_best(task, tuned, held_out[task],
                                      out / f'{task}_held_out_at_best', sized, args.jobs)
    nodes = {'pivoting': args.pivoting_nodes, 'drawing': args.drawing_nodes}
    for task, folder in nodes.items():
        if folder is None and args.through_nodes_runs > 0:
            nodes[task] = out / f'{task}_nodes'
            sized = ['--smoke'] if args.smoke else ['--runs', args.through_nodes_runs]
            run([sys.executable, '-m', f'bubble_experiments.{task}', *sized, '--through',
                 'nodes', '--methods', *NODES_METHODS, '--out', nodes[task]])
    args.docs.mkdir(parents=True, exist_ok=True)
    lines = ['# Results', '',
             f'Commit {info["commit"]}, {info["date"]}, {info["cpu"]} ({info["cores"]} '
             f'cores), torch {info["torch"]}. Written by `make results` '
             '(benchmarks/results.py); same seed, same experiment numbers.', '']
    for task in ('pivoting', 'drawing'):
        lines += TASK_HEADINGS[task]
        lines += experiment_lines(task, folders[task][0], args.docs, f'results_{task}.png')
        if nodes[task] is not None:
            lines += through_nodes_lines(task, folders[task][0], nodes[task])
        lines += ablation_lines(task, folders[task])
        if held_out[task] is not None:
            lines += experiment_lines(task, held_out[task], args.docs,
                                      f'results_{task}_held_out.png')
        if task in best:
            lines += tuning_lines(task, tuning[task])
            heading = set_heading(json.loads((best[task] / 'results.json').read_text()),
                                  'each method at its own best setting on the tuning set')
            lines += experiment_lines(task, best[task], args.docs,
                                      f'results_{task}_held_out_at_best.png', heading)
        if held_out[task] is not None:
            lines += ['']
    lines += benchmark_section(bench, info)
    (args.docs / 'results.md').write_text('\n'.join(lines).rstrip() + '\n')
    print(f'results: wrote {args.docs / "results.md"}')
    failed = [b['name'] for b in json.loads(bench.read_text())['benchmarks']
              if b['status'] != 0]
    if failed:
        print(f'results: benchmarks failed: {", ".join(failed)}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
