#!/usr/bin/env python3
"""Writes src/project1/src/project1/message_types.py from the installed message classes.

    scripts/with_ros.sh /usr/bin/python3 scripts/generate_message_types.py
"""

import pathlib

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from project1.msg import WheelSpeed

TARGET = pathlib.Path(__file__).resolve().parent.parent / 'src' / 'project1' / 'src' / \
    'project1' / 'message_types.py'
TYPES = (('ODOMETRY', Odometry), ('TF_MESSAGE', TFMessage), ('TWIST_STAMPED', TwistStamped),
         ('WHEEL_SPEED', WheelSpeed), ('JOINT_STATE', JointState), ('POSE_STAMPED', PoseStamped))


def main():
    text = TARGET.read_text()
    head = text[:text.index('\nODOMETRY = ')]
    body = ''.join('\n%s = MessageType(\n    %r, %r,\n    %r)\n'
                   % (name, cls._type, cls._md5sum, cls._full_text) for name, cls in TYPES)
    TARGET.write_text(head + body)


if __name__ == '__main__':
    main()
