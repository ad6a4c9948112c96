"""A bag's odometry against its ground truth: the evaluations behind the ``evaluate``
command (project1.tools.evaluate) and the demo's report.

A bag's /odom is evaluated as recorded, or the odometry is computed from its wheel topic by
the node's own pipeline (project1.core.pipeline) for each subject (parameters and method).
The errors are project1.evaluation.metrics's: odom aligned to the world on the first
ground-truth pose through the marker extrinsics, the marker pose predicted and compared at
each ground-truth sample; relative errors over pairs of samples 1 s and 1 m apart. Outputs:
the report's lines, trajectory and error PNGs, and TUM files of the compared poses. The
messages are read in their wire format (project1.bags.wire): no ROS package is needed.
"""

import math
import os
from dataclasses import dataclass, field

import numpy as np

from project1.bags.access import bag_name, open_raw_bag
from project1.bags.course import (
    POSE_TYPE,
    UNDECODABLE,
    WHEEL_TYPE,
    PoseCollector,
    check_definition,
    check_topic,
    decode_message,
    no_usable_messages,
)
from project1.bags.message_types import JOINT_STATE, ODOMETRY, POSE_STAMPED
from project1.bags.wire import JointStateReader, OdometryReader, PoseStampedReader, WireError
from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics, yaw_from_quaternion
from project1.core.integration import IntegrationMethod
from project1.core.interface import ODOM_TOPIC, POSE_TOPIC, WHEEL_TOPIC
from project1.core.pipeline import OdometryPipeline
from project1.core.stamps import seconds
from project1.evaluation.metrics import (
    EvaluationError,
    Trajectory,
    evaluate,
    ground_truth_samples,
    increasing_stamps,
    marker_poses,
    relative_error,
    write_tum,
)

ODOM_TYPE = 'nav_msgs/Odometry'
RELATIVE_SECONDS = 1.0
RELATIVE_METRES = 1.0
NOMINAL = 'nominal'
METHOD_NAMES = {IntegrationMethod.EULER: 'Euler', IntegrationMethod.RK: 'RK',
                IntegrationMethod.EXACT: 'Exact'}


def odometry_label(parameters, method):
    """How tables and plot legends name a computed odometry: 'nominal, Euler'."""
    return '%s, %s' % (parameters, METHOD_NAMES[IntegrationMethod.parse(method)])


@dataclass
class Subject:
    """One odometry to evaluate: the node's pipeline with ``config`` (an OdometryNodeConfig)
    run over the wheel topic, or the bag's recorded odometry topic when None; compared
    through ``extrinsics``. ``parameters`` names the geometry ('nominal', a params file's
    name)."""

    label: str
    config: object = None
    extrinsics: GroundTruthExtrinsics = field(default_factory=GroundTruthExtrinsics)
    parameters: str = NOMINAL
    compared_only: bool = False  # the nominal beside a params file: no TUM files for it


@dataclass
class BagEvaluation:
    """What ``evaluate_subjects`` found for one Subject."""

    label: str
    evaluation: object        # evaluation.Evaluation
    per_second: object        # evaluation.RelativeError over RELATIVE_SECONDS
    per_metre: object         # evaluation.RelativeError over RELATIVE_METRES
    source: str               # e.g. '/odom of the bag (2871 poses)'
    ground_truth_messages: int
    frame_id: str
    extrinsics: GroundTruthExtrinsics
    compared_only: bool = False
    method: IntegrationMethod = None  # of a computed odometry


class _OdometryRun:
    """A Subject's OdometryPipeline fed the wheel messages: its poses and skips."""

    def __init__(self, subject):
        self.subject = subject
        self.pipeline = OdometryPipeline(subject.config)
        self.rows = []

    def update(self, fields):
        """One JointState's (stamp ns, names, position, velocity), or the WireError of one
        that does not decode (skipped, as the node skips it)."""
        if isinstance(fields, WireError):
            self.pipeline.malformed('it does not deserialise as sensor_msgs/JointState (%s)'
                                    % fields)
            return
        output = self.pipeline.wheel_states(*fields)
        if output is not None:
            self.rows.append((seconds(output.stamp), output.x, output.y, output.theta))

    def skipped(self):
        counts = self.pipeline.counts
        skipped = {reason.value: n for reason, n in counts.skipped.items() if n}
        if counts.malformed:
            skipped[UNDECODABLE] = counts.malformed
        return skipped

    def trajectory(self, path, wheel_topic):
        if not self.rows:
            raise no_usable_messages(path, wheel_topic, self.skipped())
        rows = np.asarray(self.rows, dtype=float)
        rows = rows[increasing_stamps(rows[:, 0])]
        return Trajectory(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3])

    def source(self, wheel_topic, poses):
        config = self.subject.config
        geometry = config.geometry
        text = '%s integrated with %s parameters (%s, r=%.6f l=%.5f w=%.5f N=%.4f T=%.3f, ' \
               'velocities from %s; %d poses)' % (
                   wheel_topic, 'the ' + NOMINAL if self.subject.parameters == NOMINAL
                   else self.subject.parameters + "'s", METHOD_NAMES[config.method],
                   geometry.wheel_radius, geometry.wheel_position_x, geometry.wheel_position_y,
                   geometry.encoder_cpr, geometry.gear_ratio, config.velocity_source.value,
                   poses)
        skipped = ', '.join('%d %s' % (n, why) for why, n in self.skipped().items())
        return text + ('; wheel messages skipped: %s' % skipped if skipped else '')


def _odometry_row(fields):
    """(stamp s, x, y, yaw) of an OdometryReader's fields."""
    stamp, _, _, x, y, _, qx, qy, qz, qw = fields
    return (seconds(stamp), x, y, float(yaw_from_quaternion(qx, qy, qz, qw)))


def _recorded_trajectory(path, rows, topic):
    """Trajectory of the bag's nav_msgs/Odometry rows (stamps strictly increasing)."""
    rows = np.asarray(rows, dtype=float).reshape(-1, 4)
    rows = rows[increasing_stamps(rows[:, 0])]  # a set_pose output may repeat a stamp
    if not np.all(np.isfinite(rows)):
        raise EvaluationError('%s: %s contains NaN or infinity' % (path, topic))
    return Trajectory(rows[:, 0], rows[:, 1], rows[:, 2], np.unwrap(rows[:, 3]))


def evaluate_subjects(bag, subjects, odom_topic=ODOM_TOPIC, wheel_topic=WHEEL_TOPIC,
                      pose_topic=POSE_TOPIC, progress=None):
    """[BagEvaluation] of each Subject, in order, over an open bag reader
    (bags.access.open_raw_bag), read once: CourseBagError or EvaluationError in one line.
    ``progress``: the reader's callable."""
    path = bag.path
    types = bag.topic_types()
    check_topic(path, types, pose_topic, POSE_TYPE, required=True)
    check_definition(path, bag, pose_topic, POSE_STAMPED)
    topics = [pose_topic]
    if any(subject.config is None for subject in subjects):
        check_topic(path, types, odom_topic, ODOM_TYPE, required=True)
        check_definition(path, bag, odom_topic, ODOMETRY)
        topics.append(odom_topic)
    runs = [_OdometryRun(subject) for subject in subjects if subject.config is not None]
    if runs:
        check_topic(path, types, wheel_topic, WHEEL_TYPE, required=True)
        check_definition(path, bag, wheel_topic, JOINT_STATE)
        topics.append(wheel_topic)
    poses = PoseCollector()
    recorded = []
    joint_states = JointStateReader()
    read_pose, read_odometry = PoseStampedReader().read, OdometryReader().read
    for message in bag.messages(topics, progress):
        topic = message.connection.topic
        if topic == pose_topic:
            poses.add(*decode_message(path, message, read_pose))
        elif topic == wheel_topic:
            try:
                fields = joint_states.read(message.data)
            except WireError as error:
                fields = error
            for run in runs:
                run.update(fields)
        else:
            recorded.append(_odometry_row(decode_message(path, message, read_odometry)))
    if not poses.rows:
        raise EvaluationError('%s: no usable %s message: nothing to evaluate against'
                              % (path, pose_topic))
    ground_truth = ground_truth_samples(poses.series())
    results = []
    for subject in subjects:
        if subject.config is None:
            trajectory = _recorded_trajectory(path, recorded, odom_topic)
            source = '%s of the bag (%d poses)' % (odom_topic, len(trajectory.stamps))
        else:
            run = runs.pop(0)
            trajectory = run.trajectory(path, wheel_topic)
            source = run.source(wheel_topic, len(trajectory.stamps))
        evaluation = evaluate(trajectory, ground_truth, subject.extrinsics)
        results.append(BagEvaluation(
            subject.label, evaluation, relative_error(evaluation, RELATIVE_SECONDS, 's'),
            relative_error(evaluation, RELATIVE_METRES, 'm'), source,
            len(poses.rows) + poses.non_finite, ground_truth.frame_id, subject.extrinsics,
            subject.compared_only, subject.config.method if subject.config else None))
    return results


def evaluate_bag(path, config=None, extrinsics=None, recompute=False, odom_topic=ODOM_TOPIC,
                 wheel_topic=WHEEL_TOPIC, pose_topic=POSE_TOPIC, progress=None,
                 parameters=NOMINAL):
    """BagEvaluation of one odometry through ``extrinsics``: the bag's ``odom_topic`` if it
    has one and not ``recompute``, else the node's pipeline with ``config`` (an
    OdometryNodeConfig; nominal if None, its geometry named ``parameters``) run over its
    wheel messages."""
    extrinsics = extrinsics or GroundTruthExtrinsics()
    with open_raw_bag(path) as bag:
        if not recompute and check_topic(path, bag.topic_types(), odom_topic, ODOM_TYPE,
                                         required=False):
            subject = Subject('%s of the bag' % odom_topic, None, extrinsics)
        else:
            config = config or OdometryNodeConfig()
            subject = Subject(odometry_label(parameters, config.method), config, extrinsics,
                              parameters)
        return evaluate_subjects(bag, [subject], odom_topic, wheel_topic, pose_topic,
                                 progress)[0]


# --- the report -------------------------------------------------------------------------

def _extrinsics_text(extrinsics):
    return ('marker (%.4f, %.4f) m in base_link, yaw offset %.4f rad, time offset %.4f s'
            % (extrinsics.marker_x, extrinsics.marker_y, extrinsics.yaw_offset,
               extrinsics.time_offset))


def _table_rows(result):
    """(row label, text) of one BagEvaluation's figures."""
    e = result.evaluation
    rows = [
        ('ATE position RMSE (m)', '%.4f' % e.rmse),
        ('ATE position mean (m)', '%.4f' % e.mean),
        ('ATE position median (m)', '%.4f' % e.median),
        ('ATE position max (m)', '%.4f' % e.max),
        ('ATE position final (m)', '%.4f' % e.final),
        ('heading RMSE (deg)', '%.3f' % math.degrees(e.heading_rmse)),
        ('distance travelled (m)', '%.3f' % e.distance),
        ('final error per metre travelled (%)', '%.2f' % (100.0 * e.final_per_metre)),
    ]
    for relative in (result.per_metre, result.per_second):
        label = 'relative error over %g %s' % (relative.delta, relative.unit)
        rows += [('%s: RMSE (m)' % label, '%.4f' % relative.rmse),
                 ('%s: mean (m)' % label, '%.4f' % relative.mean),
                 ('%s: heading RMSE (deg)' % label,
                  '%.3f' % math.degrees(relative.rotation_rmse)),
                 ('%s: pairs' % label, '%d' % relative.pairs)]
    return rows


def _ground_truth_text(result):
    e = result.evaluation
    excluded = ', '.join('%d %s' % (n, why) for why, n in e.excluded.items())
    return '%d messages, %d samples compared%s; alignment on the first %d samples' % (
        result.ground_truth_messages, e.samples,
        ' (left out: %s)' % excluded if excluded else '', e.anchor_samples)


def _described(name, results, describe):
    """'NAME: TEXT' when every result has the same TEXT, else a line per result."""
    texts = [describe(result) for result in results]
    if len(set(texts)) == 1:
        return ['%s: %s' % (name, texts[0])]
    return ['%s:' % name] + ['  %s: %s' % (result.label, text)
                             for result, text in zip(results, texts)]


def report_lines(results):
    """What each odometry is, and the table of errors: one column per BagEvaluation."""
    if isinstance(results, BagEvaluation):
        results = [results]
    lines = _described('odometry', results, lambda result: result.source)
    lines += _described('ground truth', results, _ground_truth_text)
    lines += _described('extrinsics', results, lambda result: _extrinsics_text(result.extrinsics))
    columns = [[text for _, text in _table_rows(result)] for result in results]
    widths = [max(12, len(result.label)) for result in results]
    lines += ['', '%-42s' % 'error of the OptiTrack marker pose' + ''.join(
        '  %*s' % (width, result.label) for width, result in zip(widths, results))]
    for k, (label, _) in enumerate(_table_rows(results[0])):
        lines.append('%-42s' % label + ''.join('  %*s' % (width, column[k])
                                               for width, column in zip(widths, columns)))
    improvements = _improvement_lines(results)
    return lines + ([''] + improvements if improvements else [])


def _improvement_lines(results):
    """'P.yaml, Euler: ATE RMSE 1.3914 m with the nominal parameters -> 0.2347 m (5.9x
    smaller)' for each odometry with a nominal comparison of the same method."""
    nominal = {result.method: result for result in results if result.compared_only}
    lines = []
    for result in results:
        before = nominal.get(result.method)
        if result.compared_only or before is None:
            continue
        was, now = before.evaluation.rmse, result.evaluation.rmse
        change = '%.1fx smaller' % (was / now) if was >= now else '%.1fx larger' % (now / was)
        lines.append('%s: ATE RMSE %.4f m with the nominal parameters -> %.4f m (%s)'
                     % (result.label, was, now, change))
    return lines


# --- output files ----------------------------------------------------------------------------

def output_paths(directory, bag_path):
    stem = os.path.join(directory, os.path.splitext(bag_name(bag_path))[0])
    return {'trajectory': stem + '_trajectory.png', 'errors': stem + '_errors.png',
            'groundtruth': stem + '_groundtruth.tum', 'odometry': stem + '_odometry.tum'}


def write_tum_files(paths, evaluation, odometry_path=None):
    """The compared poses: measured and predicted marker poses at the samples (the
    predicted ones to ``odometry_path``, default paths['odometry'])."""
    truth, predicted = marker_poses(evaluation)
    write_tum(paths['groundtruth'], evaluation.times, *truth)
    write_tum(odometry_path or paths['odometry'], evaluation.times, *predicted)
    return [paths['groundtruth'], odometry_path or paths['odometry']]


def write_tum_outputs(paths, results):
    """TUM files of the evaluated (not compared-only) odometries; the paths written. The
    ground truth is the same for all of them (the same samples and extrinsics)."""
    main = [result for result in results if not result.compared_only]
    if len(main) == 1:
        return write_tum_files(paths, main[0].evaluation)
    written = [paths['groundtruth']]
    truth, _ = marker_poses(main[0].evaluation)
    write_tum(paths['groundtruth'], main[0].evaluation.times, *truth)
    for result in main:
        path = '%s_%s.tum' % (paths['odometry'][:-len('.tum')], result.method.name.lower())
        write_tum(path, result.evaluation.times, *marker_poses(result.evaluation)[1])
        written.append(path)
    return written


def write_plots(paths, evaluations, name, frame_id='world', what='odometry'):
    """Trajectory and error PNGs (``output_paths``) of {label: Evaluation} for the bag called
    ``name``; the titles call the odometry ``what``."""
    from project1.evaluation.plotting import (  # matplotlib: only when plotting
        plot_errors,
        plot_trajectories,
    )
    return [plot_trajectories(paths['trajectory'], evaluations,
                              '%s: %s over ground truth' % (name, what), frame_id),
            plot_errors(paths['errors'], evaluations,
                        '%s: %s error against ground truth' % (name, what))]
