"""Held-out cuts of course bags, and the calibration's 1-sigma between recordings (no ROS).

The shipped bags are two recordings; what comes closest to a third that the calibration has
not seen is a part of one, cut where the robot stands still. ``course_parts`` makes the
cuts, ``leave_one_out`` calibrates on all but one part at a time, and ``recording_spread``
turns the spread of those calibrations, and that of the bags calibrated each alone, into a
1-sigma of the estimates: how far an estimate moves when the data are another recording,
where the fit's own 1-sigma only says how well its residuals pin it down.

Two figures, because each misses what the other sees. The jackknife over the
leave-one-part-out calibrations treats the parts as recordings, but the parts of one bag
share its floor, tyres and load: when a recording differs as a whole, the rest of it stays
in every calibration that leaves out one of its parts. The bags' own calibrations show that
difference, but two bags give a spread of one degree of freedom, and a bag that cannot show
a parameter (no rotation: no l+w) gives none. The 1-sigma is the larger of the two.
"""

import math
from dataclasses import dataclass

import numpy as np

from project1_calibration.fit import CalibrationError, calibrate, course_piece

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
    recording of its own). ``progress(done, total)`` (a project1.tools.progress.ProgressLine) as it
    goes; ``calibrate_args`` go to batch.calibrate. ValueError when a course cannot be cut."""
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
    calibrations: int   # leave-one-part-out calibrations
    bags: int           # bags calibrated each alone
    sigmas: dict        # parameter name -> 1-sigma between recordings (the larger figure)
    part_sigmas: dict   # ... the jackknife over the leave-one-part-out calibrations
    bag_sigmas: dict    # ... the spread of the bags' own calibrations (two bags or more)
    notes: list
    held_out: list = None   # the [HeldOut] behind part_sigmas


def recording_spread(courses, parts, estimated, progress=None, **calibrate_args):
    """RecordingSpread of the parameters named in ``estimated``: the leave-one-part-out
    calibrations over ``parts`` cuts of each bag with ground truth, and each such bag
    calibrated alone. ``progress(done, total)`` as it goes. ValueError when a bag cannot be
    cut."""
    courses = [c for c in courses if c.ground_truth is not None]
    alone = courses if len(courses) > 1 else []
    own = []
    total = len(courses) * parts + len(alone)

    def part_progress(done, _):
        if progress is not None:
            progress(done, total)

    held_out = leave_one_out(courses, parts, part_progress, **calibrate_args)
    notes = []
    for course in alone:
        try:
            own.append(calibrate([course], **calibrate_args))
        except CalibrationError as error:
            notes.append('%s alone: %s' % (course.name, error))
        part_progress(len(held_out) + len(own), total)
    if progress is not None:
        progress(total, total)
    part_sigmas, bag_sigmas, sigmas = {}, {}, {}
    for name in estimated:
        values = [h.result.estimates[name].value for h in held_out
                  if not h.result.estimates[name].held]
        if len(values) == len(held_out) and len(values) > 1:
            part_sigmas[name] = jackknife_sigma(values)
        else:
            notes.append('%s: held in %d of the %d leave-one-part-out calibrations'
                         % (name, len(held_out) - len(values), len(held_out)))
        by_bag = [r.estimates[name].value for r in own if not r.estimates[name].held]
        if len(by_bag) > 1:
            bag_sigmas[name] = float(np.std(by_bag, ddof=1))
        figures = [f[name] for f in (part_sigmas, bag_sigmas) if name in f]
        if figures:
            sigmas[name] = max(figures)
    return RecordingSpread(parts, len(held_out), len(own), sigmas, part_sigmas, bag_sigmas,
                           notes, held_out)
