"""An experiment's journal of finished runs: a stopped experiment resumes, never mixes settings.

`run_all` in process (one job) with a run that counts its calls; the experiments' own
resumption after a kill is in test_commands.
"""

import json

from bubble_experiments.cli import Journal, run_all
import pytest

SETTINGS = {'seed': 3, 'params': {'lambda_': 1e-4, 'sigma_fraction': 0.1}}
CALLS = []


def run(method, tool_id, index):
    """Return a result of the key alone, as the experiments' runs are of their seeds."""
    CALLS.append((method, tool_id, index))
    return {'method': method, 'tool': tool_id, 'run': index, 'score_deg': index + 0.1,
            'trace': [[1.0, float('nan')], (2, 3)]}


def run_everything(journal, methods=('a', 'b'), tools=('t',), runs=2, settings=SETTINGS):
    CALLS.clear()
    return run_all('test', run, list(methods), list(tools), runs, 1, journal, settings)


def test_a_stopped_experiment_reruns_only_the_runs_its_journal_lacks(tmp_path):
    journal = tmp_path / 'out' / 'runs.jsonl'
    whole = run_everything(journal)
    assert len(CALLS) == 4 and len(journal.read_text().splitlines()) == 5
    again = run_everything(journal)
    assert CALLS == []  # every run from the journal
    assert json.dumps(again) == json.dumps(whole)  # as they were, in each_run's order
    # killed while writing its third run: that run and the fourth rerun, nothing else
    lines = journal.read_text().splitlines()
    journal.write_text('\n'.join(lines[:3]) + '\n' + lines[3][:40])
    resumed = run_everything(journal)
    assert CALLS == [('b', 't', 0), ('b', 't', 1)]
    assert json.dumps(resumed) == json.dumps(whole)
    assert all(json.loads(line) for line in journal.read_text().splitlines())


def test_more_runs_or_methods_of_the_same_settings_add_to_the_journal(tmp_path):
    journal = tmp_path / 'runs.jsonl'
    run_everything(journal, methods=('a',), runs=2)
    run_everything(journal, methods=('a', 'b'), runs=3)
    assert CALLS == [('a', 't', 2), ('b', 't', 0), ('b', 't', 1), ('b', 't', 2)]


def test_a_journal_of_other_settings_is_an_error_and_kept(tmp_path):
    journal = tmp_path / 'runs.jsonl'
    run_everything(journal)
    before = journal.read_text()
    other = {**SETTINGS, 'params': {**SETTINGS['params'], 'lambda_': 1e-3}}
    with pytest.raises(SystemExit, match=r'other settings \(params differ\)'):
        run_everything(journal, settings=other)
    assert CALLS == [] and journal.read_text() == before
    not_a_journal = tmp_path / 'notes.txt'
    not_a_journal.write_text('hello\n')
    with pytest.raises(SystemExit, match='is not a run journal'):
        Journal(not_a_journal, SETTINGS).load([('a', 't', 0)])
