<?xml version="1.0"?>
<package format="3">
  <name>project1</name>
  <version>1.0.0</version>
  <description>ROS 2 front end of the mecanum odometry (README.md, docs/ros2.md): the interfaces
    project1/msg/WheelSpeed and project1/srv/SetPose, made from the ROS 1 package's msg and
    srv files, and the rclpy node fw_omnidirectional_robot_node (executable odometry_node)
    over the same ROS-free pipeline as the ROS 1 node.</description>
  <maintainer email="dev@example.com">project1 developers</maintainer>
  <license>BSD</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
