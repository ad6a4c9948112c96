"""The odometry node's ~align_to_ground_truth, without ROS: the static world -> odom that
puts the odometry, at the first ground-truth stamp, on that ground-truth pose.

The transform project1.evaluation.GroundTruthMatch.world_from_odom computes offline:
world_from_odom = base * odom^-1, ``base`` the robot pose under the first marker pose
(through the extrinsics), ``odom`` the odometry pose at its stamp on the wheel clock
(ground-truth stamp - time_offset). Live, that odometry pose may be past (the ground truth
comes late) or not there yet (the wheel messages wait in the node's input queue), so the
odometry poses of the last ``history`` seconds are kept until the ground truth comes, and
when the odometry has not reached its stamp yet, the transform waits until it has.
"""

import collections

from .frames import compose, inverse

HISTORY = 10.0  # s of odometry poses kept before the first ground-truth pose


class FirstPoseAlignment:
    """Feed every odometry pose to ``add_odometry`` and the ground truth to
    ``add_ground_truth``; the call that settles the transform returns it (x, y, theta),
    and it stays in ``world_from_odom``, with the poses it joins in ``odom_pose``, ``base_pose``."""

    def __init__(self, extrinsics, history=HISTORY):
        self.extrinsics = extrinsics
        self.history = history
        self._poses = collections.deque()  # (stamp, pose), oldest first
        self._target = None                # wheel-clock stamp of the first ground truth
        self.base_pose = None
        self.odom_pose = None
        self.world_from_odom = None

    def add_odometry(self, stamp, pose):
        """One odometry pose (x, y, theta) at ``stamp`` (s, wheel clock), in stamp order."""
        if self.world_from_odom is not None:
            return None
        poses = self._poses
        if poses and stamp < poses[-1][0]:
            poses.clear()  # time jumped back (bag loop): the older poses are another run's
        if self._target is not None and stamp >= self._target:
            # the pose at the target stamp, or the last one before it (none: the odometry
            # started after the ground truth, at this pose)
            return self._settle(pose if stamp == self._target or not poses else poses[-1][1])
        poses.append((stamp, pose))
        while poses[0][0] < stamp - self.history:
            poses.popleft()
        return None

    def add_ground_truth(self, stamp, marker_pose):
        """The first ground-truth marker pose (later ones are ignored) at ``stamp`` (s,
        ground-truth clock): the transform, or None while the odometry is not there yet."""
        if self._target is not None:
            return None
        self._target = stamp - self.extrinsics.time_offset
        self.base_pose = tuple(float(v) for v in self.extrinsics.base_from_marker(marker_pose))
        poses = self._poses
        if not poses or poses[-1][0] < self._target:
            return None
        before = [pose for pose_stamp, pose in poses if pose_stamp <= self._target]
        # none before: the ground truth is older than the odometry's first kept pose
        return self._settle(before[-1] if before else poses[0][1])

    def _settle(self, odom_pose):
        self.odom_pose = tuple(float(v) for v in odom_pose)
        self.world_from_odom = tuple(float(v) for v in compose(self.base_pose,
                                                               inverse(self.odom_pose)))
        self._poses.clear()
        return self.world_from_odom
