"""The experiments' results table and figure (the paper's figure C.1 style), per method.

Each result is a dict with at least 'method', 'split' ('train' or 'unseen') and the score.
"""

import textwrap

import numpy as np

SPLITS = ('train', 'unseen')
SPLIT_LABELS = {'train': 'training tools', 'unseen': 'unseen tools'}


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


def print_table(table, title, fmt='{:6.1f} +- {:5.1f}'):
    """Print a summary table: one row per method, training and unseen tools."""
    print(f'\n{title}')
    print(f'{"method":14s} {"training tools":>18s} {"unseen tools":>18s}')
    for method, row in table.items():
        cells = [fmt.format(*row[s][:2]) if s in row else '-' for s in SPLITS]
        print(f'{method:14s} {cells[0]:>18s} {cells[1]:>18s}')


def print_breakdown(table, title):
    """Print a `breakdown` table: per method, the runs that ended each way, training / unseen."""
    print(f'\n{title} (training / unseen tools)')
    categories = list(next(iter(table.values())))
    width = max(len(c) for c in categories) + 2
    print(f'{"method":14s}' + ''.join(f'{c:>{width}s}' for c in categories))
    for method, row in table.items():
        cells = ['/'.join(str(row[c][split]) for split in SPLITS) for c in categories]
        print(f'{method:14s}' + ''.join(f'{cell:>{width}s}' for cell in cells))


def breakdown(results, categories):
    """Return {method: {category: {split: count}}} of the runs' `breakdown` entries."""
    return {method: {category: {split: sum(r['method'] == method and r['split'] == split
                                           and r['breakdown'] == category for r in results)
                                for split in SPLITS} for category in categories}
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
    """Print a `turns` table: per method, training / unseen tools."""
    print(f'\n{title} (training / unseen tools)')
    columns = {'actions': 'actions', 'gain': 'gain k', 'rms_deg': 'RMS error',
               'mean_predicted_deg': '|predicted|', 'mean_turn_deg': '|turn|'}
    print(f'{"method":14s}' + ''.join(f'{c:>16s}' for c in columns.values()))
    for method, row in table.items():
        cells = ['/'.join('-' if split not in row else
                          str(row[split][c]) if c == 'actions' else f'{row[split][c]:.2f}'
                          for split in SPLITS) for c in columns]
        print(f'{method:14s}' + ''.join(f'{cell:>16s}' for cell in cells))


def figure(path, results, key='score_deg', ylabel='score', title=''):
    """Scores per method, training and unseen tools side by side, mean and std marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    methods = list(dict.fromkeys(r['method'] for r in results))
    width_in = 1.6 * len(methods) + 2
    fig, ax = plt.subplots(figsize=(width_in, 4))
    jitter = np.random.default_rng(0)
    for i, method in enumerate(methods):
        for k, split in enumerate(SPLITS):
            scores = [r[key] for r in results if r['method'] == method and r['split'] == split]
            if not scores:
                continue
            x = 2 * i + k
            ax.scatter(np.full(len(scores), x) + jitter.uniform(-0.2, 0.2, len(scores)),
                       scores, s=12, color='C0' if k == 0 else 'C1')
            mean, std = np.mean(scores), np.std(scores)
            ax.hlines([mean - std, mean, mean + std], x - 0.3, x + 0.3, color='k',
                      linewidth=[1, 2, 1])
    ax.set_xticks([2 * i + 0.5 for i in range(len(methods))], methods)
    ax.set_ylabel(ylabel)
    splits = [s for s in SPLITS if any(r['split'] == s for r in results)]
    ax.legend(handles=[Line2D([], [], marker='o', linestyle='', color=f'C{SPLITS.index(s)}',
                              label=SPLIT_LABELS[s]) for s in splits]
              + [Line2D([], [], color='k', label='mean +- std')], fontsize=8)
    # wrapped to the figure's width (about 9 characters an inch at this size)
    ax.set_title(textwrap.fill(title or f'{ylabel} per method', int(9 * width_in)),
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
