"""Shared pytest fixtures: where the course bags are, and how to say they are absent."""

import os
import pathlib

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
BAGS_DIR = pathlib.Path(os.environ.get('PROJECT1_BAGS_DIR', REPO_ROOT.parent / 'shared' / 'bags'))


def course_bag(name):
    """Path of a recorded course bag in ../shared/bags; skips (fails under CI) when absent."""
    path = BAGS_DIR / ('%s.bag' % name)
    if not path.is_file():
        message = 'course bag %s not found (looked in %s; set PROJECT1_BAGS_DIR)' % (name, BAGS_DIR)
        if os.environ.get('CI') == 'true':
            pytest.fail(message)
        pytest.skip(message)
    return path
