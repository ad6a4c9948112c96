cmake_minimum_required(VERSION 3.12)
project(project1_calibration)

find_package(catkin REQUIRED)

catkin_python_setup()
catkin_package()

file(GLOB CALIBRATION_NODES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/nodes/*)
if(CALIBRATION_NODES)
  catkin_install_python(PROGRAMS ${CALIBRATION_NODES}
    DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endif()

# This package's tests (tests/unit/test_calibration_*.py, tests/ros/calibration_node.test)
# are registered with the workspace's others in project1's CMakeLists.txt.

install(DIRECTORY launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
