"""Every benchmark of the project in one run, gathered into one table.

    .venv/bin/python benchmarks/all.py [--smoke] [--device auto|cpu|cuda] [--json PATH]
                                            (make bench-all; Open3D rows need
                                             pip install -r requirements-bench.txt)

Runs each benchmark script (and `replay` on a sample bag, for its speed against real
time) as a subprocess, one after the other so that they do not share the CPU, and prints
their headline rows under one header; each row's ratios were measured within its own run.
`--smoke` is passed to every script (a check that each runs, not a measurement; the
replay's controller then draws 10 samples), `--device` (default auto: CUDA where torch
has it) to those that run torch models (the replay's perception and controller take none:
they run on the CPU). Exits 1 when any of them fails, after the table; `--json` also
writes every benchmark's rows and exit status to a file.
"""

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys
import tempfile

from timing import check_device

HERE = Path(__file__).resolve().parent
BAG = HERE.parent / 'bags' / 'pivoting_marker_20'
# benchmark: (script, whether it takes --device, regexes of the rows to keep)
BENCHMARKS = {
    'conversions': ('conversions.py', False, [r'^(read|write) +\(ours']),
    'simulator': ('sim_step.py', False, [r'^physics step', r'^both depth', r'^observation']),
    'perception': ('perception.py', True,
                   [r'^membrane signature', r'^one live', r'^ICP']),
    'control step (table 4)': ('control_step.py', True,
                               [r'^ +\d+ (fast|exact|readout)', r'^ +N ', r'^readout against',
                                r'^paper']),
    'arm bridge at 1 kHz': ('arm_bridge_rate.py', False,
                            [r'^wrenches checked', r'^CPU per pair', r'^keeps up']),
    'control step in the loop': ('loop_step.py', False, [r'^isolated', r'^in the loop']),
}


def run(command):
    """Run `command`; return (exit status, its stdout lines, the tail of its stderr)."""
    done = subprocess.run(command, capture_output=True, text=True)
    return done.returncode, done.stdout.splitlines(), done.stderr.strip().splitlines()[-5:]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--smoke', action='store_true',
                        help='each benchmark at its smallest size (a check, not a measurement)')
    parser.add_argument('--device', default='auto',
                        help="torch device of the torch benchmarks: 'auto' (CUDA where "
                        "available, else cpu), 'cpu', 'cuda', 'cuda:N'")
    parser.add_argument('--json', type=Path, help='also write the rows to this file')
    args = parser.parse_args(argv)
    args.device = check_device(args.device)  # the children get the resolved name
    print(f'benchmarks: torch device {args.device}', file=sys.stderr, flush=True)
    rows = []  # (name, exit status, kept lines, all its output, stderr tail)
    for i, (name, (script, takes_device, patterns)) in enumerate(BENCHMARKS.items()):
        # a full run takes minutes: say what runs, on stderr, so the table stays clean
        print(f'benchmarks: {i + 1}/{len(BENCHMARKS) + 1} {name}', file=sys.stderr,
              flush=True)
        command = [sys.executable, str(HERE / script)] + ['--smoke'] * args.smoke
        if takes_device:
            command += ['--device', args.device]
        status, lines, errors = run(command)
        kept = [line for line in lines if any(re.search(p, line) for p in patterns)]
        rows.append((name, status, (kept or lines[-3:]) if status == 0 else [], lines,
                     errors))
    print(f'benchmarks: {len(BENCHMARKS) + 1}/{len(BENCHMARKS) + 1} replay (sample bag)',
          file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as out:
        status, lines, errors = run([sys.executable, '-m', 'bubble_mppi.replay', str(BAG),
                                     '--out', out, '--no-figures']
                                    + ['--samples', '10'] * args.smoke)
        rows.append(('replay (sample bag)', status,
                     [line.strip() for line in lines
                      if 'real time' in line or 'step median' in line], lines, errors))
    print('bubble-cell benchmarks (each row measured against its baseline in its own run)'
          + (' -- smoke: sizes too small for the numbers to mean anything' if args.smoke
             else ''))
    failed = [row[0] for row in rows if row[1] != 0]
    for name, status, lines, _, errors in rows:
        print(f'\n[{name}]')
        for line in lines:
            print(f'  {line}')
        if status != 0:
            print(f'  FAILED (exit status {status}):')
            for line in errors:
                print(f'    {line}')
    if args.json:
        args.json.write_text(json.dumps(
            {'smoke': args.smoke, 'device': args.device,
             'benchmarks': [{'name': n, 'status': s, 'rows': kept, 'output': output,
                             'errors': e} for n, s, kept, output, e in rows]}, indent=2))
    if failed:
        print(f'\n{len(failed)} of {len(rows)} benchmarks failed: {", ".join(failed)}',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
