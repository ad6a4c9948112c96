"""Held-out cuts of course bags, and the calibration's 1-sigma between recordings (no ROS).

The shipped bags are two recordings; what comes closest to a third that the calibration has
not seen is a part of one, cut where the robot stands still. ``course_parts`` makes the
cuts, ``leave_one_out`` calibrates on all but one part at a time, and ``recording_sigmas``
turns the spread of those calibrations into a 1-sigma of the full calibration's estimates
(the jackknife): how far an estimate moves when a part of the data is replaced by another
recording, where the fit's own 1-sigma only says how well its residuals pin it down.
"""

import math
from dataclasses import dataclass

import numpy as np

from .batch import calibrate, course_piece

SPREAD_PARTS = 2   # calibrate's default: each bag cut into halves


def rest_cuts(course, parts):
    """Wheel stamps, near each k/parts of the course, at which no wheel turns (ValueError
    when it never stands still)."""
    still = np.flatnonzero(np.all(np.diff(course.ticks, axis=0) == 0.0, axis=1))
    if len(still) == 0:
        raise ValueError('%s: the robot never stands still, so it cannot be cut' % course.name)
    cuts = [course.stamps[0]]
    for k in range(1, parts):
        target = course.stamps[0] + k * course.duration / parts
        cuts.append(course.stamps[still[np.argmin(np.abs(course.stamps[still] - target))]])
    return cuts + [course.stamps[-1]]


def course_parts(course, parts):
    """The Course cut at standstills into ``parts`` pieces."""
    cuts = rest_cuts(course, parts)
    return [course_piece(course, a, b, name='%s part %d/%d' % (course.name, k + 1, parts))
            for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]))]


@dataclass
class HeldOut:
    piece: object     # the Course left out
    result: object    # batch.CalibrationResult of all the rest


def leave_one_out(courses, parts, progress=None, **calibrate_args):
    """[HeldOut] for every part of every course with ground truth: calibrated on the other
    courses and on the rest of its own (the parts before it and those after it, each a
    recording of its own). ``progress(done, total)`` (a project1.progress.ProgressLine) as it
    goes;
    ``calibrate_args`` go to batch.calibrate. ValueError when a course cannot be cut."""
    courses = [c for c in courses if c.ground_truth is not None]
    pieces = [course_parts(course, parts) for course in courses]
    total = sum(len(p) for p in pieces)
    held_out = []
    for k, bag_pieces in enumerate(pieces):
        for j, piece in enumerate(bag_pieces):
            if progress is not None:
                progress(len(held_out), total)
            train = [courses[other] for other in range(len(courses)) if other != k]
            for run in (bag_pieces[:j], bag_pieces[j + 1:]):
                if run:
                    train.append(course_piece(courses[k], run[0].stamps[0], run[-1].stamps[-1],
                                              name=courses[k].name + ' rest'))
            held_out.append(HeldOut(piece, calibrate(train, **calibrate_args)))
    if progress is not None:
        progress(total, total)
    return held_out


def jackknife_sigma(values):
    """The jackknife standard error of an estimate from its leave-one-out values."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    return float(math.sqrt((n - 1) / n * np.sum((values - values.mean()) ** 2)))


@dataclass
class RecordingSpread:
    parts: int
    calibrations: int
    sigmas: dict      # parameter name -> 1-sigma between recordings (estimated ones only)
    notes: list


def recording_sigmas(held_out, estimated, parts):
    """RecordingSpread of the estimates named in ``estimated`` over [HeldOut]: a parameter
    some calibration had to hold gets a note instead of a figure."""
    sigmas, notes = {}, []
    for name in estimated:
        values = [h.result.estimates[name].value for h in held_out
                  if not h.result.estimates[name].held]
        if len(values) < len(held_out) or len(values) < 2:
            notes.append('%s: held in %d of the %d leave-one-part-out calibrations, so no '
                         'spread between recordings' % (name, len(held_out) - len(values),
                                                        len(held_out)))
            continue
        sigmas[name] = jackknife_sigma(values)
    return RecordingSpread(parts, len(held_out), sigmas, notes)
