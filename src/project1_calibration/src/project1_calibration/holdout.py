"""Held-out cuts of course bags, and the calibration's 1-sigma between recordings (no ROS).

- ``course_parts`` cuts a Course at standstills near k/parts of its duration into pieces
  that each move; ``CutError`` (a ValueError) says why a course cannot be cut so.
- ``leave_one_out`` calibrates on all but one part at a time.
- ``recording_spread`` gives the 1-sigma of each estimate between recordings: the larger of
  the jackknife over the leave-one-part-out calibrations and the spread of the bags
  calibrated each alone (two bags or more). ``RecordingSpread.not_made`` stands for one
  that could not be made, with the reason.
"""

import math
from dataclasses import dataclass

import numpy as np

from project1_calibration.fit import CalibrationError, calibrate, course_piece

SPREAD_PARTS = 2       # calibrate's default: each bag cut into halves
MIN_PART_SHARE = 0.25  # of an even share (1/parts) of the wheel motion that each part holds


class CutError(ValueError):
    """A course that cannot be cut at standstills into parts that each move; the message
    says why in one line."""


def _motion_gaps(course, still):
    """The longest stretch (begin, end) of wheel stamps with no standstill in between."""
    edges = np.concatenate(([course.stamps[0]], course.stamps[still], [course.stamps[-1]]))
    k = int(np.argmax(np.diff(edges)))
    return edges[k], edges[k + 1]


def rest_cuts(course, parts):
    """Wheel stamps [start, cut 1, ..., end]: each cut a standstill (no wheel turns until the
    next message) nearest k/parts of the course, so that every part holds at least
    MIN_PART_SHARE of an even share of the wheel motion (summed |ticks| of all wheels).
    CutError when the robot never stands still or a part would hold too little motion."""
    still = np.flatnonzero(np.all(np.diff(course.ticks, axis=0) == 0.0, axis=1))
    if len(still) == 0:
        raise CutError('%s: the robot never stands still, so it cannot be cut' % course.name)
    cuts = [course.stamps[0]]
    for k in range(1, parts):
        target = course.stamps[0] + k * course.duration / parts
        cuts.append(course.stamps[still[np.argmin(np.abs(course.stamps[still] - target))]])
    cuts.append(course.stamps[-1])
    motion = np.concatenate(([0.0], np.cumsum(np.sum(np.abs(np.diff(course.ticks, axis=0)),
                                                     axis=1))))
    total = motion[-1]
    shares = np.diff(np.interp(cuts, course.stamps, motion)) / total if total > 0 else \
        np.zeros(parts)
    need = MIN_PART_SHARE / parts
    short = int(np.argmin(shares))
    if shares[short] < need:
        begin, end = _motion_gaps(course, still)
        raise CutError(
            '%s: cannot be cut at standstills into %d parts that each move: part %d/%d '
            '(%.1f-%.1f s) would hold %.0f %% of the wheel motion (need %.0f %%); the robot '
            'moves without a pause from %.1f s to %.1f s' % (
                course.name, parts, short + 1, parts, cuts[short] - course.stamps[0],
                cuts[short + 1] - course.stamps[0], 100 * shares[short], 100 * need,
                begin - course.stamps[0], end - course.stamps[0]))
    return cuts


def course_parts(course, parts):
    """The Course cut at standstills into ``parts`` pieces (rest_cuts; CutError if it
    cannot be)."""
    cuts = rest_cuts(course, parts)
    return [course_piece(course, a, b, name='%s part %d/%d' % (course.name, k + 1, parts))
            for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]))]


@dataclass
class HeldOut:
    piece: object     # the Course left out
    result: object    # fit.CalibrationResult of all the rest


def leave_one_out(courses, parts, progress=None, **calibrate_args):
    """[HeldOut] for every part of every course with ground truth: calibrated on the other
    courses and on the rest of its own (the parts before it and those after it, each a
    recording of its own). ``progress(done, total)`` as it goes; ``calibrate_args`` go to
    fit.calibrate. CutError when a course cannot be cut."""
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
    skipped: str = None     # why no spread was made (then every other figure is empty)

    @classmethod
    def not_made(cls, parts, reason):
        """The RecordingSpread of ``parts`` cuts that could not be made, and why."""
        return cls(parts, 0, 0, {}, {}, {}, [], [], reason)


def recording_spread(courses, parts, estimated, progress=None, **calibrate_args):
    """RecordingSpread of the parameters named in ``estimated``: the leave-one-part-out
    calibrations over ``parts`` cuts of each bag with ground truth, and each such bag
    calibrated alone. ``progress(done, total)`` as it goes. CutError when a bag cannot be
    cut, CalibrationError when a leave-one-part-out calibration finds nothing to estimate."""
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
