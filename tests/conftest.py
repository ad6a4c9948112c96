"""Shared pytest fixtures: where the course bags are, and how to say they are absent; what
`make noetic-check`'s interpreter prints that the system's does not."""

import os

import pytest

from testsupport.course_bags import CourseBagMissing, course_bag_path


def course_bag(name):
    """Path of a recorded course bag in ../shared/bags; skips (fails under CI) when absent."""
    try:
        return course_bag_path(name)
    except CourseBagMissing as missing:
        if missing.must_fail:
            pytest.fail(str(missing))
        pytest.skip(str(missing))


# `make noetic-check` runs the unit tests under Python 3.8, where the system's compiled ROS
# extensions (built for its own Python) cannot load. rosbag then says, on import, that its
# LZ4 extension (roslz4) is missing, on the stderr of every command that reads bags.
NOETIC_CHECK = os.environ.get('PROJECT1_NOETIC_CHECK') == '1'
ROSBAG_WITHOUT_ROSLZ4 = 'Failed to load Python extension for LZ4 support.'


def command_stderr(stderr):
    """A command's stderr without rosbag's roslz4 note under noetic-check (unchanged elsewhere,
    where that note would be a real fault of the installation)."""
    if not NOETIC_CHECK:
        return stderr
    return ''.join(line for line in stderr.splitlines(True)
                   if not line.startswith(ROSBAG_WITHOUT_ROSLZ4))


PROGRESS_PREFIXES = ('reading ', 'odometry ', 'writing ')


def run_main(main, argv):
    """(exit status) of a command's ``main(argv)``: 0, or its SystemExit code."""
    try:
        main([str(a) for a in argv])
        return 0
    except SystemExit as exit_:
        return exit_.code


def split_progress(err, prefixes=PROGRESS_PREFIXES):
    """(stderr lines that are not progress lines, the progress lines)."""
    lines = err.splitlines()
    progress = [line for line in lines if line.startswith(prefixes)]
    return [line for line in lines if not line.startswith(prefixes)], progress
