"""The tuning sweep's plan and choice: one budget for every method, the best by its score."""

import json

from bubble_experiments.tuning import best, confirmed, GRID, SHARED, shared_setting, sweep


def test_every_method_gets_the_shared_setting_then_each_value_of_each_setting_once():
    for task in ('pivoting', 'drawing'):
        settings = sweep(task)
        assert settings[0] == (SHARED, [])
        names = [name for name, _ in settings]
        assert len(set(names)) == len(names)
        shared = shared_setting(task)
        # one change from the shared setting per entry: every other value of every setting
        assert len(settings) == 1 + sum(len(values) - 1 for _, values in GRID.values())
        for name, options in settings[1:]:
            setting, value = name.split('=')
            option, values = GRID[setting]
            assert options == [option, value] and float(value) in values
            assert float(value) != shared[setting]


def test_the_best_setting_is_the_lowest_pivoting_and_the_highest_drawing_score():
    scores = {SHARED: 5.0, 'lambda_=0.001': 3.0, 'lift_weight=0': 3.0, 'x': float('nan')}
    assert best(scores, 'pivoting') == 'lambda_=0.001'  # a tie goes to the first listed
    assert best({SHARED: 0.8, 'a': 0.9, 'b': 0.7}, 'drawing') == 'a'
    assert best({SHARED: 0.8, 'a': 0.8}, 'drawing') == SHARED
    assert best({SHARED: float('nan')}, 'pivoting') == SHARED


def write_run(folder, scores, method='membrane'):
    """Write an experiment's results.json of one method's runs, one per seed."""
    folder.mkdir(parents=True)
    results = [{'method': method, 'tool': 'spatula', 'split': 'train', 'seed': seed,
                'score_deg': score} for seed, score in enumerate(scores)]
    (folder / 'results.json').write_text(json.dumps({'results': results}))
    return folder


def test_a_sweep_best_is_kept_only_where_it_is_ahead_of_the_shared_setting_run_by_run(
        tmp_path):
    options = {SHARED: [], 'sigma_fraction=0.2': ['--sigma-fraction', '0.2']}
    shared = [10.0 + (i % 3) for i in range(12)]
    cases = {'ahead': [s - 4.0 + 0.1 * (i % 2) for i, s in enumerate(shared)],
             'tie': [s + (1.0 if i % 2 else -1.0) for i, s in enumerate(shared)]}
    for verdict, scores in cases.items():
        folders = {'sigma_fraction=0.2': write_run(tmp_path / verdict / 'best', scores),
                   SHARED: write_run(tmp_path / verdict / SHARED, shared)}
        row = confirmed('pivoting', 'membrane', 'sigma_fraction=0.2', folders, 12, options)
        assert row['confirm']['verdict'] == verdict and row['confirm']['pairs'] == 12
        assert row['confirm']['setting'] == 'sigma_fraction=0.2'
        kept = 'sigma_fraction=0.2' if verdict == 'ahead' else SHARED
        assert row['best'] == kept and row['options'] == options[kept]
        assert row['shared_score'] == sum(shared) / 12
    # a lower score is better in pivoting: 4 degrees more is behind, and the shared is kept
    folders = {'sigma_fraction=0.2': write_run(tmp_path / 'behind' / 'best',
                                               [s + 4.0 for s in shared]),
               SHARED: write_run(tmp_path / 'behind' / SHARED, shared)}
    row = confirmed('pivoting', 'membrane', 'sigma_fraction=0.2', folders, 12, options)
    assert row['confirm']['verdict'] == 'behind' and row['best'] == SHARED
    few = {'sigma_fraction=0.2': write_run(tmp_path / 'few' / 'best', [1.0, 2.0, 1.5]),
           SHARED: write_run(tmp_path / 'few' / SHARED, [10.0, 11.0, 12.0])}
    row = confirmed('pivoting', 'membrane', 'sigma_fraction=0.2', few, 1, options)
    assert row['confirm']['verdict'] == 'too few pairs' and row['best'] == SHARED
