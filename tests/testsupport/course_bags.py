"""Where the recorded course bags are (../shared/bags beside the repository, or
$PROJECT1_BAGS_DIR), and what to say when one is absent. No pytest, no ROS: both the pytest
fixture (tests/conftest.py) and the rostest nodes use it."""

import os
import pathlib

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
BAGS_DIR = pathlib.Path(os.environ.get('PROJECT1_BAGS_DIR', REPO_ROOT.parent / 'shared' / 'bags'))


class CourseBagMissing(Exception):
    """A course bag is absent; ``must_fail`` is set under CI=true, where nothing may skip."""

    def __init__(self, message):
        super().__init__(message)
        self.must_fail = os.environ.get('CI') == 'true'


def course_bag_path(name):
    """Path of course bag ``name`` ('bag1'), or CourseBagMissing naming where it looked."""
    path = BAGS_DIR / ('%s.bag' % name)
    if not path.is_file():
        raise CourseBagMissing('course bag %s not found (looked in %s; set PROJECT1_BAGS_DIR)'
                               % (name, BAGS_DIR))
    return path
