"""The one way a rospy node refuses to start on a bad parameter (``construct_node``).

The parameters themselves are read through their definitions (project1.core.parameters), by
a node's ``Config.from_params(rospy.get_param)``; ConfigError is importable from here.
"""

import rospy

from project1.core.config import ConfigError

__all__ = ['ConfigError', 'construct_node']


def construct_node(node_name, node_class, *args):
    """``node_class(*args)``, or one fatal log line and exit status 2 on a ConfigError."""
    try:
        return node_class(*args)
    except ConfigError as error:
        rospy.logfatal('%s: %s', node_name, error)
        raise SystemExit(2)
