<?xml version="1.0"?>
<package format="2">
  <name>project1_calibration</name>
  <version>1.0.0</version>
  <description>Calibration of the mecanum robot's wheel radius r, wheel base l+w and
    encoder resolution N against OptiTrack ground truth. The batch calibrator (calibrate)
    takes N from the encoder ticks against the rad/min velocity field, fits the marker
    extrinsics over 2 s windows of the bags and r and l+w by robust least squares over
    overlapping 16 s windows, and writes a params file the odometry loads; evaluate
    compares the odometry with the ground truth for a params file. The live
    calibration_node keeps the original's running estimates of N, r and l+w,
    corrected.</description>
  <maintainer email="dev@example.com">project1 developers</maintainer>
  <license>BSD-3-Clause</license>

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
