cmake_minimum_required(VERSION 3.12)
project(project1)

find_package(catkin REQUIRED COMPONENTS
  message_generation dynamic_reconfigure std_msgs geometry_msgs nav_msgs sensor_msgs)

catkin_python_setup()

add_message_files(FILES WheelSpeed.msg)
add_service_files(FILES SetPose.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs nav_msgs sensor_msgs)

generate_dynamic_reconfigure_options(cfg/dynamic_rec.cfg)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs nav_msgs sensor_msgs
  dynamic_reconfigure)

file(GLOB PROJECT1_NODES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/nodes/*)
catkin_install_python(PROGRAMS ${PROJECT1_NODES}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# The workspace's ROS test nodes live in <workspace>/tests/ros; relays in this package's
# devel space let rostest find them by package and type.
if(CATKIN_ENABLE_TESTING)
  file(GLOB PROJECT1_TEST_NODES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/../../tests/ros/*.py)
  if(PROJECT1_TEST_NODES)
    catkin_install_python(PROGRAMS ${PROJECT1_TEST_NODES}
      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  endif()
endif()

install(DIRECTORY launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
