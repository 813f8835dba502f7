"""The experiments' results table and figure (the paper's figure C.1 style), per method.

Each result is a dict with at least 'method', 'split' (one of `SPLITS`) and the score. The
tables and figure show the splits that the results hold: training and unseen tools on the
tuning set, held-out tools on the held-out set (bubble_experiments.evaluation_sets).
"""

import textwrap

from bubble_experiments.intervals import ahead, bootstrap_mean, paired_difference, wilson
from bubble_sim.tools import HELD_OUT_SPLIT
import numpy as np

SPLITS = ('train', 'unseen', HELD_OUT_SPLIT)
SPLIT_LABELS = {'train': 'training tools', 'unseen': 'unseen tools',
                HELD_OUT_SPLIT: 'held-out tools'}


def splits_of(results):
    """Return the splits (in `SPLITS`' order) that any of the results is of."""
    present = {r['split'] for r in results}
    return [s for s in SPLITS if s in present]


def table_splits(table):
    """Return the splits (in `SPLITS`' order) that any row of {method: {split: ...}} has."""
    return [s for s in SPLITS if any(s in row for row in table.values())]


def breakdown_splits(table):
    """Return the splits of a `breakdown` table {method: {category: {split: count}}}."""
    first = next(iter(table.values()))
    return [s for s in SPLITS if s in first[next(iter(first))]]


def summary(results, key='score_deg'):
    """Return {method: {split: (mean, std, n)}} of results[key]."""
    table = {}
    for method in dict.fromkeys(r['method'] for r in results):
        for split in SPLITS:
            scores = [r[key] for r in results if r['method'] == method and r['split'] == split]
            if scores:
                table.setdefault(method, {})[split] = (float(np.mean(scores)),
                                                       float(np.std(scores)), len(scores))
    return table


def interval_table(results, key, counted):
    """Return {method: {split: {'count': Interval, 'score': Interval}}} (intervals).

    'count': the share of runs for which `counted(result)` holds, with its Wilson interval;
    'score': the mean of results[key] with its bootstrap interval.
    """
    table = {}
    for method in dict.fromkeys(r['method'] for r in results):
        for split in splits_of(results):
            rows = [r for r in results if r['method'] == method and r['split'] == split]
            if rows:
                table.setdefault(method, {})[split] = {
                    'count': wilson(sum(map(counted, rows)), len(rows)),
                    'score': bootstrap_mean([r[key] for r in rows])}
    return table


def paired_table(results, key, higher_is_better, reference='membrane'):
    """Return {method: (Interval, verdict)}: `reference` less each other method, paired.

    Runs pair where their tool and seed are the same (the same trial from the same seed:
    bubble_mppi.evaluation.run_seed); the difference is the mean of reference's results[key]
    less the method's over the pairs, with its bootstrap interval, and the verdict is
    `intervals.ahead`'s ('ahead' only where the interval excludes zero). Empty without any
    run of `reference`.
    """
    ours = runs_by_trial(results, reference, key)
    table = {}
    for method in dict.fromkeys(r['method'] for r in results):
        if method == reference or not ours:
            continue
        difference = paired(ours, runs_by_trial(results, method, key))
        table[method] = (difference, ahead(difference, higher_is_better))
    return table


def runs_by_trial(results, method, key):
    """Return {(tool, seed): results[key]} of `method`'s runs: the key two runs pair by."""
    # runs written before pivoting recorded its seed pair by their trial
    return {(r['tool'], r.get('seed', (r.get('goal_deg'), r.get('start_deg')))): r[key]
            for r in results if r['method'] == method}


def paired(ours, theirs):
    """Return ours less theirs over the trials both hold (`runs_by_trial`'s), an Interval."""
    pairs = sorted(set(ours) & set(theirs))
    return paired_difference([ours[p] for p in pairs], [theirs[p] for p in pairs])


def print_intervals(results, key, counted, counted_label, higher_is_better, digits):
    """Print `interval_table` and `paired_table` of the results (95 % intervals)."""
    intervals = interval_table(results, key, counted)
    print(f'\n95 % intervals: {counted_label} (Wilson) and mean score (bootstrap)')
    for method, row in intervals.items():
        print(f'{method:14s}' + ''.join(
            f'  {SPLIT_LABELS[s]}: {c["count"].text(2)} {counted_label}, score '
            f'{c["score"].text(digits)}' for s, c in row.items()))
    paired = paired_table(results, key, higher_is_better)
    if paired:
        print('\nmembrane less each method, paired by trial (mean [95 % bootstrap])')
        for method, (difference, verdict) in paired.items():
            print(f'{method:14s}  {difference.text(digits, signed=True)}  '
                  f'({difference.n} pairs): {verdict}')


def print_table(table, title, fmt='{:6.1f} +- {:5.1f}'):
    """Print a summary table: one row per method, a column per split it holds."""
    splits = table_splits(table)
    print(f'\n{title}')
    print(f'{"method":14s}' + ''.join(f' {SPLIT_LABELS[s]:>18s}' for s in splits))
    for method, row in table.items():
        cells = [fmt.format(*row[s][:2]) if s in row else '-' for s in splits]
        print(f'{method:14s}' + ''.join(f' {c:>18s}' for c in cells))


def print_breakdown(table, title):
    """Print a `breakdown` table: per method, the runs that ended each way, split by split."""
    categories = list(next(iter(table.values())))
    splits = breakdown_splits(table)
    print(f'\n{title} ({" / ".join(SPLIT_LABELS[s] for s in splits)})')
    width = max(len(c) for c in categories) + 2
    print(f'{"method":14s}' + ''.join(f'{c:>{width}s}' for c in categories))
    for method, row in table.items():
        cells = ['/'.join(str(row[c][split]) for split in splits) for c in categories]
        print(f'{method:14s}' + ''.join(f'{cell:>{width}s}' for cell in cells))


def breakdown(results, categories):
    """Return {method: {category: {split: count}}} of the runs' `breakdown` entries.

    The splits are those the results are of (`splits_of`).
    """
    splits = splits_of(results)
    return {method: {category: {split: sum(r['method'] == method and r['split'] == split
                                           and r['breakdown'] == category for r in results)
                                for split in splits} for category in categories}
            for method in dict.fromkeys(r['method'] for r in results)}


def wrapped_deg(angle):
    """Return an angle difference (deg) in [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


def turn_gain(predicted, turn):
    """Return the least-squares k of turn = k predicted (arrays of turns); NaN if none."""
    predicted, turn = np.asarray(predicted, float), np.asarray(turn, float)
    squares = float(predicted @ predicted)
    return float(predicted @ turn) / squares if squares > 0 else float('nan')


def turns(results, least_deg=2.0):
    """Return {method: {split: turn stats}}: the predicted turn per action against the cell's.

    Per action kept in the grasp, of a method that predicts (a trace's 'predicted_deg'):
    the predicted turn is the prediction less the estimate it started from, the turn is
    the true angle's change. Stats: 'actions'; 'gain', the least-squares k of turn = k
    predicted turn over the actions predicted to turn at least `least_deg` (above 1: the
    model under-predicts how far the tool turns); 'rms_deg' of turn - predicted turn;
    'mean_predicted_deg' and 'mean_turn_deg' of their magnitudes.
    """
    table = {}
    for method in dict.fromkeys(r['method'] for r in results):
        for split in SPLITS:
            pairs = np.array([
                (wrapped_deg(step['predicted_deg'] - step['estimated_deg']),
                 wrapped_deg(step['true_deg'] - step['true_before_deg']))
                for r in results if r['method'] == method and r['split'] == split
                for step in r['trace']
                if step.get('predicted_deg') is not None and step.get('in_grasp')
                and np.isfinite(step['predicted_deg'])]).reshape(-1, 2)
            if not len(pairs):
                continue
            predicted, turn = pairs.T
            large = np.abs(predicted) >= least_deg
            table.setdefault(method, {})[split] = {
                'actions': len(pairs), 'gain': turn_gain(predicted[large], turn[large]),
                'rms_deg': float(np.sqrt(np.mean((turn - predicted) ** 2))),
                'mean_predicted_deg': float(np.mean(np.abs(predicted))),
                'mean_turn_deg': float(np.mean(np.abs(turn)))}
    return table


def print_turns(table, title):
    """Print a `turns` table: per method, split by split."""
    splits = table_splits(table)
    print(f'\n{title} ({" / ".join(SPLIT_LABELS[s] for s in splits)})')
    columns = {'actions': 'actions', 'gain': 'gain k', 'rms_deg': 'RMS error',
               'mean_predicted_deg': '|predicted|', 'mean_turn_deg': '|turn|'}
    print(f'{"method":14s}' + ''.join(f'{c:>16s}' for c in columns.values()))
    for method, row in table.items():
        cells = ['/'.join('-' if split not in row else
                          str(row[split][c]) if c == 'actions' else f'{row[split][c]:.2f}'
                          for split in splits) for c in columns]
        print(f'{method:14s}' + ''.join(f'{cell:>16s}' for cell in cells))


def figure(path, results, key='score_deg', ylabel='score', title=''):
    """Scores per method, the splits side by side, mean and std marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    methods = list(dict.fromkeys(r['method'] for r in results))
    splits = splits_of(results)
    width_in = 0.8 * len(splits) * len(methods) + 2
    fig, ax = plt.subplots(figsize=(width_in, 4))
    jitter = np.random.default_rng(0)
    for i, method in enumerate(methods):
        for k, split in enumerate(splits):
            scores = [r[key] for r in results if r['method'] == method and r['split'] == split]
            if not scores:
                continue
            x = len(splits) * i + k
            ax.scatter(np.full(len(scores), x) + jitter.uniform(-0.2, 0.2, len(scores)),
                       scores, s=12, color=f'C{SPLITS.index(split)}')
            mean, std = np.mean(scores), np.std(scores)
            ax.hlines([mean - std, mean, mean + std], x - 0.3, x + 0.3, color='k',
                      linewidth=[1, 2, 1])
    ax.set_xticks([len(splits) * i + (len(splits) - 1) / 2 for i in range(len(methods))],
                  methods)
    ax.set_ylabel(ylabel)
    ax.legend(handles=[Line2D([], [], marker='o', linestyle='', color=f'C{SPLITS.index(s)}',
                              label=SPLIT_LABELS[s]) for s in splits]
              + [Line2D([], [], color='k', label='mean +- std')], fontsize=8)
    # wrapped to the figure's width (about 9 characters an inch at this size)
    ax.set_title(textwrap.fill(title or f'{ylabel} per method', int(9 * width_in)),
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
