"""The experiment drivers' shared command line (`--smoke`, the smallest honest run) and loop."""

import argparse
from concurrent.futures import ProcessPoolExecutor
import dataclasses
import hashlib
import json
import math
import multiprocessing
from pathlib import Path
import sys
import tempfile

from bubble_experiments.cell_perception import checkpoint_path
from bubble_experiments.evaluation_sets import SETS, TUNING
from bubble_mppi.controller import ControllerParams
from bubble_mppi.costs import GOALS
from bubble_mppi.step_decision import StepSettings
from bubble_msgs_py.parameters import dataclass_to_parameters, parameter_fields
from bubble_perception.icp import IcpParams
from bubble_sim.placement import EXPERIMENT_PLACEMENT
from bubble_sim.tools import get_tool
import torch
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


def add_set_arguments(parser):
    """Add `--set tuning|held_out` (evaluation_sets), and `--tools` and `--seed` to override it.

    Without `--tools` or `--seed` an experiment runs the set's tools (at `--smoke`, its
    smoke tools) from the set's seed (`resolve_set` fills them in after parsing).
    """
    parser.add_argument('--set', choices=sorted(SETS), default=TUNING.name,
                        help=f'the evaluation set: its tools and seed (default {TUNING.name}; '
                             + '; '.join(f'{s.name}: {s.purpose}' for s in SETS.values()) + ')')
    parser.add_argument('--tools', nargs='+', default=None,
                        help="tool ids of bubble_sim's library, procedural ones included "
                             "(default: the set's)")
    parser.add_argument('--seed', type=int, default=None,
                        help="the experiment seed (default: the set's)")


def resolve_set(parser, args):
    """Fill in `args.tools` and `args.seed` from `args.set` where not given; check the tools.

    An unknown tool is a usage error that names the tools there are.
    """
    chosen = SETS[args.set]
    if args.tools is None:
        args.tools = list(chosen.smoke_tools if args.smoke else chosen.tools)
    args.seed = chosen.seed if args.seed is None else args.seed
    for tool_id in args.tools:
        try:
            get_tool(tool_id)
        except KeyError as error:
            parser.error(error.args[0])
    return args


def add_jobs_argument(parser):
    """Add `--jobs N`: the runs split over N processes (the results as with one)."""
    parser.add_argument('--jobs', type=int, default=1,
                        help='processes to split the runs over (default 1; the results do '
                             'not depend on it)')


THROUGH = ('process', 'nodes')


def add_through_argument(parser):
    """Add `--through process|nodes`: each execution in process, or through the cell's nodes."""
    parser.add_argument('--through', choices=THROUGH, default='process',
                        help="'process': the in-process harness (default); 'nodes': each "
                             "execution through the cell's nodes over DDS, one at a time")


# ControllerParams fields that are no options of the experiments: each run seeds its own
# controller, and the predicted states' main-axis ratio is the live one's (`--icp-axis-ratio`)
NOT_OPTIONS = ('seed', 'icp_min_axis_ratio')
# StepSettings fields that the in-process harness takes (it steps on settled observations
# of its own clock: the mode and the inputs' age are the node's alone)
STEP_OPTIONS = ('goal_tolerance_deg', 'lost_imprint_cap')


def add_settings_arguments(parser, settings, names=None):
    """Add one option per ROS-parameter field of the dataclass `settings`.

    Named, typed, bounded and described as the controller node's parameter of the field
    (`--num-samples` for `num_samples`, `--lambda` for `lambda_`), its default the field's;
    `names`: only these fields. `settings_from_arguments` reads them back.
    """
    for name, spec in parameter_fields(settings):
        if (names is not None and name not in names) or name in NOT_OPTIONS:
            continue
        flag = '--' + spec.name.replace('_', '-')
        if isinstance(spec.default, bool):
            parser.add_argument(flag, dest=name, action=argparse.BooleanOptionalAction,
                                default=spec.default, help=spec.description)
        else:
            parser.add_argument(flag, dest=name, type=type(spec.default), choices=spec.choices,
                                default=spec.default,
                                help=f'{spec.description} (default {spec.default})')


def settings_from_arguments(parser, args, settings, **fixed):
    """Return the `settings` dataclass of `add_settings_arguments`' options and `fixed`.

    An option outside its parameter's bounds exits with the parser's one-line error.
    """
    values = {}
    for name, spec in parameter_fields(settings):
        if name in fixed or not hasattr(args, name):
            continue
        value = getattr(args, name)
        if spec.bounds is not None and not spec.bounds[0] <= value <= spec.bounds[1]:
            parser.error(f'--{spec.name.replace("_", "-")} {value}: outside {spec.bounds[0]} '
                         f'to {spec.bounds[1]}')
        values[name] = value
    return settings(**values, **fixed)


def add_sampling_arguments(parser):
    """Add the controller's settings (`ControllerParams`, the node's parameters) as options."""
    add_settings_arguments(parser, ControllerParams)


def sampling_params(parser, args):
    """Return the `ControllerParams` of `add_sampling_arguments`' options.

    Also of `add_perception_arguments`': the predicted states' ICP takes the live one's
    main-axis ratio.
    """
    return settings_from_arguments(parser, args, ControllerParams,
                                   icp_min_axis_ratio=args.icp_axis_ratio)


def add_perception_arguments(parser):
    """Add the pose estimates' settings, for every method.

    `--icp-start-noise DEG`: the live ICP's random start; `--icp-axis-ratio R`: the least
    variance ratio of an imprint's main axis, live and on predicted states; and the step
    decision's (`STEP_OPTIONS` of bubble_mppi.step_decision.StepSettings, the node's
    parameters): `--no-lost-imprint-cap`, every estimate passed to the controller as the
    current observation's, so that it never cuts the width band (bubble_mppi.controller),
    and `--goal-tolerance-deg`, where the controller holds at the pivoting goal.
    """
    default = math.degrees(IcpParams.init_max_angle)
    parser.add_argument('--icp-start-noise', type=float, default=default, metavar='DEG',
                        help="the live estimate's ICP start: the imprint's main axis turned "
                             f'by a uniform angle up to this (deg; default {default:g}, the '
                             "paper's A.3), for every method")
    parser.add_argument('--icp-axis-ratio', type=float, default=IcpParams.min_axis_ratio,
                        metavar='R',
                        help='an imprint whose variances differ by less than this ratio has '
                             'no main axis, and its ICP starts at the prior tool axis (the '
                             "latest estimate's), live and on predicted states (default "
                             f"{IcpParams.min_axis_ratio:g}; 0: never, the paper's A.3)")
    add_settings_arguments(parser, StepSettings, STEP_OPTIONS)


def perception_settings(args):
    """Return `CellPerception`'s settings {name: value} of `add_perception_arguments`."""
    return {'icp_start_noise': math.radians(args.icp_start_noise),
            'icp_min_axis_ratio': args.icp_axis_ratio,
            'lost_imprint_cap': args.lost_imprint_cap,
            'goal_tolerance_deg': args.goal_tolerance_deg}


def node_parameters(task, params, goal, perception):
    """Return {node: {parameter: value}}: what the cell's nodes take to run as an experiment.

    `params`: the `ControllerParams`; `goal`: `goal_settings`; `perception`:
    `perception_settings`. The controller's `model` and `checkpoint` are each method's.
    """
    step = StepSettings(**{name: perception[name] for name in STEP_OPTIONS})
    return {'controller': {'task': task, f'{task}_press_force': goal['force'],
                           'lift_weight': goal['lift_weight'],
                           **dataclass_to_parameters(step), **dataclass_to_parameters(params)},
            'pose_estimator': {'start_noise_deg': math.degrees(perception['icp_start_noise']),
                               'min_axis_ratio': perception['icp_min_axis_ratio']}}


def through_nodes_controller(nodes, task, method, checkpoints=None):
    """Return the controller's parameters {name: value} for one execution through the nodes.

    `nodes`' (`node_parameters`) without the task and seed, which the loop sets (each run
    seeds its own controller, as in process), with `method`'s checkpoint from the folder
    `checkpoints` (None: the shipped one, which the node finds itself).
    """
    controller = {k: v for k, v in nodes['controller'].items() if k not in ('task', 'seed')}
    if checkpoints is not None and method != 'pseudo_random':
        controller['checkpoint'] = str(checkpoint_path(task, method, checkpoints))
    return controller


def add_placement_arguments(parser):
    """Add where the simulated cell stands in base_link (bubble_sim.placement).

    `--table-height M` and `--base-yaw-deg D`, by default `EXPERIMENT_PLACEMENT`, not the
    origin: every node of the cell then works in a base frame that is not the world's.
    """
    height, yaw = EXPERIMENT_PLACEMENT
    parser.add_argument('--table-height', type=float, default=height, metavar='M',
                        help=f"the table top's z in base_link (m; default {height:g})")
    parser.add_argument('--base-yaw-deg', type=float, default=yaw, metavar='D',
                        help=f'the base turned about z against the grasp plane (deg; default '
                             f'{yaw:g})')


def placement_settings(args):
    """Return `CellConfig`'s placement fields {name: value} of `add_placement_arguments`."""
    return {'table_height': args.table_height, 'base_yaw_deg': args.base_yaw_deg}


def add_goal_arguments(parser, task):
    """Add the task goal's settings that the experiments can switch off, at their defaults.

    `--press-force N`: the goal wrench's force from the surface; `--lift-weight W`: the
    lift-off penalty's weight (bubble_mppi.costs; 0 leaves the penalty out).
    """
    defaults = {f.name: f.default for f in dataclasses.fields(GOALS[task])}
    parser.add_argument('--press-force', type=float, default=defaults['force'], metavar='N',
                        help="the goal wrench's force from the surface (N; default "
                             f"{defaults['force']:g})")
    parser.add_argument('--lift-weight', type=float, default=defaults['lift_weight'],
                        metavar='W', help='the lift-off penalty per m^2 (0: none; default '
                                          f"{defaults['lift_weight']:g})")


def goal_settings(args):
    """Return the goal fields {name: value} that `add_goal_arguments`' options set."""
    return {'force': args.press_force, 'lift_weight': args.lift_weight}


def add_checkpoints_argument(parser):
    """Add `--checkpoints DIR`: the methods' checkpoints from DIR instead of the shipped ones."""
    parser.add_argument('--checkpoints', type=Path, metavar='DIR',
                        help="take each method's <task>_<method>.pt from DIR (e.g. the "
                        'data/models of make dynamics) instead of the shipped checkpoints')


def checkpoint_record(task, methods, checkpoints=None):
    """Return {method: {'path', 'sha256'}} of the checkpoints a run will load.

    Exits with one line if one is missing, before any run starts.
    """
    record = {}
    for method in methods:
        if method == 'pseudo_random':
            continue
        path = checkpoint_path(task, method, checkpoints)
        if not Path(path).is_file():
            sys.exit(f'error: no checkpoint {path} for the {method} method')
        record[method] = {'path': str(path),
                          'sha256': hashlib.sha256(Path(path).read_bytes()).hexdigest()}
    return record


def _start_worker(threads):
    torch.set_num_threads(threads)
    torch.set_grad_enabled(False)


# an experiment's journal of finished runs in its --out, while it runs (`run_all`)
JOURNAL = 'runs.jsonl'


def run_all(name, run, methods, tools, runs, jobs=1, journal=None, settings=None):
    """Return [run(method, tool id, run index)] over `each_run`'s order, in `jobs` processes.

    A progress bar on stderr counts the runs done of those planned, with the elapsed and
    remaining time; a line on stdout marks each method done. `run` must be a module-level
    function or a partial of one (it is sent to the workers). Each run builds its
    own seeded cell and controller, so a run's result does not depend on which process ran
    it. torch's threads are the same for every run, whatever `jobs`: the cores divided by
    the processes would make one process's reductions differ from two's; one thread each
    keeps them equal.

    journal: a JSON-lines file (`Journal`) each finished run is appended to, so that a
    stopped experiment resumes where it stopped: the runs it holds are not rerun. It is kept
    only for runs of the same `settings` (a JSON-able dict of everything a run depends on);
    one of other settings is an error, never overwritten.
    """
    keys = each_run(methods, tools, runs)
    record = Journal(journal, settings) if journal is not None else None
    done = record.load(keys) if record is not None else {}
    bar = _progress(name, len(keys))
    if done:
        bar.write(f'{name}: resuming, {len(done)} of {len(keys)} runs from {journal}',
                  file=sys.stdout)
    results = {}
    for key in keys:
        if key in done:
            results[key] = done[key]
            _advance(bar, key, results, methods)
    pending = [key for key in keys if key not in done]

    def finish(key, result):
        if record is not None:
            record.append(key, result)
        results[key] = result
        _advance(bar, key, results, methods)

    if jobs <= 1:
        threads, grad = torch.get_num_threads(), torch.is_grad_enabled()
        _start_worker(1)
        try:
            for key in pending:
                finish(key, run(*key))
        finally:
            torch.set_num_threads(threads)
            torch.set_grad_enabled(grad)
    elif pending:
        context = multiprocessing.get_context('spawn')  # no forked torch state
        with ProcessPoolExecutor(jobs, context, initializer=_start_worker,
                                 initargs=(1,)) as pool:
            for key, result in zip(pending, pool.map(run, *zip(*pending))):
                finish(key, result)
    bar.close()
    return [results[key] for key in keys]


class Journal:
    """The runs of one experiment as they finish, one JSON line each, after a settings line.

    path: the file (made with its folder where missing); settings: what every run of it
    depends on, which the first line holds and a resumed experiment must match.
    """

    def __init__(self, path, settings):
        self.path = Path(path)
        self.settings = json.loads(json.dumps(settings))  # as it reads back

    def load(self, keys):
        """Return {key: result} of the journal's runs among `keys` ({} for a new journal).

        Exits with one line where the journal holds runs of other settings. A last line
        cut short (the experiment killed while writing it) is dropped: that run reruns.
        """
        if not self.path.exists() or self.path.stat().st_size == 0:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text(json.dumps({'settings': self.settings}) + '\n')
            return {}
        lines = self.path.read_text().splitlines()
        try:
            header = json.loads(lines[0])['settings']
        except (json.JSONDecodeError, KeyError, TypeError):
            sys.exit(f'error: {self.path} is not a run journal; move it away to run here')
        if header != self.settings:
            changed = sorted(k for k in {*header, *self.settings}
                             if header.get(k) != self.settings.get(k))
            sys.exit(f'error: {self.path} holds runs of other settings ({", ".join(changed)} '
                     'differ); move it away or choose another --out to run these')
        done, wanted = {}, set(keys)
        kept = [lines[0]]
        for line in lines[1:]:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            key = tuple(entry['key'])
            if key in wanted:
                done[key] = entry['result']
            kept.append(line)
        if len(kept) != len(lines):  # rewrite without the cut line, so appends stay whole
            self.path.write_text('\n'.join(kept) + '\n')
        return done

    def append(self, key, result):
        with self.path.open('a') as stream:
            stream.write(json.dumps({'key': list(key), 'result': result}) + '\n')


def _progress(name, total):
    return tqdm(total=total, unit='run', desc=name, file=sys.stderr, dynamic_ncols=True)


def _advance(bar, key, results, methods):
    method = key[0]
    bar.set_postfix_str(f'{method}, {key[1]}')
    bar.update()
    done = [k for k in results if k[0] == method]
    if len(done) == bar.total // len(methods):
        bar.write(f'{method}: done ({bar.format_dict["elapsed"]:.0f} s)', file=sys.stdout)


def each_run(methods, tools, runs):
    """Return [(method, tool id, run index)] over every method, tool and run, in that order."""
    return [(m, t, r) for m in methods for t in tools for r in range(runs)]
