"""The replay report's figures (PNG, matplotlib's Agg backend: no display needed)."""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 - after choosing the backend
import numpy as np  # noqa: E402

SIDE_NAMES = ('left', 'right')


def write_figures(out, report, steps):
    """Write deformation.png, prediction.png and errors.png into the folder `out`."""
    _deformation(out / 'deformation.png', steps)
    if any('predicted_tactile' in t for t in report['transitions']):
        _prediction(out / 'prediction.png', report['transitions'])
    _errors(out / 'errors.png', report)


def _deformation(path, steps):
    shown = [steps[len(steps) // 4], steps[len(steps) // 2], steps[-1]]
    figure, axes = plt.subplots(2, len(shown), figsize=(4 * len(shown), 6), squeeze=False)
    for column, step in enumerate(shown):
        maps = 1e3 * step.signature.deformation.numpy()
        for row in range(2):
            image = axes[row, column].imshow(maps[row], cmap='viridis', vmin=0,
                                             vmax=max(1.0, maps.max()))
            axes[row, column].set_title(f'{SIDE_NAMES[row]}, t = {step.stamp_ns / 1e9:.1f} s')
            axes[row, column].axis('off')
    figure.colorbar(image, ax=axes, label='deformation (mm)')
    figure.savefig(path, dpi=80)
    plt.close(figure)


def _prediction(path, transitions):
    shown = [t for t in transitions if 'predicted_tactile' in t][:4]
    figure, axes = plt.subplots(len(shown), 4, figsize=(12, 2.6 * len(shown)), squeeze=False)
    for row, transition in enumerate(shown):
        predicted = 1e3 * np.asarray(transition['predicted_tactile'])
        recorded = 1e3 * np.asarray(transition['recorded_tactile'])
        top = max(1.0, predicted.max(), recorded.max())
        for side in range(2):
            for k, (name, maps) in enumerate((('predicted', predicted), ('recorded', recorded))):
                ax = axes[row, 2 * side + k]
                ax.imshow(maps[side], cmap='viridis', vmin=0, vmax=top)
                ax.set_title(f'step {transition["step"]}: {name} {SIDE_NAMES[side]}',
                             fontsize=8)
                ax.axis('off')
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)


def _errors(path, report):
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6))
    poses = [row for row in report['pose_errors'] if row['valid']]  # a pose to compare
    if poses:
        t0 = poses[0]['stamp_s']
        times = [p['stamp_s'] - t0 for p in poses]
        top.plot(times, [p['angle_error_deg'] for p in poses], label='angle (deg)')
        top.plot(times, [p['position_error_mm'] for p in poses], label='position (mm)')
        top.set_xlabel('time in bag (s)')
        top.legend()
    top.set_title('pose estimate against ground truth')
    transitions = report['transitions']
    steps = [t['step'] for t in transitions]
    bottom.plot(steps, [t.get('tactile_error_mm', np.nan) for t in transitions], 'o-',
                label='next tactile RMS (mm)')
    bottom.plot(steps, [t['wrench_error_n'] for t in transitions], 's-',
                label='next wrench RMS (N)')
    bottom.set_xlabel('action')
    bottom.set_title(f'{report["model"]} model: predicted against recorded next state')
    bottom.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)
