"""The odometry node's ~align_to_ground_truth, without ROS: the static world -> odom that
puts the odometry, at the first ground-truth stamp, on that ground-truth pose.

The same formula as project1.evaluation.metrics.GroundTruthMatch.world_from_odom, from the first
sample alone and the last odometry pose at or before its stamp (offline: the anchor
averaged over the first standstill, the odometry interpolated): world_from_odom = base *
odom^-1, ``base`` the robot pose under the first marker pose (through the extrinsics),
``odom`` the odometry pose at its stamp on the wheel clock (ground-truth stamp -
time_offset). Live, that odometry pose may be past (the ground truth comes late) or not
there yet (the wheel messages wait in the node's input queue), so the odometry poses of the
last ``history`` seconds are kept until the ground truth comes, and when the odometry has
not reached its stamp yet, the transform waits until it has. A ground truth older than the
kept history gets the oldest kept pose, with a ``warning`` saying how much older it is.
"""

import collections

from project1.core.frames import compose, inverse

HISTORY = 10.0  # s of odometry poses kept before the first ground-truth pose


class FirstPoseAlignment:
    """Feed every odometry pose to ``add_odometry`` and the ground truth to
    ``add_ground_truth``; the call that settles the transform returns it (x, y, theta),
    and it stays in ``world_from_odom``, with the poses it joins in ``odom_pose``,
    ``base_pose``, and in ``warning`` why it may be off (None: it is not)."""

    def __init__(self, extrinsics, history=HISTORY):
        self.extrinsics = extrinsics
        self.history = history
        self._poses = collections.deque()  # (stamp, pose), oldest first
        self._trimmed = False              # poses older than the kept ones were dropped
        self._target = None                # wheel-clock stamp of the first ground truth
        self.base_pose = None
        self.odom_pose = None
        self.world_from_odom = None
        self.warning = None

    def add_odometry(self, stamp, pose):
        """One odometry pose (x, y, theta) at ``stamp`` (s, wheel clock), in stamp order."""
        if self.world_from_odom is not None:
            return None
        poses = self._poses
        if poses and stamp < poses[-1][0]:
            # time jumped back (bag loop): the older poses are another run's
            self.clear_history()
        if self._target is not None and stamp >= self._target:
            # the pose at the target stamp, or the last one before it (none: the odometry
            # started after the ground truth, at this pose)
            return self._settle(pose if stamp == self._target or not poses else poses[-1][1])
        poses.append((stamp, pose))
        # the oldest pose kept is the last one at or before stamp - history
        while len(poses) > 1 and poses[1][0] <= stamp - self.history:
            poses.popleft()
            self._trimmed = True
        return None

    def clear_history(self):
        """Forgets the odometry poses kept: they are not on the odometry's present path (it
        jumped: set_pose, a time jump). A ground truth older than the next pose gets that
        pose, as when the odometry starts after the ground truth."""
        self._poses.clear()
        self._trimmed = False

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
        if before:
            return self._settle(before[-1])
        # the ground truth is older than the odometry's first kept pose
        oldest_stamp, oldest = poses[0]
        if self._trimmed:
            self.warning = (
                'the first ground-truth pose is %.3f s (wheel clock) older than the oldest '
                'odometry pose kept (%g s of history): that pose is put on it, so world -> '
                'odom is off by what the robot moved in between'
                % (oldest_stamp - self._target, self.history))
        return self._settle(oldest)

    def _settle(self, odom_pose):
        self.odom_pose = tuple(float(v) for v in odom_pose)
        self.world_from_odom = tuple(float(v) for v in compose(self.base_pose,
                                                               inverse(self.odom_pose)))
        self.clear_history()
        return self.world_from_odom
