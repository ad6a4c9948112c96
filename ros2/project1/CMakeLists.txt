# ROS 2 package project1: the interfaces project1/msg/WheelSpeed and project1/srv/SetPose,
# made from the catkin package's own msg/ and srv/ files, and the rclpy odometry node
# (project1.ros2.odometry_node) over the ROS-free layers of the same source tree.
# Outside src/, so catkin never sees it; colcon: `colcon build --base-paths ros2`.
cmake_minimum_required(VERSION 3.8)
project(project1)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# The catkin package: the one copy of the interface definitions and of the Python code
# (found from this folder's real path, so that a workspace may hold a link to it).
get_filename_component(here "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
get_filename_component(catkin_dir "${here}/../../src/project1" ABSOLUTE)
set(PROJECT1_CATKIN_DIR "${catkin_dir}" CACHE PATH "the catkin package project1 of this repository")
set(PROJECT1_PYTHON_DIR "${PROJECT1_CATKIN_DIR}/src/project1")

# ROS 1 resolves a bare `Header` to std_msgs/Header; ROS 2 wants the package named.
set(interfaces)
foreach(interface msg/WheelSpeed.msg srv/SetPose.srv)
  set(source "${PROJECT1_CATKIN_DIR}/${interface}")
  file(READ "${source}" text)
  string(REGEX REPLACE "(^|\n)Header " "\\1std_msgs/Header " text "${text}")
  file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/interfaces/${interface}" CONTENT "${text}" @ONLY)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${source}")
  list(APPEND interfaces "${CMAKE_CURRENT_BINARY_DIR}/interfaces:${interface}")
endforeach()
rosidl_generate_interfaces(${PROJECT_NAME} ${interfaces} DEPENDENCIES std_msgs)

# The node's Python beside the generated project1.msg and project1.srv, in the same
# project1 package: rosidl has already called ament_python_install_package(project1), which
# installs a name only once, so the layers go in as folders. Off: project1.core and
# project1.bags come from the project1-core distribution (pyproject.toml at the repo root).
option(PROJECT1_INSTALL_CORE "install project1.core and project1.bags with the node" ON)
set(layers ros2)
if(PROJECT1_INSTALL_CORE)
  list(APPEND layers core bags)
endif()
foreach(layer ${layers})
  install(DIRECTORY "${PROJECT1_PYTHON_DIR}/${layer}" DESTINATION "${PYTHON_INSTALL_DIR}/project1"
    PATTERN "__pycache__" EXCLUDE PATTERN "*.pyc" EXCLUDE)
endforeach()
install(PROGRAMS nodes/odometry_node DESTINATION lib/${PROJECT_NAME})
install(DIRECTORY launch DESTINATION share/${PROJECT_NAME})

ament_export_dependencies(rosidl_default_runtime)
ament_package()
