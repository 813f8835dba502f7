"""The dynamics models' evidence: collect transitions from the simulated cell, train, report.

    dynamics_experiment [--transitions 4000] [--readout-transitions 1500] [--procedural 100]
                        [--held-out 30] [--out data] [--smoke]

Per task, the collector node drives a simulated cell (separate processes over DDS, like on
the cell) for each of the paper's training tools in turn, `transitions` in all, plus
`unseen` transitions per unseen tool for the generalisation check; for pivoting, also
`readout-transitions` more of the training tools fed at up to 150 degrees in hand, which
fit the pose readouts only (`train --readout-bags`); for the tasks of
`--procedural-tasks` (both), also `held-out` transitions per tool of the held-out
families (bubble_sim.procedural) for a second check, and `--procedural` (100) per
procedural training tool to train on besides the paper's tools. Then `train` fits the
tactile autoencoder on both tasks and every model of each task on all the training bags,
and prints their validation errors. Bags that already exist are kept (delete them to
collect again), so a stopped run resumes. A progress bar on stderr counts the transitions
collected of those planned, with the elapsed and remaining time; the training prints a line
per model done of those planned.

`--smoke` is the same code path at its smallest: 20 transitions of one training tool per
task, 10 of it for the readouts (pivoting), 10 of one procedural and one held-out tool
per task, no unseen tools, one epoch of each training, into a fresh temporary folder
(unless given --out); the models it trains are not fit to ship.
"""

import argparse
from dataclasses import dataclass, replace
import math
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import time

from bubble_dynamics.models import MODEL_KINDS
from bubble_experiments.cli import parse_args
from bubble_experiments.sim_collection import collector_command, sim_cell_command
from bubble_mppi.evaluation import GOAL_RANGE_DEG
from bubble_msgs_py.process_group import ProcessGroup
from bubble_sim.procedural import PROCEDURAL_HELD_OUT_TOOLS, PROCEDURAL_TRAINING_TOOLS
from bubble_sim.tools import TRAINING_TOOLS, UNSEEN_TOOLS
from tqdm import tqdm

SMOKE = {'transitions': 20, 'readout_transitions': 10, 'unseen': 0,
         'tools': list(TRAINING_TOOLS[:1]), 'epochs': 1,
         'procedural': 10, 'procedural_tools': list(PROCEDURAL_TRAINING_TOOLS[:1]),
         'held_out': 10, 'held_out_tools': list(PROCEDURAL_HELD_OUT_TOOLS[:1])}
# a collected tool's seed: 10 i + 1 for the i-th training tool (the paper's, then the
# procedural ones: the paper's keep theirs), 10 i + 5 for the i-th unseen or held-out one
ALL_TRAINING = TRAINING_TOOLS + PROCEDURAL_TRAINING_TOOLS
# the readouts' data is fed as far as B.3's goals reach in hand
READOUT_FEED_RANGE_DEG = GOAL_RANGE_DEG
PROGRESS = re.compile(r'collector: (\d+)/\d+ transitions')


@dataclass(frozen=True)
class PivotingCollection:
    """How pivoting is collected where it departs from B.1 (None: B.1's).

    max_lift: the random actions' largest upward grasp move (m, collection.PivotingPolicy);
    feed_range_deg: the tool's random feed angle in hand is within +- this (deg, CellConfig),
    and the grasp turns it to meet the table at +-45 degrees (B.1's start; by default the
    simulated cell's grasp is not turned, so the tool meets the table at its feed angle,
    which at a feed beyond 90 degrees would point it away from the table).
    """

    max_lift: float = None
    feed_range_deg: float = None

    def cell(self):
        """Return the simulated cell's parameter overrides."""
        if self.feed_range_deg is None:
            return {}
        return {'feed_range_deg': self.feed_range_deg, 'initial_grasp_angle_deg': math.nan}

    def collector(self):
        """Return the collector's parameter overrides."""
        return {} if self.max_lift is None else {'max_lift': self.max_lift}


def collect(bag, task, tool, transitions, seed, bar, pivoting=PivotingCollection()):
    """Run sim_cell and the collector until `transitions` are in `bag`; return seconds.

    `pivoting`: a `PivotingCollection`, for the pivoting task only. Moves the progress bar
    `bar` on by the transitions collected (all of them at once for a bag kept from an
    earlier run).
    """
    if bag.exists():
        bar.write(f'{bag}: kept from an earlier run', file=sys.stdout)
        bar.update(transitions)
        return 0.0
    partial = bag.with_name(bag.name + '.partial')  # renamed once complete
    shutil.rmtree(partial, ignore_errors=True)
    bag.parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    bar.set_postfix_str(f'{task}, {tool}')
    counted = 0
    with ProcessGroup() as group:
        if task != 'pivoting':
            pivoting = PivotingCollection()
        group.start('sim_cell', sim_cell_command(task, tool, seed, **pivoting.cell()))
        collector = group.start('collector', collector_command(
            task, partial, transitions, seed, tool=tool, **pivoting.collector()))
        deadline = start + 4 * 3600
        status = None
        while status is None and time.monotonic() < deadline:
            status = collector.wait(timeout=2.0)
            kept = [int(m.group(1)) for m in map(PROGRESS.search, collector.lines[-20:]) if m]
            if kept and min(kept[-1], transitions) > counted:
                bar.update(min(kept[-1], transitions) - counted)
                counted = min(kept[-1], transitions)
        if status != 0:
            raise SystemExit(f'collector failed for {bag}:\n' + collector.output[-2000:])
    bar.update(transitions - counted)
    partial.rename(bag)
    elapsed = time.monotonic() - start
    bar.write(f'{bag}: {transitions} transitions in {elapsed:.0f} s', file=sys.stdout)
    return elapsed


def train(command, models):
    """Run `train`, echoing its output and a progress line per model; return its status."""
    start = time.monotonic()
    done = 0
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, bufsize=1,
                               env={**os.environ, 'PYTHONUNBUFFERED': '1'})
    for line in process.stdout:
        print(line, end='', flush=True)
        if re.match(r'^\w+ \w+: \{', line):  # '<task> <kind>: {errors}', one per model
            done += 1
            elapsed = time.monotonic() - start
            print(f'dynamics: trained {done}/{models} models, {elapsed:.0f} s elapsed, '
                  f'about {elapsed / done * (models - done):.0f} s left', file=sys.stderr,
                  flush=True)
    return process.wait()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--transitions', type=int, default=4000, help='per task')
    parser.add_argument('--readout-transitions', type=int, default=1500,
                        help='pivoting, for the pose readouts only: fed within '
                        f'+-{READOUT_FEED_RANGE_DEG:g} degrees in hand (as far as B.3 turns '
                        'tools), into <out>/readout; 0: none')
    parser.add_argument('--unseen', type=int, default=150, help='per unseen tool and task')
    parser.add_argument('--out', type=Path, default=Path('data'))
    parser.add_argument('--tasks', nargs='+', default=['pivoting', 'drawing'])
    parser.add_argument('--tools', nargs='+', default=list(TRAINING_TOOLS),
                        choices=TRAINING_TOOLS, help="the paper's training tools to collect")
    parser.add_argument('--procedural', type=int, default=100,
                        help='per procedural training tool (bubble_sim.procedural) and task '
                        'of --procedural-tasks (default 100, as the shipped checkpoints: '
                        "3000 more per task; 0: the paper's tools only)")
    parser.add_argument('--procedural-tools', nargs='*', default=list(PROCEDURAL_TRAINING_TOOLS),
                        choices=PROCEDURAL_TRAINING_TOOLS)
    parser.add_argument('--procedural-tasks', nargs='*', default=['pivoting', 'drawing'])
    parser.add_argument('--held-out', type=int, default=30,
                        help='per tool of the held-out procedural families and task of '
                        '--procedural-tasks, for the generalisation check; 0: none')
    parser.add_argument('--held-out-tools', nargs='*', default=list(PROCEDURAL_HELD_OUT_TOOLS),
                        choices=PROCEDURAL_HELD_OUT_TOOLS)
    parser.add_argument('--epochs', type=int,
                        help='epochs of the autoencoder, of each model and of each pose '
                        "readout (train's defaults)")
    parser.add_argument('--max-lift-mm', type=float,
                        help='pivoting: the largest upward grasp move of a random action '
                        "(collection.PivotingPolicy; default: the action space's, as the "
                        'paper)')
    parser.add_argument('--feed-range-deg', type=float,
                        help="pivoting: the tool's random feed angle in hand is within +- "
                        "this (default: B.1's 45; B.3's goals reach 150)")
    parser.add_argument('--collect-only', action='store_true')
    args = parse_args(parser, argv, SMOKE, 'dynamics')
    unseen_tools = UNSEEN_TOOLS if args.unseen > 0 else ()
    per_tool = -(-args.transitions // len(args.tools))
    per_readout = -(-args.readout_transitions // len(args.tools))
    readout_planned = per_readout * len(args.tools) * ('pivoting' in args.tasks)
    procedural_tasks = [t for t in args.procedural_tasks if t in args.tasks]
    procedural = args.procedural_tools if args.procedural > 0 else ()
    held_out = args.held_out_tools if args.held_out > 0 else ()
    planned = (readout_planned
               + len(args.tasks) * (per_tool * len(args.tools) + args.unseen * len(unseen_tools))
               + len(procedural_tasks) * (args.procedural * len(procedural)
                                          + args.held_out * len(held_out)))
    bar = tqdm(total=planned, unit='transition', desc='collection', file=sys.stderr,
               dynamic_ncols=True)
    seconds = 0.0
    pivoting = PivotingCollection(
        None if args.max_lift_mm is None else args.max_lift_mm / 1e3, args.feed_range_deg)
    for task in args.tasks:
        for tool in args.tools:
            seconds += collect(args.out / 'train' / f'{task}_{tool}', task, tool, per_tool,
                               10 * ALL_TRAINING.index(tool) + 1, bar, pivoting)
        if task == 'pivoting' and args.readout_transitions > 0:
            wide = replace(pivoting, feed_range_deg=READOUT_FEED_RANGE_DEG)
            for tool in args.tools:
                seconds += collect(args.out / 'readout' / f'{task}_{tool}', task, tool,
                                   per_readout, 10 * ALL_TRAINING.index(tool) + 1, bar, wide)
        for i, tool in enumerate(unseen_tools):
            seconds += collect(args.out / 'unseen' / f'{task}_{tool}', task, tool,
                               args.unseen, 10 * i + 5, bar, pivoting)
        if task not in procedural_tasks:
            continue
        for tool in procedural:
            seconds += collect(args.out / 'procedural' / f'{task}_{tool}', task, tool,
                               args.procedural, 10 * ALL_TRAINING.index(tool) + 1, bar, pivoting)
        for tool in held_out:
            i = len(UNSEEN_TOOLS) + PROCEDURAL_HELD_OUT_TOOLS.index(tool)
            seconds += collect(args.out / 'held_out' / f'{task}_{tool}', task, tool,
                               args.held_out, 10 * i + 5, bar, pivoting)
    bar.close()
    print(f'collection: {seconds / 60:.1f} min', flush=True)
    if args.collect_only:
        return 0
    bags = [args.out / 'train'] + ([args.out / 'procedural'] if procedural and
                                   procedural_tasks else [])
    command = [sys.executable, '-m', 'bubble_dynamics.train', '--bags', *map(str, bags),
               '--out', str(args.out / 'models')]
    if readout_planned:
        command += ['--readout-bags', str(args.out / 'readout')]
    if unseen_tools:
        command += ['--unseen', str(args.out / 'unseen')]
    if held_out and procedural_tasks:
        command += ['--held-out', str(args.out / 'held_out')]
    if args.epochs is not None:
        command += ['--autoencoder-epochs', str(args.epochs), '--epochs', str(args.epochs),
                    '--readout-epochs', str(args.epochs)]
    return train(command, len(args.tasks) * len(MODEL_KINDS))


if __name__ == '__main__':
    raise SystemExit(main())
