"""The experiment drivers' shared command line: `--smoke`, the smallest honest run."""

from pathlib import Path
import tempfile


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
