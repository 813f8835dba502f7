"""Every benchmark of the project in one run, gathered into one table.

    .venv/bin/python benchmarks/all.py      (make bench-all; Open3D rows need
                                             pip install -r requirements-bench.txt)

Runs each benchmark script (and `replay` on a sample bag, for its speed against real
time) as a subprocess, one after the other so that they do not share the CPU, and prints
their headline rows under one header; each row's ratios were measured within its own run.
"""

from pathlib import Path
import re
import subprocess
import sys
import tempfile

HERE = Path(__file__).resolve().parent
BAG = HERE.parent / 'bags' / 'pivoting_marker_20'
# benchmark: (command, regexes of the rows to keep)
BENCHMARKS = {
    'conversions': ([sys.executable, str(HERE / 'conversions.py')],
                    [r'^(read|write) +\(ours']),
    'simulator': ([sys.executable, str(HERE / 'sim_step.py')],
                  [r'^physics step', r'^both depth', r'^observation']),
    'perception': ([sys.executable, str(HERE / 'perception.py')],
                   [r'^membrane signature', r'^one live', r'^ICP']),
    'control step (table 4)': ([sys.executable, str(HERE / 'control_step.py')],
                               [r'^ +\d+ (fast|exact)', r'^ +N ', r'^paper']),
}


def run(command):
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        return [f'failed ({done.returncode}): {done.stderr.strip().splitlines()[-1:]}']
    return done.stdout.splitlines()


def main():
    rows = []
    for name, (command, patterns) in BENCHMARKS.items():
        lines = run(command)
        kept = [line for line in lines if any(re.search(p, line) for p in patterns)]
        rows.append((name, kept or lines[-3:]))
    with tempfile.TemporaryDirectory() as out:
        lines = run([sys.executable, '-m', 'bubble_mppi.replay', str(BAG), '--out', out,
                     '--no-figures'])
        rows.append(('replay (sample bag)', [line.strip() for line in lines
                                             if 'real time' in line or 'step median' in line]))
    print('bubble-cell benchmarks (each row measured against its baseline in its own run)')
    for name, lines in rows:
        print(f'\n[{name}]')
        for line in lines:
            print(f'  {line}')


if __name__ == '__main__':
    main()
