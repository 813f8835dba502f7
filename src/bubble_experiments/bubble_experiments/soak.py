"""Soak: the closed loop against the simulated cell for a long time, with the recorder on.

    soak [--minutes 30] [--window 60] [--out data/soak] [--smoke]

Runs sim_cell, deformation, pose_estimator and the membrane-dynamics controller as
separate processes, and bag_record on the state, tactile, estimate, command and
diagnostic topics. Episodes follow each other: after `--actions` actions, when the
controller holds at its goal, or when the tool slips out, the cell is reset (the tool fed
again) and the controller gets a new goal. Every `--window` seconds it prints and keeps:
each process's memory (RSS), the controller's step latency percentiles, the actions and
episodes, and message loss (the ground-truth stream /sim/tool_pose received here, and the
tactile signatures recorded, against what the cell reports it published). At the end:
whether any memory grew over the run, the recorded bag re-read in full, and a JSON report
in --out. A progress bar on stderr counts the windows done of those planned, with the
elapsed and remaining time.

`--smoke`: the same run for 20 s in 5 s windows, 3 actions per episode, into a fresh
temporary folder (unless given --out): a check that it runs, too short to see growth.
"""

import argparse
import json
import math
from pathlib import Path
import shutil
import signal
import sys
import time

from bubble_experiments.cli import parse_args
from bubble_experiments.closed_loop import ClosedLoop
from bubble_msgs_py import contract
from bubble_msgs_py.bag import BagReader
from bubble_msgs_py.pose import matrix_to_pose_stamped
from bubble_msgs_py.process_group import module_command
from bubble_msgs_py.qos import to_rclpy
from geometry_msgs.msg import PoseStamped
import numpy as np
from tqdm import tqdm

RECORDED = [contract.WRENCH, contract.GRASP_POSE, contract.GRIPPER_WIDTH, contract.TACTILE,
            contract.IMPRINT, contract.TOOL_POSE, contract.GRIPPER_WIDTH_CMD,
            contract.CARTESIAN_DELTA_CMD, contract.DIAGNOSTICS, contract.SIM_TOOL_POSE]
GROWTH_LIMIT = 1.2  # RSS at the end over RSS a quarter of the way in: more is growth
SMOKE = {'minutes': 20 / 60, 'window': 5.0, 'actions': 3}


def rss_mb(pid):
    """Return a process's resident memory (MB), or nan once it is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return math.nan


def goal_message(angle_deg):
    """Return the /controller/goal pose of a tool angle (deg) in the grasp frame."""
    c, s = math.cos(math.radians(angle_deg) + math.pi), math.sin(math.radians(angle_deg)
                                                                 + math.pi)
    transform = np.eye(4)
    transform[1:3, 1:3] = [[c, -s], [s, c]]
    return matrix_to_pose_stamped(transform, 0, contract.GRASP_FRAME)


class Soak:
    """The loop, the recorder and the bookkeeping of one soak run."""

    def __init__(self, args):
        self.args = args
        self.bag = args.out / 'bag'
        shutil.rmtree(self.bag, ignore_errors=True)
        args.out.mkdir(parents=True, exist_ok=True)
        recorder = module_command('bubble_msgs_py.bag_record_node', '-o', self.bag,
                                  *[t.name for t in RECORDED])
        sim = {'task': 'pivoting', 'tool': args.tool, 'seed': args.seed}
        controller = {'task': 'pivoting', 'model': args.model, 'seed': args.seed,
                      'goal_angle_deg': 60.0}
        self.loop = ClosedLoop(sim, controller, extra={'bag_record': recorder})
        self.rng = np.random.default_rng(args.seed)
        self.truth_received, self.episodes, self.episode_start = 0, 0, 0
        self.windows = []

    def run(self):
        with self.loop as loop:
            watcher = loop.watcher
            watcher.create_subscription(PoseStamped, contract.SIM_TOOL_POSE.name,
                                        self._on_truth, to_rclpy(contract.SIM_TOOL_POSE.qos))
            self.goal_pub = watcher.create_publisher(PoseStamped, contract.CONTROLLER_GOAL.name,
                                                     to_rclpy(contract.CONTROLLER_GOAL.qos))
            if not loop.start_with_empty_membranes():
                raise SystemExit(f'not every node reported: {sorted(watcher.reporting)}')
            self._new_episode(reset=False)
            start = time.monotonic()
            end = start + 60.0 * self.args.minutes
            self.bar = tqdm(total=math.ceil(60.0 * self.args.minutes / self.args.window),
                            unit='window', desc='soak', file=sys.stderr, dynamic_ncols=True)
            while time.monotonic() < end:
                window_end = min(time.monotonic() + self.args.window, end)
                steps_before = len(watcher.steps)
                truth_before, published_before = self.truth_received, self._published()
                while time.monotonic() < window_end:
                    loop.spin(0.5)
                    done = len(watcher.steps) - self.episode_start >= self.args.actions
                    if done or watcher.hold(self.goal_deg) or watcher.dropped:
                        self._new_episode()
                self._close_window(start, watcher.steps[steps_before:], truth_before,
                                   published_before)
                self.bar.update()
            self.bar.close()
            loop.processes['bag_record'].stop(signum=signal.SIGINT)
        return self._report()

    def _on_truth(self, msg):
        self.truth_received += 1

    def _published(self):
        """Return the state message sets the cell reports it has published."""
        return int(self.loop.watcher.diagnostics.get('sim_cell', {}).get('published state', 0))

    def _new_episode(self, reset=True):
        if reset:
            self.loop.refeed()
        self.goal_deg = float(self.rng.uniform(-90.0, 90.0))
        self.goal_pub.publish(goal_message(self.goal_deg))
        self.episodes += 1
        self.episode_start = len(self.loop.watcher.steps)

    def _close_window(self, start, steps, truth_before, published_before):
        latency = [s['total_ms'] for s in steps if 'total_ms' in s]
        published = self._published() - published_before  # as of the cell's last report
        received = self.truth_received - truth_before
        window = {
            't_min': (time.monotonic() - start) / 60.0,
            'rss_mb': {n: rss_mb(p.process.pid) for n, p in self.loop.processes.items()},
            'actions': len(steps), 'episodes': self.episodes,
            'latency_ms': {f'p{q}': float(np.percentile(latency, q)) if latency else math.nan
                           for q in (50, 95, 99)},
            'truth_loss': 1.0 - received / published if published > 0 else math.nan,
            'alive': self.loop.alive()}
        self.windows.append(window)
        rss = ' '.join(f'{n} {v:.0f}' for n, v in window['rss_mb'].items())
        lat = window['latency_ms']
        self.bar.write(f'soak {window["t_min"]:5.1f} min | RSS MB: {rss} | {len(steps)} '
                       f'actions, step p50 {lat["p50"]:.0f} p95 {lat["p95"]:.0f} p99 '
                       f'{lat["p99"]:.0f} ms | /sim/tool_pose loss '
                       f'{100 * window["truth_loss"]:.1f} % | {self.episodes} episodes',
                       file=sys.stdout)

    def _report(self):
        # growth: the end against a quarter of the way in (after start-up and warm-up)
        first = self.windows[len(self.windows) // 4]['rss_mb']
        last = self.windows[-1]['rss_mb']
        growth = {n: last[n] / first[n] for n in first if first[n] == first[n]}
        with BagReader(self.bag) as reader:
            counts = {t: i.count for t, i in reader.topics.items()}
            read = sum(1 for _ in reader.messages(raw=True))
        report = {'args': {k: str(v) for k, v in vars(self.args).items()},
                  'windows': self.windows, 'rss_growth': growth,
                  'bag': {'messages': read, 'per_topic': counts,
                          'recovered': reader.recovered}}
        (self.args.out / 'soak.json').write_text(json.dumps(report, indent=2))
        grown = {n: g for n, g in growth.items() if g > GROWTH_LIMIT}
        print(f'\nsoak: {len(self.windows)} windows, {self.episodes} episodes, '
              f'{sum(w["actions"] for w in self.windows)} actions; bag re-read: {read} '
              f'messages ({"recovered" if reader.recovered else "complete"})')
        print('RSS at the end / a quarter of the way in: ' + ', '.join(
            f'{n} {g:.2f}' for n, g in growth.items()))
        print('memory: ' + (f'GREW in {sorted(grown)}' if grown else
                            f'no process grew by more than {GROWTH_LIMIT:.1f}x'))
        return 1 if grown or not all(self.windows[-1]['alive'].values()) else 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--minutes', type=float, default=30.0)
    parser.add_argument('--window', type=float, default=60.0, help='report period (s)')
    parser.add_argument('--actions', type=int, default=10, help='actions per episode')
    parser.add_argument('--tool', default='marker_20')
    parser.add_argument('--model', default='membrane')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, default=Path('data/soak'))
    args = parse_args(parser, argv, SMOKE, 'soak',
                      '20 s (options given explicitly still apply)')
    return Soak(args).run()


if __name__ == '__main__':
    raise SystemExit(main())
