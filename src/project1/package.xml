<?xml version="1.0"?>
<package format="2">
  <name>project1</name>
  <version>1.0.0</version>
  <description>Odometry of a four-wheeled mecanum robot from its wheel encoders
    (sensor_msgs/JointState): forward and inverse kinematics, Euler / Runge-Kutta / exact
    integration, nav_msgs/Odometry, TF, body twist and wheel speeds, a set_pose service,
    dynamic reconfigure of the integration method, an optional static world-to-odom
    transform at the first ground-truth pose. Offline, without a master: the same odometry
    over a bag (odometry_from_bag), its evaluation against OptiTrack ground truth
    (evaluate), and a simulator of course-format bags with known true parameters
    (simulate_bag).</description>
  <maintainer email="dev@example.com">project1 developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <build_depend>dynamic_reconfigure</build_depend>
  <build_depend>std_msgs</build_depend>
  <build_depend>geometry_msgs</build_depend>
  <build_depend>nav_msgs</build_depend>
  <build_depend>sensor_msgs</build_depend>
  <build_export_depend>message_runtime</build_export_depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>dynamic_reconfigure</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
</package>
