<?xml version="1.0"?>
<package format="2">
  <name>project1_calibration</name>
  <version>1.0.0</version>
  <description>Calibration of the mecanum robot's wheel radius, wheel base and encoder
    resolution against OptiTrack ground truth: the original running estimators as a node,
    and a batch least-squares calibrator over whole bags.</description>
  <maintainer email="dev@example.com">project1 developers</maintainer>
  <license>BSD</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>project1</build_depend>
  <exec_depend>project1</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>message_filters</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>rostest</test_depend>
</package>
