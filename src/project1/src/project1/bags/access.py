"""Which reader or writer a bag path needs, decided in one place: a ROS 1 bag's plain reader
(or rosbag's API for the kinds it does not parse), a ROS 2 bag's rosbags reader."""

import os

from project1.bags import ros1_bag, ros2_bag
from project1.bags.records import CourseBagError


def open_raw_bag(path, rosbag_api=False):
    """A RawBagReader of ``path``, or a RosbagReader when the bag is of a kind the plain
    reader does not parse (or ``rosbag_api``: for comparisons); CourseBagError in one
    line when rosbag cannot read it either. A ROS 2 bag (a directory, a .mcap or .db3)
    gets a project1.bags.ros2_bag.Rosbag2Reader, whatever ``rosbag_api``."""
    if ros2_bag.storage_of(path):
        return ros2_bag.Rosbag2Reader(path)
    if not rosbag_api:
        try:
            return ros1_bag.RawBagReader(path)
        except ros1_bag.FastPathUnavailable:
            pass
    return ros1_bag.RosbagReader(path)


def read_bag(path, progress=None):
    """(connections, messages in bag-time order) of a whole bag, in memory; CourseBagError.

    ``progress`` is an optional callable(done, total) called after each chunk (bytes)."""
    with open_raw_bag(path) as bag:
        return bag.connections, list(bag.messages(progress=progress))


def bag_writer_for(bag, path, storage=None):
    """A function making the writer of an output bag like the input ``bag`` (an open
    reader): a BagWriter of ``path`` for a ROS 1 bag, a ros2_bag.Rosbag2Writer of the
    directory ``path`` for a ROS 2 one, in its storage unless ``storage`` ('sqlite3',
    'mcap'). CourseBagError now, before anything is written, when that cannot be."""
    if isinstance(bag, ros2_bag.Rosbag2Reader):
        writer = ros2_bag.Rosbag2Writer(path, storage or bag.storage, bag.stores)
        return lambda: writer
    if storage:
        raise CourseBagError('%s is a ROS 1 bag, written as one: a storage (%s) is for ROS 2 '
                             'bags (rosbags-convert makes one of it)' % (bag.path, storage))
    return lambda: ros1_bag.BagWriter(path)


def bag_name(path):
    """What a bag is called in reports and output file names: its file name, a rosbag2's
    directory name (given as 'dir/' or 'dir/metadata.yaml' too)."""
    path = os.path.normpath(str(path))
    if os.path.basename(path) == 'metadata.yaml':
        path = os.path.dirname(os.path.abspath(path))
    return os.path.basename(path)
