"""`train`: fit the tactile autoencoder and every model from collector bags; report errors.

    train --bags data/train data/procedural --unseen data/unseen --held-out data/held_out \
          --out data/models

Bags are found under each given folder (any folder with a metadata.yaml) and grouped by
their task (the collector writes it into the bag). The tactile autoencoder is trained on
every task, then frozen; each learned model (membrane, linear, object_pose) is trained per
task, then the pose readout of the pivoting membrane and linear models; fixed and jacobian
need no training (`--dynamics-from DIR` reuses the dynamics of DIR's checkpoints and fits
only the readouts). `--readout-bags` adds bags that fit and validate the readouts only
(80/20 as the rest), such as pivoting from wider angles in hand (`dynamics_experiment
--readout-transitions`): the dynamics train on `--bags` alone, as the paper's. Every model
is written as a checkpoint `<out>/<task>_<kind>.pt`, and its validation errors, on held-out
transitions, on the unseen tools' bags and on the held-out families' bags
(bubble_sim.procedural), are printed and written to `<out>/report.json`; for pivoting, so
are the one-step turns in hand of the models that predict them without ICP
(training.evaluate_turns: RMS error, and the slope of the predicted on the recorded turn).
"""

import argparse
import json
import math
from pathlib import Path
import sys
import time

from bubble_dynamics.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from bubble_dynamics.dataset import DatasetError, load_transitions, Transitions
from bubble_dynamics.models import LEARNED, make_model, MODEL_KINDS, READOUT_KINDS
from bubble_dynamics.models import READOUT_TASKS
from bubble_dynamics.training import (AutoencoderModule, config_dict, DynamicsModule,
                                      evaluate, evaluate_readout, evaluate_turns, fit,
                                      fit_normalization, predicts_turns, ReadoutModule,
                                      TrainConfig)
from bubble_msgs_py.bag import BagError, BagReader
from bubble_msgs_py.bag.cell_bag import add_arguments, settings_from_arguments
import lightning as L

TACTILE_MODELS = ('membrane', 'linear', 'fixed')
# the transitions a model's errors are measured on: held out of its training, of the
# paper's unseen tools, of the procedural families held out
EVALUATIONS = ('validation', 'unseen', 'held_out')


def find_bags(folders):
    """Return {task: [bag folders]} of the bags under the folders."""
    by_task = {}
    for folder in folders:
        folder = Path(folder)
        if not folder.exists():
            raise SystemExit(f'error: {folder}: no such folder')
        bags = [p.parent for p in sorted(folder.rglob('metadata.yaml'))
                if not p.parent.name.endswith('.partial')]
        for bag in bags:
            with BagReader(bag) as reader:
                task = reader.custom_data.get('task')
            if task is None:
                raise SystemExit(f'error: {bag}: no task in the bag: not a collector bag')
            by_task.setdefault(task, []).append(bag)
    return by_task


def metrics(errors):
    """Return readable errors: RMS tactile (mm), wrench (N), tool pose (eq. 1, mm), grasp.

    The grasp pose's RMS error per component: position (mm), axis-angle rotation (deg).
    """
    out = {'wrench_rms_n': math.sqrt(errors['wrench']),
           'grasp_position_rms_mm': 1e3 * math.sqrt(errors['grasp_position']),
           'grasp_rotation_rms_deg': math.degrees(math.sqrt(errors['grasp_rotation']))}
    if 'tactile' in errors:
        out['tactile_rms_mm'] = 1e3 * math.sqrt(errors['tactile'])
    if 'tool_pose' in errors:
        out['tool_pose_rms_mm'] = 1e3 * math.sqrt(max(errors['tool_pose'], 0.0))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog='train', description=__doc__.split('\n')[0])
    parser.add_argument('--bags', nargs='+', required=True, help='folders of training bags')
    parser.add_argument('--readout-bags', nargs='*', default=[],
                        help='folders of bags that fit the pose readouts besides --bags, '
                        'and no dynamics')
    parser.add_argument('--unseen', nargs='*', default=[], help='folders of unseen-tool bags')
    parser.add_argument('--held-out', nargs='*', default=[],
                        help='folders of bags of tools of families that never train a model')
    parser.add_argument('--out', type=Path, required=True, help='output folder')
    parser.add_argument('--autoencoder-epochs', type=int, default=TrainConfig.autoencoder_epochs)
    parser.add_argument('--epochs', type=int, default=TrainConfig.dynamics_epochs)
    parser.add_argument('--readout-epochs', type=int, default=TrainConfig.readout_epochs,
                        help='epochs of the pose readout of the membrane and linear models')
    parser.add_argument('--batch-size', type=int, default=TrainConfig.batch_size)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--pose-weight', type=float, default=TrainConfig.pose_weight,
                        help='grasp-pose loss weight a3, per mm^2 and deg^2; > 0 trains and '
                        'applies the grasp-pose correction')
    parser.add_argument('--devices', default='auto', help="Lightning devices ('auto', 1, 2)")
    parser.add_argument('--no-progress', action='store_true')
    parser.add_argument('--autoencoder', type=Path,
                        help='reuse the frozen autoencoder of this checkpoint instead of '
                        'training one')
    parser.add_argument('--dynamics-from', type=Path, metavar='DIR',
                        help="reuse the learned models' dynamics of DIR's checkpoints "
                        '(<task>_<kind>.pt) instead of training them: only the pose '
                        'readouts are fitted')
    parser.add_argument('--models', nargs='+', default=list(MODEL_KINDS),
                        choices=MODEL_KINDS, help='the models to train and report')
    add_arguments(parser)
    args = parser.parse_args(argv)
    if args.dynamics_from and not args.autoencoder:
        parser.error('--dynamics-from needs --autoencoder: the autoencoder its checkpoints '
                     'were trained with')
    config = TrainConfig(autoencoder_epochs=args.autoencoder_epochs,
                         dynamics_epochs=args.epochs, readout_epochs=args.readout_epochs,
                         batch_size=args.batch_size,
                         seed=args.seed, pose_weight=args.pose_weight)
    L.seed_everything(config.seed, workers=True, verbose=False)
    start = time.monotonic()
    try:
        settings = settings_from_arguments(args)
        data = {task: load_transitions(bags, settings=settings)
                for task, bags in find_bags(args.bags).items()}
        readout_data = {task: load_transitions(bags, settings=settings)
                        for task, bags in find_bags(args.readout_bags).items()}
        tests = {name: {task: load_transitions(bags, settings=settings)
                        for task, bags in find_bags(folders).items()}
                 for name, folders in (('unseen', args.unseen), ('held_out', args.held_out))}
    except (DatasetError, BagError, ValueError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    if not data:
        print('error: no collector bags found', file=sys.stderr)
        return 1
    splits = {task: d.split(0.2, config.seed) for task, d in data.items()}
    readout_splits = {task: d.split(0.2, config.seed) for task, d in readout_data.items()
                      if task in data}
    for task, (train, validation) in splits.items():
        counts = {name: len(test[task]) if task in test else 0 for name, test in tests.items()}
        extra = (f', {len(readout_data[task])} more for the readouts' if task in readout_splits
                 else '')
        print(f'{task}: {len(train)} training, {len(validation)} validation, '
              f'{counts["unseen"]} unseen-tool, {counts["held_out"]} held-out-family '
              f'transitions{extra} ({time.monotonic() - start:.0f} s to load)', flush=True)

    out, progress = args.out, not args.no_progress
    every_train = Transitions.concatenate([s[0] for s in splits.values()])
    every_val = Transitions.concatenate([s[1] for s in splits.values()])
    if args.autoencoder:
        try:
            autoencoder = load_checkpoint(args.autoencoder, readout=False)[0].autoencoder
        except CheckpointError as err:
            print(f'error: {err}', file=sys.stderr)
            return 1
        if autoencoder is None:
            print(f'error: {args.autoencoder}: holds no autoencoder', file=sys.stderr)
            return 1
    else:
        autoencoder = fit(AutoencoderModule(fit_normalization(every_train), config),
                          every_train, every_val, config.autoencoder_epochs, out,
                          'autoencoder', config, args.devices, progress).autoencoder
    autoencoder = autoencoder.cpu().eval()
    report = {'config': config_dict(config), 'tasks': {}}
    for task, (train, validation) in splits.items():
        normalization = fit_normalization(train)
        # the readouts' (train, validation): the dynamics' and the readout bags'
        readout_train, readout_validation = (
            (train, validation) if task not in readout_splits else
            [Transitions.concatenate(pair) for pair in zip((train, validation),
                                                           readout_splits[task])])
        posed = int((~readout_train.tool_pose.isnan().any(-1)).sum())  # with a tool pose
        rows = {}
        for kind in args.models:
            encoder = autoencoder if kind in TACTILE_MODELS else None
            trained = config_dict(config)
            if kind in LEARNED and args.dynamics_from:
                try:
                    model, content = load_checkpoint(args.dynamics_from / f'{task}_{kind}.pt',
                                                     kind=kind, task=task, readout=False)
                except CheckpointError as err:
                    print(f'error: {err}', file=sys.stderr)
                    return 1
                trained = {**content['config'], 'readout_epochs': config.readout_epochs}
            elif kind in LEARNED:
                module = fit(DynamicsModule(kind, normalization, train.models, encoder,
                                            config), train, validation,
                             config.dynamics_epochs, out, f'{task}_{kind}', config,
                             args.devices, progress)
                model = module.model.cpu()
            else:
                model = make_model(kind, encoder, normalization)
            if kind in READOUT_KINDS and task in READOUT_TASKS and not posed:
                print(f'{task} {kind}: no tool pose recorded in the training bags, so no pose '
                      'readout', flush=True)
            elif kind in READOUT_KINDS and task in READOUT_TASKS:
                model = fit(ReadoutModule(model, readout_train.models, config), readout_train,
                            readout_validation, config.readout_epochs, out,
                            f'{task}_{kind}_readout', config, args.devices, progress).model.cpu()
            row = {'validation': metrics(evaluate(model, validation.models, validation))}
            for name, test in tests.items():
                if task in test:
                    row[name] = metrics(evaluate(model, test[task].models, test[task]))
            tested = [(name, test[task]) for name, test in tests.items() if task in test]
            if model.readout is not None:
                for name, transitions in [('validation', readout_validation), *tested]:
                    row[name]['readout_angle_rms_deg'] = evaluate_readout(
                        model, transitions.models, transitions)
            # on the dynamics' own validation set, like their errors above, for every model
            if task in READOUT_TASKS and predicts_turns(model):
                for name, transitions in [('validation', validation), *tested]:
                    row[name].update(evaluate_turns(model, transitions.models, transitions))
            save_checkpoint(out / f'{task}_{kind}.pt', model, task, trained, row)
            rows[kind] = row
            print(f'{task} {kind}: {json.dumps(row)}', flush=True)
        report['tasks'][task] = rows
    report['seconds'] = time.monotonic() - start
    (out / 'report.json').write_text(json.dumps(report, indent=2))
    print_report(report)
    return 0


def print_report(report):
    """Print the validation errors of every model, and the membrane model's margins."""
    for task, rows in report['tasks'].items():
        sets = [s for s in EVALUATIONS if any(s in row for row in rows.values())]
        print(f'\n{task}: RMS error of the next state ({" | ".join(sets)})')
        width = 9 * len(sets) + 1  # '0.1234 | ' per set
        print(f'{"model":12s} ' + ' '.join(f'{h:>{width}s}' for h in (
            'tactile mm', 'wrench N', 'tool pose mm', 'grasp mm', 'grasp deg')))
        for kind, row in rows.items():
            cells = []
            for key in ('tactile_rms_mm', 'wrench_rms_n', 'tool_pose_rms_mm',
                        'grasp_position_rms_mm', 'grasp_rotation_rms_deg'):
                values = [row[s].get(key) if s in row else None for s in sets]
                cells.append(' | '.join('-' if v is None else f'{v:.4f}' for v in values))
            print(f'{kind:12s} ' + ' '.join(f'{c:>{width}s}' for c in cells))
        turning = {kind: row for kind, row in rows.items()
                   if 'turn_rms_deg' in row.get('validation', {})}
        if turning:
            print(f'\n{task}: one-step turn in hand, RMS error (deg) and slope of the '
                  f'predicted on the recorded turn ({" | ".join(sets)})')
            for kind, row in turning.items():
                cells = [' | '.join('-' if s not in row else f'{row[s][key]:.2f}' for s in sets)
                         for key in ('turn_rms_deg', 'turn_slope')]
                print(f'{kind:12s} ' + ' '.join(f'{c:>{width}s}' for c in cells))
        if 'membrane' not in rows:
            continue
        membrane = rows['membrane']['validation']
        for other in ('fixed', 'linear'):
            if other not in rows:
                continue
            base = rows[other]['validation']
            gains = [f'{100 * (1 - membrane[k] / base[k]):.0f}% lower {k.split("_")[0]} error'
                     for k in ('tactile_rms_mm', 'wrench_rms_n')]
            print(f'membrane vs {other}: ' + ', '.join(gains))
    print(f'\ntrained in {report["seconds"] / 60:.1f} min')


if __name__ == '__main__':
    raise SystemExit(main())
