"""Whether the `rosbags` library (ROS 2 bags; scripts/install_rosbags.sh) and the `mcap`
readers the ROS 2 tests read outputs back with are importable, and what to say when not.
No pytest here: tests/unit/test_ros2_bags.py turns the answer into a skip or, under
CI=true (where the install step has run), a failure. rosbags needs Python 3.10: on an
older interpreter (`make noetic-check`'s 3.8) the ROS 2 support cannot exist, so its tests
skip there even under CI."""

import importlib
import os
import sys

ROSBAGS_PYTHON = (3, 10)


class RosbagsMissing(Exception):
    """rosbags or mcap is not importable; ``must_fail`` under CI=true when it could be."""

    def __init__(self, message, must_fail):
        super().__init__(message)
        self.must_fail = must_fail


def require_rosbags():
    """None when rosbags, mcap and mcap_ros2 import; RosbagsMissing saying why not."""
    if sys.version_info[:2] < ROSBAGS_PYTHON:
        raise RosbagsMissing('ROS 2 bags need rosbags, which needs Python %d.%d or newer '
                             '(this is %d.%d)' % (ROSBAGS_PYTHON + sys.version_info[:2]),
                             must_fail=False)
    missing = []
    for module in ('rosbags.rosbag2', 'mcap.reader', 'mcap_ros2.decoder'):
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module.split('.')[0])
    if missing:
        raise RosbagsMissing('%s not installed (run scripts/install_rosbags.sh)'
                             % ', '.join(missing), must_fail=os.environ.get('CI') == 'true')
