"""PNG plots of evaluation.Evaluation results (matplotlib, Agg backend: no display needed).

``plot_trajectories``: predicted marker paths (several labelled ones, e.g. nominal and
calibrated parameters) over the measured ground truth, in the world frame.
``plot_errors``: position (and heading) error over time for the same evaluations.
"""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

DPI = 110


def _save(figure, path):
    figure.tight_layout()
    figure.savefig(str(path), dpi=DPI)
    plt.close(figure)
    return str(path)


def plot_trajectories(path, evaluations, title, frame_id='world'):
    """PNG of ``{label: Evaluation}`` marker paths over the ground truth; returns path."""
    figure, axes = plt.subplots(figsize=(7.5, 6.5))
    truth = next(iter(evaluations.values()))
    axes.plot(truth.truth_x, truth.truth_y, '.', color='0.2', markersize=1.5,
              label='ground truth (OptiTrack marker)')
    for label, evaluation in evaluations.items():
        axes.plot(evaluation.path_x, evaluation.path_y, linewidth=1.2,
                  label='%s: RMSE %.3f m' % (label, evaluation.rmse))
    axes.plot(truth.truth_x[:1], truth.truth_y[:1], 'o', color='green', label='start')
    axes.set_aspect('equal', adjustable='datalim')
    axes.set_xlabel('x in %s (m)' % (frame_id or 'world'))
    axes.set_ylabel('y in %s (m)' % (frame_id or 'world'))
    axes.set_title(title)
    axes.grid(True, alpha=0.3)
    axes.legend(loc='best', fontsize='small')
    return _save(figure, path)


def plot_errors(path, evaluations, title):
    """PNG of position and heading error over time of ``{label: Evaluation}``; returns path."""
    figure, (position, heading) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    start = min(float(e.times[0]) for e in evaluations.values())
    for label, evaluation in evaluations.items():
        times = evaluation.times - start
        position.plot(times, evaluation.position_error, linewidth=0.8,
                      label='%s: RMSE %.3f m, final %.3f m'
                      % (label, evaluation.rmse, evaluation.final))
        heading.plot(times, np.degrees(evaluation.heading_error), linewidth=0.8,
                     label='%s: RMSE %.2f deg' % (label, np.degrees(evaluation.heading_rmse)))
    position.set_ylabel('position error (m)')
    position.set_title(title)
    heading.set_ylabel('heading error (deg)')
    heading.set_xlabel('time since the first ground-truth sample (s)')
    for axes in (position, heading):
        axes.grid(True, alpha=0.3)
        axes.legend(loc='upper left', fontsize='small')
    return _save(figure, path)
