"""The replay report's figures (PNG, matplotlib's Agg backend: no display needed).

Times are seconds since the bag's start (its first message's log time); every image grid
has a colour bar in millimetres.
"""

from bubble_msgs_py.bag import BagError, BagReader
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 - after choosing the backend
import numpy as np  # noqa: E402

SIDE_NAMES = ('left', 'right')


def write_figures(out, report, steps):
    """Write deformation.png, prediction.png and errors.png into the folder `out`."""
    start_s = _bag_start_s(report, steps)
    _deformation(out / 'deformation.png', steps, start_s)
    if any('predicted_tactile' in t for t in report['transitions']):
        _prediction(out / 'prediction.png', report['transitions'], start_s)
    _errors(out / 'errors.png', report, start_s)


def _bag_start_s(report, steps):
    """Return the bag's start (s, the clock of its stamps): its first message's log time.

    Falls back to the first depth pair's stamp when the bag cannot be opened again.
    """
    try:
        with BagReader(report['bag']) as reader:
            return reader.time_span_ns[0] / 1e9
    except (BagError, OSError, KeyError):
        return steps[0].stamp_ns / 1e9


def _deformation(path, steps, start_s):
    shown = [steps[len(steps) // 4], steps[len(steps) // 2], steps[-1]]
    figure, axes = plt.subplots(2, len(shown), figsize=(4 * len(shown), 5.4), squeeze=False,
                                layout='constrained')
    top = max(1.0, max(1e3 * float(s.signature.deformation.max()) for s in shown))
    for column, step in enumerate(shown):
        maps = 1e3 * step.signature.deformation.numpy()
        for row in range(2):
            image = axes[row, column].imshow(maps[row], cmap='viridis', vmin=0, vmax=top)
            axes[row, column].set_title(
                f'{SIDE_NAMES[row]}, t = {step.stamp_ns / 1e9 - start_s:.1f} s')
            axes[row, column].axis('off')
    figure.colorbar(image, ax=axes, label='deformation (mm)', shrink=0.8)
    figure.suptitle("membrane deformation (t: time since the bag's start)")
    figure.savefig(path, dpi=80)
    plt.close(figure)


def _prediction(path, transitions, start_s):
    shown = [t for t in transitions if 'predicted_tactile' in t][:4]
    figure, axes = plt.subplots(len(shown), 4, figsize=(13, 2.6 * len(shown)), squeeze=False,
                                layout='constrained')
    for row, transition in enumerate(shown):
        predicted = 1e3 * np.asarray(transition['predicted_tactile'])
        recorded = 1e3 * np.asarray(transition['recorded_tactile'])
        top = max(1.0, predicted.max(), recorded.max())
        t = transition['stamp_s'] - start_s
        for side in range(2):
            for k, (name, maps) in enumerate((('predicted', predicted), ('recorded', recorded))):
                ax = axes[row, 2 * side + k]
                image = ax.imshow(maps[side], cmap='viridis', vmin=0, vmax=top)
                ax.set_title(f'action {transition["step"]} (t = {t:.1f} s): {name} '
                             f'{SIDE_NAMES[side]}', fontsize=8)
                ax.axis('off')
        # one scale per row: its four maps share vmin and vmax
        figure.colorbar(image, ax=axes[row, :], label='tactile (mm)', shrink=0.9)
    figure.suptitle('next tactile map after each action: predicted against recorded')
    figure.savefig(path, dpi=80)
    plt.close(figure)


def _errors(path, report, start_s):
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6))
    poses = [row for row in report['pose_errors'] if row['valid']]  # a pose to compare
    if poses:
        times = [p['stamp_s'] - start_s for p in poses]
        top.plot(times, [p['angle_error_deg'] for p in poses], label='angle (deg)')
        top.plot(times, [p['position_error_mm'] for p in poses], label='position (mm)')
        top.set_ylabel('error')
        top.set_title('pose estimate against ground truth')
    else:  # no ground truth: the live estimate itself
        estimates = [row for row in report['estimates'] if row['valid']]
        times = [e['stamp_s'] - start_s for e in estimates]
        top.plot(times, [e['angle_deg'] for e in estimates], label='tool angle (deg)')
        top.plot(times, [e['y_mm'] for e in estimates], label='y (mm)')
        top.plot(times, [e['z_mm'] for e in estimates], label='z (mm)')
        top.set_ylabel('estimate')
        top.set_title('live pose estimate (no ground truth in this bag)')
    if top.lines:
        top.legend()
    top.set_xlabel("time since the bag's start (s)")
    transitions = report['transitions']
    steps = [t['step'] for t in transitions]
    bottom.plot(steps, [t.get('tactile_error_mm', np.nan) for t in transitions], 'o-',
                label='next tactile RMS (mm)')
    bottom.plot(steps, [t['wrench_error_n'] for t in transitions], 's-',
                label='next wrench RMS (N)')
    bottom.set_xlabel('action (in the order of the bag)')
    bottom.set_ylabel('RMS error')
    bottom.set_title(f'{report["model"]} model: predicted against recorded next state')
    bottom.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)
