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
