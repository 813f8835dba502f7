"""Tune every method's sampling and cost settings on the tuning set, each with one budget.

    tuning_sweep --task pivoting|drawing [--methods ...] [--runs 2] [--confirm-runs N]
                 [--jobs 2] [--out data/tuning_<task>] [--smoke]

For every method but the pseudo-random policy (which samples no MPPI and weighs no cost), a
coordinate sweep around the shared setting (`shared_setting`: ControllerParams' and the
task goal's defaults, which every method runs at in the experiments): each of `GRID`'s
settings (MPPI's sampling noise, its temperature lambda, the lift-off penalty's weight) at
each of its values, the others at the shared ones. Every method gets the same settings and
the same runs, membrane included, so none is tuned harder than another. Each setting is one
run of the task's experiment on the tuning set (`--set tuning --methods <method> --runs
N`: the same trials for every setting and method) into `<out>/<method>/<setting>`; a
setting whose results.json exists is kept, and a stopped setting resumes from its
experiment's journal, so a stopped sweep resumes where it stopped.
Nothing here runs on the held-out set (bubble_experiments.evaluation_sets).

Then, per method, the best setting by mean score (pivoting: the lowest |goal - achieved|;
drawing: the highest B.2 score), ties to the shared one; written to `<out>/tuned.json`
({'task', 'runs', 'confirm_runs', 'methods': {method: {'best': setting name, 'options': the
experiment's options of it, 'score': its mean, 'shared_score': the shared setting's mean,
'scores': {setting: mean}}}}) and printed as a table.

`--confirm-runs N` adds a second stage on the tuning set: a method whose sweep best is not
the shared setting runs both at N runs per tool (`<out>/<method>/confirm_N/<setting>`), and
the best is kept only where it is ahead of the shared setting run by run (its paired
interval excludes zero, `intervals.ahead`); otherwise the shared setting is its best. The
entry's 'score' and 'shared_score' are then the confirming runs' means, and 'confirm'
holds the sweep's best, the paired difference [mean, low, high], its pairs and verdict.

`--smoke`: one method, the shared setting and one other, each at the experiment's smoke
size on one tool, into a fresh temporary folder (unless given --out); it checks the chain,
not which setting is best.
"""

import argparse
import dataclasses
import json
import math
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from bubble_experiments.evaluation_sets import TUNING
from bubble_experiments.intervals import ahead, Interval
from bubble_experiments.report import paired, runs_by_trial
from bubble_mppi.controller import ControllerParams
from bubble_mppi.costs import GOALS

METHODS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian')
# setting: (the experiments' option, its values); the shared value is among them
GRID = {'sigma_fraction': ('--sigma-fraction', (0.05, 0.1, 0.2, 0.3)),
        'lambda_': ('--lambda', (1e-5, 1e-4, 1e-3, 1e-2)),
        'lift_weight': ('--lift-weight', (0.0, 10.0, 100.0, 1000.0))}
# the score each task's experiment writes per run, and whether higher is better
SCORES = {'pivoting': ('score_deg', False), 'drawing': ('score', True)}
SHARED = 'shared'
# a results.json's tables of one entry per method, which `at_best` takes from each method's run
PER_METHOD_TABLES = ('summary', 'breakdown', 'turns')


def shared_setting(task):
    """Return {GRID setting: the value every method runs at in the experiments}."""
    params = ControllerParams()
    goal = {f.name: f.default for f in dataclasses.fields(GOALS[task])}
    return {'sigma_fraction': params.sigma_fraction, 'lambda_': params.lambda_,
            'lift_weight': goal['lift_weight']}


def sweep(task):
    """Return [(setting name, experiment options)]: the shared setting, then one change each."""
    shared = shared_setting(task)
    settings = [(SHARED, [])]
    for name, (option, values) in GRID.items():
        if shared[name] not in values:
            raise ValueError(f'the shared {name} {shared[name]:g} is not in GRID')
        settings += [(f'{name}={value:g}', [option, f'{value:g}']) for value in values
                     if value != shared[name]]
    return settings


def mean_score(folder, task, results=None):
    """Return the mean per-run score of an experiment's results.json in `folder`.

    results: its runs where already read.
    """
    key, _ = SCORES[task]
    if results is None:
        results = json.loads((folder / 'results.json').read_text())['results']
    return float(sum(r[key] for r in results) / len(results)) if results else math.nan


def best(scores, task):
    """Return the setting name of the best mean score ({name: mean}); ties go to the first."""
    _, higher = SCORES[task]
    finite = {name: s for name, s in scores.items() if math.isfinite(s)}
    if not finite:
        return SHARED
    sign = -1.0 if higher else 1.0
    return min(finite, key=lambda name: (sign * finite[name], list(scores).index(name)))


def at_best(shared, best_runs, settings):
    """Return an experiment's results.json data with each method at its own best setting.

    shared: the data of a run of every method at the shared setting; best_runs: {method:
    the data of its run at its best setting, over the same trials} for the methods whose
    best is not the shared one; settings: {method: its best setting's name}. Each method's
    results and its per-method tables (summary, breakdown, turns) come from its own run;
    the data's other fields are the shared run's, and 'settings' names each method's.
    """
    methods = list(dict.fromkeys(r['method'] for r in shared['results']))
    data = {**shared, 'results': [], 'settings': {m: settings.get(m, SHARED) for m in methods},
            **{key: {} for key in PER_METHOD_TABLES if key in shared}}
    for method in methods:
        source = best_runs.get(method, shared)
        data['results'] += [r for r in source['results'] if r['method'] == method]
        for key in PER_METHOD_TABLES:
            if key in data and method in source.get(key, {}):
                data[key][method] = source[key][method]
    return data


def run_setting(args, method, name, options, size, folder):
    """Run `method` at one setting on the tuning set into `folder`, unless it holds a run."""
    if (folder / 'results.json').exists():
        return
    command = [sys.executable, '-m', f'bubble_experiments.{args.task}', *size,
               '--set', 'tuning', '--methods', method, '--jobs', str(args.jobs),
               '--out', str(folder), *options]
    print('tuning: ' + ' '.join(command[2:]), flush=True)
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f'tuning: {method} at {name} failed (exit status '
                 f'{done.returncode}):\n{done.stderr[-2000:]}')


def confirmed(task, method, chosen, folders, runs, options):
    """Return the tuned.json entries of a method's sweep best checked against the shared one.

    folders: {setting name: its run at the confirming size}, the sweep's best and the
    shared setting over the same trials. The best is kept only where it is ahead of the
    shared setting run by run (`intervals.ahead`: the paired interval excludes zero);
    otherwise the shared setting is the best.
    """
    key, higher = SCORES[task]
    results = {name: json.loads((folder / 'results.json').read_text())['results']
               for name, folder in folders.items()}
    difference = paired(runs_by_trial(results[chosen], method, key),
                        runs_by_trial(results[SHARED], method, key))
    verdict = ahead(difference, higher)
    kept = chosen if verdict == 'ahead' else SHARED
    means = {name: mean_score(folder, task, results[name])
             for name, folder in folders.items()}
    return {'best': kept, 'options': options[kept], 'score': means[kept],
            'shared_score': means[SHARED],
            'confirm': {'runs': runs, 'setting': chosen, 'verdict': verdict,
                        'difference': [difference.estimate, difference.low, difference.high],
                        'pairs': difference.n}}


def confirm_interval(check):
    """Return the Interval of a tuned.json entry's 'confirm' (`confirmed`)."""
    return Interval(*check['difference'], check['pairs'])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--task', choices=sorted(SCORES), required=True)
    parser.add_argument('--methods', nargs='+', choices=METHODS,
                        help='default: every method but the pseudo-random policy (at --smoke: '
                             'jacobian)')
    parser.add_argument('--runs', type=int, default=2, help='runs per tool of each setting')
    parser.add_argument('--jobs', type=int, default=2,
                        help='processes each experiment splits its runs over')
    parser.add_argument('--out', type=Path, help='default data/tuning_<task>')
    parser.add_argument('--confirm-runs', type=int, default=0,
                        help="rerun each method's sweep best, where it is not the shared "
                        'setting, and the shared one at this many runs per tool; the best is '
                        'kept only where it is ahead there, by a paired interval excluding '
                        'zero (0: no second stage)')
    parser.add_argument('--smoke', action='store_true',
                        help='one method, two settings, at the smoke size')
    args = parser.parse_args(argv)
    if args.smoke:
        args.methods = args.methods or ['jacobian']
        args.out = args.out or Path(tempfile.mkdtemp(prefix=f'tuning_{args.task}_smoke_'))
    args.methods = args.methods or list(METHODS)
    out = args.out or Path('data') / f'tuning_{args.task}'
    settings = sweep(args.task)[:2] if args.smoke else sweep(args.task)
    # at smoke size one tool of the tuning set is enough to check the chain
    size = (['--smoke', '--tools', TUNING.smoke_tools[0]] if args.smoke
            else ['--runs', str(args.runs)])
    start, tuned = time.monotonic(), {}
    for method in args.methods:
        scores = {}
        for name, options in settings:
            folder = out / method / name
            run_setting(args, method, name, options, size, folder)
            scores[name] = mean_score(folder, args.task)
        chosen = best(scores, args.task)
        tuned[method] = {'best': chosen, 'options': dict(settings)[chosen],
                         'score': scores[chosen], 'shared_score': scores[SHARED],
                         'scores': scores}
        if args.confirm_runs and chosen != SHARED:
            confirm_size = size if args.smoke else ['--runs', str(args.confirm_runs)]
            folders = {name: out / method / f'confirm_{args.confirm_runs}' / name
                       for name in (chosen, SHARED)}
            for name, folder in folders.items():
                run_setting(args, method, name, dict(settings)[name], confirm_size, folder)
            tuned[method].update(confirmed(args.task, method, chosen, folders,
                                           args.confirm_runs, dict(settings)))
    out.mkdir(parents=True, exist_ok=True)
    (out / 'tuned.json').write_text(json.dumps(
        {'task': args.task, 'runs': 'smoke' if args.smoke else args.runs, 'set': 'tuning',
         'confirm_runs': args.confirm_runs, 'methods': tuned}, indent=2))
    better = 'higher' if SCORES[args.task][1] else 'lower'
    print(f'\n{args.task}: each method at its best setting on the tuning set ({better} is '
          'better)')
    print(f'{"method":14s} {"best setting":>22s} {"score":>8s} {"shared":>8s}')
    for method, row in tuned.items():
        check = row.get('confirm')
        note = (f"  (the sweep's {check['setting']} at {check['runs']} runs per tool, less "
                f'the shared: {confirm_interval(check).text(3, signed=True)}, '
                f"{check['verdict']})" if check else '')
        print(f'{method:14s} {row["best"]:>22s} {row["score"]:8.3f} {row["shared_score"]:8.3f}'
              + note)
    print(f'({time.monotonic() - start:.0f} s; tuned.json in {out})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
