"""Shared pytest fixtures: where the course bags are, and how to say they are absent."""

import pytest

# BAGS_DIR and REPO_ROOT stay importable from here, as they were before testsupport existed.
from testsupport.course_bags import BAGS_DIR, REPO_ROOT, CourseBagMissing, course_bag_path  # noqa: F401


def course_bag(name):
    """Path of a recorded course bag in ../shared/bags; skips (fails under CI) when absent."""
    try:
        return course_bag_path(name)
    except CourseBagMissing as missing:
        if missing.must_fail:
            pytest.fail(str(missing))
        pytest.skip(str(missing))
