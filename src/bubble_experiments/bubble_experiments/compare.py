"""Two runs of an experiment on the same trials, compared method by method and run by run.

    compare_runs NEW OLD [--key score_deg|score|coverage|...] [--methods ...]

NEW and OLD: output folders (or their results.json) of the same experiment, e.g. the shipped
checkpoints against a folder of others (`--checkpoints DIR`), or one setting against
another. Per method both hold, and per split: the runs that pair (the same tool and seed:
report.runs_by_trial), each side's mean of `--key` (default the task's score: pivoting's
|goal - achieved| in degrees, lower is better; drawing's B.2 score, higher is better) and
NEW less OLD with its 95 % bootstrap interval (bubble_experiments.intervals), said to be
better or worse only where the interval excludes zero. Runs that do not pair are counted,
not compared.
"""

import argparse
import json
from pathlib import Path
import sys

from bubble_experiments.intervals import ahead
from bubble_experiments.report import paired, runs_by_trial, SPLIT_LABELS, splits_of
from bubble_experiments.tuning import SCORES

VERDICTS = {'ahead': 'better', 'behind': 'worse', 'tie': 'tie',
            'too few pairs': 'too few pairs'}


def task_of(results):
    """Return 'pivoting' or 'drawing' from the fields its runs hold; None if neither."""
    for task, (key, _) in SCORES.items():
        if results and all(key in r for r in results):
            return task
    return None


def load(path):
    """Return the results of an experiment's folder or results.json; exit with one line."""
    path = Path(path)
    path = path / 'results.json' if path.is_dir() else path
    try:
        return json.loads(path.read_text())['results']
    except (OSError, json.JSONDecodeError, KeyError) as error:
        sys.exit(f"error: {path} is not an experiment's results.json ({error})")


def comparison(new, old, key, higher_is_better, methods=None):
    """Return [(method, split, pairs, new mean, old mean, Interval, verdict)] of NEW less OLD.

    new, old: experiments' result lists; the runs of each method and split that pair by
    (tool, seed). 'all' rows join every split.
    """
    rows = []
    both = [m for m in dict.fromkeys(r['method'] for r in new)
            if any(r['method'] == m for r in old) and (methods is None or m in methods)]
    for method in both:
        splits = splits_of([r for r in new if r['method'] == method])
        for split in [*splits, 'all'] if len(splits) > 1 else splits:
            def of(results):
                return runs_by_trial([r for r in results if split in ('all', r['split'])],
                                     method, key)
            ours, theirs = of(new), of(old)
            common = set(ours) & set(theirs)
            difference = paired(ours, theirs)
            rows.append((method, split, len(common),
                         sum(ours[c] for c in common) / max(len(common), 1),
                         sum(theirs[c] for c in common) / max(len(common), 1),
                         difference, VERDICTS[ahead(difference, higher_is_better)]))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('new', type=Path, help='output folder (or results.json) compared')
    parser.add_argument('old', type=Path, help='output folder (or results.json) it is '
                        'compared against')
    parser.add_argument('--key', help="the runs' field compared (default: the task's score)")
    parser.add_argument('--higher-is-better', action=argparse.BooleanOptionalAction,
                        help="default: the task's score's")
    parser.add_argument('--methods', nargs='+', help='default: every method both hold')
    args = parser.parse_args(argv)
    new, old = load(args.new), load(args.old)
    task = task_of(new)
    if task is None or task != task_of(old):
        sys.exit(f'error: {args.new} and {args.old} are not runs of one experiment '
                 f'({task} and {task_of(old)})')
    key, higher = SCORES[task]
    key = args.key or key
    higher = higher if args.higher_is_better is None else args.higher_is_better
    if not all(key in r for r in new + old):
        sys.exit(f'error: not every run holds {key!r}')
    rows = comparison(new, old, key, higher, args.methods)
    if not rows:
        sys.exit('error: the two hold no method in common')
    print(f'{task}: {key} of {args.new} less {args.old}, paired by tool and seed '
          f'({"higher" if higher else "lower"} is better; mean [95 % bootstrap])')
    for method, split, pairs, ours, theirs, difference, verdict in rows:
        label = 'all tools' if split == 'all' else SPLIT_LABELS[split]
        print(f'{method:14s} {label:15s} {pairs:4d} pairs  new {ours:8.3f}  old {theirs:8.3f}'
              f'  new - old {difference.text(3, signed=True)}: {verdict}')
    compared = 2 * sum(pairs for _, split, pairs, *_ in rows if split != 'all')
    if compared < len(new) + len(old):
        print(f"({len(new) + len(old) - compared} of the two's {len(new) + len(old)} runs "
              'are not compared: another method, or no twin in the other)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
