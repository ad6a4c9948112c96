"""The odometry node's names, the same for every front end: the node, the topics it reads
and writes (as a bag records them, absolute) and its frames."""

NODE_NAME = 'fw_omnidirectional_robot_node'

WHEEL_TOPIC = '/wheel_states'    # sensor_msgs/JointState in
POSE_TOPIC = '/robot/pose'       # geometry_msgs/PoseStamped, the ground truth of a course bag
ODOM_TOPIC = '/odom'             # nav_msgs/Odometry out
CMD_VEL_TOPIC = '/cmd_vel'       # geometry_msgs/TwistStamped out (and in, from other nodes)
WHEELS_RPM_TOPIC = '/wheels_rpm'  # project1/WheelSpeed out
TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'
DIAGNOSTICS_TOPIC = '/diagnostics'
