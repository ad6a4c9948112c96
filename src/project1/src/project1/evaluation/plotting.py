"""PNG plots of evaluation.Evaluation results (matplotlib, Agg backend: no display needed).

``plot_trajectories``: predicted marker paths (several labelled ones, e.g. nominal and
calibrated parameters) over the measured ground truth, in the world frame.
``plot_errors``: position and heading error over time for the same evaluations.

Several series often lie on top of each other (where the parameters hardly matter, e.g.
at rest or on a straight run): each is drawn narrower than the one before it and on top
of it, so that an earlier one shows as a wide band around a later one instead of being
hidden. Ground-truth dropouts (the marker lost, its held poses left out) are drawn and
named in the legend: nothing is compared there, so the errors' lines break.
"""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

DPI = 110
DROPOUT = 0.1  # s without a usable ground-truth sample that counts as a dropout
WIDEST, NARROWEST = 3.0, 0.8  # line widths of the first and the last series


def _save(figure, path):
    figure.tight_layout()
    figure.savefig(str(path), dpi=DPI)
    plt.close(figure)
    return str(path)


def _widths(count, widest=WIDEST, narrowest=NARROWEST):
    if count == 1:
        return [narrowest + 0.4]
    return list(np.linspace(widest, narrowest, count))


def dropouts(times, longer_than=DROPOUT):
    """(start, end) of the gaps between consecutive samples longer than ``longer_than``."""
    times = np.asarray(times, dtype=float)
    gaps = np.flatnonzero(np.diff(times) > longer_than)
    return list(zip(times[gaps], times[gaps + 1]))


def _broken(times, values, longer_than=DROPOUT):
    """``times``, ``values`` with a NaN inserted in each dropout, so that no line spans it."""
    gaps = np.flatnonzero(np.diff(times) > longer_than) + 1
    return (np.insert(np.asarray(times, float), gaps, np.nan),
            np.insert(np.asarray(values, float), gaps, np.nan))


def _dropout_label(spans):
    total = sum(end - start for start, end in spans)
    return ('ground-truth dropout: no sample for over %g s, marker lost (%d, %.1f s in all); '
            'nothing compared' % (DROPOUT, len(spans), total))


def plot_trajectories(path, evaluations, title, frame_id='world'):
    """PNG of ``{label: Evaluation}`` marker paths over the ground truth; returns path."""
    figure, axes = plt.subplots(figsize=(7.5, 7.5))
    truth = next(iter(evaluations.values()))
    axes.plot(truth.truth_x, truth.truth_y, '.', color='0.2', markersize=1.5, zorder=3,
              label='ground truth (OptiTrack marker): one dot per sample')
    spans = dropouts(truth.times)
    if spans:
        # each dropout as a dotted segment from the last sample before it to the first after
        index = np.flatnonzero(np.diff(truth.times) > DROPOUT)
        x = np.stack([truth.truth_x[index], truth.truth_x[index + 1],
                      np.full(len(index), np.nan)], axis=1).ravel()
        y = np.stack([truth.truth_y[index], truth.truth_y[index + 1],
                      np.full(len(index), np.nan)], axis=1).ravel()
        axes.plot(x, y, ':', color='red', linewidth=1.0, zorder=4,
                  label=_dropout_label(spans))
    for k, ((label, evaluation), width) in enumerate(zip(evaluations.items(),
                                                         _widths(len(evaluations), 2.6))):
        axes.plot(evaluation.path_x, evaluation.path_y, linewidth=width, zorder=5 + k,
                  label='%s: RMSE %.3f m' % (label, evaluation.rmse))
    axes.plot(truth.truth_x[:1], truth.truth_y[:1], 'o', color='green', zorder=20,
              label='start')
    axes.set_aspect('equal', adjustable='datalim')
    axes.set_xlabel('x in %s (m)' % (frame_id or 'world'))
    axes.set_ylabel('y in %s (m)' % (frame_id or 'world'))
    axes.set_title(title)
    axes.grid(True, alpha=0.3)
    # below the axes: inside, it hides a part of some path
    axes.legend(loc='upper center', bbox_to_anchor=(0.5, -0.09), fontsize='small')
    return _save(figure, path)


def plot_errors(path, evaluations, title):
    """PNG of position and heading error over time of ``{label: Evaluation}``; returns path."""
    figure, (position, heading) = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True)
    start = min(float(e.times[0]) for e in evaluations.values())
    spans = dropouts(next(iter(evaluations.values())).times)
    for axes in (position, heading):
        for k, (begin, end) in enumerate(spans):
            axes.axvspan(begin - start, end - start, color='0.85', linewidth=0, zorder=1,
                         label=_dropout_label(spans) if k == 0 else None)
    for k, ((label, evaluation), width) in enumerate(zip(evaluations.items(),
                                                         _widths(len(evaluations)))):
        times = evaluation.times - start
        position.plot(*_broken(times, evaluation.position_error), linewidth=width,
                      zorder=3 + k, label='%s: position RMSE %.3f m, final %.3f m; heading '
                      'RMSE %.2f deg' % (label, evaluation.rmse, evaluation.final,
                                         np.degrees(evaluation.heading_rmse)))
        heading.plot(*_broken(times, np.degrees(evaluation.heading_error)), linewidth=width,
                     zorder=3 + k)
    position.set_ylabel('position error (m)')
    position.set_title(title)
    heading.set_ylabel('heading error (deg)')
    heading.set_xlabel('time since the first ground-truth sample (s)')
    for axes in (position, heading):
        axes.grid(True, alpha=0.3)
    # one legend for both panels, below them: inside, it hides a part of some line
    heading.legend(*position.get_legend_handles_labels(), loc='upper center',
                   bbox_to_anchor=(0.5, -0.2), fontsize='small')
    return _save(figure, path)


def plot_noise_consistency(path, title, update_times, normalised, times, truth_x, truth_y,
                           path_x, path_y, ellipses, centres):
    """The odometry noise model against the ground truth, one PNG: above, the amcl updates'
    errors over their claimed standard deviations (along, across, heading) with the 95 %
    band; below, the odometry over the ground truth with the 95 % ellipses of the position
    covariance gained since the start (``ellipses`` (k, 3): xx, xy, yy at ``centres`` (k, 2))."""
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 10),
                                         gridspec_kw={'height_ratios': [1, 2]})
    for values, label, marker in zip(normalised, ('along', 'across', 'heading'), 'o^s'):
        top.plot(update_times, values, marker, markersize=3, label=label)
    top.axhspan(-1.96, 1.96, color='0.9', label='95 % (|error| < 1.96 sigma)')
    top.set_xlabel('time (s)')
    top.set_ylabel('error / sigma')
    top.set_title('%s: errors at amcl updates over the noise model\'s sigma' % title)
    top.legend(loc='upper right', fontsize=8, ncol=2)
    bottom.plot(truth_x, truth_y, '.', color='0.5', markersize=1, label='ground truth (marker)')
    bottom.plot(path_x, path_y, '-', color='C0', linewidth=1, label='odometry')
    angles = np.linspace(0.0, 2.0 * np.pi, 60)
    scale = np.sqrt(5.991464547107979)  # 95 % of a 2-d normal
    for k, ((xx, xy, yy), (cx, cy)) in enumerate(zip(ellipses, centres)):
        values, vectors = np.linalg.eigh(np.array([[xx, xy], [xy, yy]]))
        unit = np.stack([np.cos(angles), np.sin(angles)])
        points = vectors @ (np.sqrt(np.maximum(values, 0.0))[:, None] * unit) * scale
        bottom.plot(cx + points[0], cy + points[1], '-', color='C3', linewidth=0.8,
                    label='95 % ellipse of the odometry' if k == 0 else None)
    bottom.set_aspect('equal', adjustable='datalim')
    bottom.set_xlabel('x (m)')
    bottom.set_ylabel('y (m)')
    bottom.legend(loc='best', fontsize=8)
    return _save(figure, path)
