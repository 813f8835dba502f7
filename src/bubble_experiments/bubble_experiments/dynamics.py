"""The dynamics models' evidence: collect transitions from the simulated cell, train, report.

    dynamics_experiment [--transitions 4000] [--out data]

Per task, the collector node drives a simulated cell (separate processes over DDS, like on
the cell) for each training tool in turn, `transitions` in all, plus `unseen` transitions
per unseen tool for the generalisation check; then `train` fits the tactile autoencoder on
both tasks and every model of each task, and prints their validation errors. Bags that
already exist are kept (delete them to collect again), so a stopped run resumes.
"""

import argparse
from pathlib import Path
import shutil
import subprocess
import sys
import time

from bubble_experiments.sim_collection import collector_command, sim_cell_command
from bubble_msgs_py.process_group import ProcessGroup
from bubble_sim.tools import TRAINING_TOOLS, UNSEEN_TOOLS


def collect(bag, task, tool, transitions, seed):
    """Run sim_cell and the collector until `transitions` are in `bag`; return seconds."""
    if bag.exists():
        print(f'{bag}: kept from an earlier run', flush=True)
        return 0.0
    partial = bag.with_name(bag.name + '.partial')  # renamed once complete
    shutil.rmtree(partial, ignore_errors=True)
    bag.parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with ProcessGroup() as group:
        group.start('sim_cell', sim_cell_command(task, tool, seed))
        collector = group.start('collector', collector_command(task, partial, transitions,
                                                               seed))
        status = collector.wait(timeout=4 * 3600)
        if status != 0:
            raise SystemExit(f'collector failed for {bag}:\n' + collector.output[-2000:])
    partial.rename(bag)
    elapsed = time.monotonic() - start
    print(f'{bag}: {transitions} transitions in {elapsed:.0f} s', flush=True)
    return elapsed


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--transitions', type=int, default=4000, help='per task')
    parser.add_argument('--unseen', type=int, default=150, help='per unseen tool and task')
    parser.add_argument('--out', type=Path, default=Path('data'))
    parser.add_argument('--tasks', nargs='+', default=['pivoting', 'drawing'])
    parser.add_argument('--collect-only', action='store_true')
    args = parser.parse_args(argv)
    seconds = 0.0
    for task in args.tasks:
        per_tool = -(-args.transitions // len(TRAINING_TOOLS))
        for i, tool in enumerate(TRAINING_TOOLS):
            seconds += collect(args.out / 'train' / f'{task}_{tool}', task, tool, per_tool,
                               seed=10 * i + 1)
        for i, tool in enumerate(UNSEEN_TOOLS):
            seconds += collect(args.out / 'unseen' / f'{task}_{tool}', task, tool,
                               args.unseen, seed=10 * i + 5)
    print(f'collection: {seconds / 60:.1f} min', flush=True)
    if args.collect_only:
        return 0
    command = [sys.executable, '-m', 'bubble_dynamics.train', '--bags',
               str(args.out / 'train'), '--unseen', str(args.out / 'unseen'),
               '--out', str(args.out / 'models')]
    return subprocess.call(command)


if __name__ == '__main__':
    raise SystemExit(main())
