"""The experiment drivers' shared command line (`--smoke`, the smallest honest run) and loop."""

from pathlib import Path
import sys
import tempfile
import time

from tqdm import tqdm


def parse_args(parser, argv, smoke, name,
               description='the smallest run (options given explicitly still apply)'):
    """Add `--smoke` to a driver's parser and parse `argv`.

    `smoke`: the defaults of a smoke run, {dest: value}; options given explicitly still win;
    `description`: the help of `--smoke`.
    A smoke run without `--out` writes into a fresh temporary folder named after `name`,
    never into data/.
    """
    parser.add_argument('--smoke', action='store_true', help=description)
    if parser.parse_known_args(argv)[0].smoke:
        parser.set_defaults(**smoke, out=None)
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix=f'{name}_smoke_'))
    return args


def each_run(name, methods, tools, runs):
    """Yield (method, tool id, run index) over every method, tool and run, in that order.

    A progress bar on stderr counts the runs done of those planned, with the elapsed and
    remaining time; a line on stdout marks each method done.
    """
    start = time.monotonic()
    bar = tqdm(total=len(methods) * len(tools) * runs, unit='run', desc=name,
               file=sys.stderr, dynamic_ncols=True)
    for method in methods:
        for tool_id in tools:
            bar.set_postfix_str(f'{method}, {tool_id}')
            for run in range(runs):
                yield method, tool_id, run
                bar.update()
        bar.write(f'{method}: done ({time.monotonic() - start:.0f} s)', file=sys.stdout)
    bar.close()
