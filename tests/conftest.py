"""Shared pytest fixtures: where the course bags are, and how to say they are absent."""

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
