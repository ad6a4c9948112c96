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

# Every test of the workspace (both packages) lives in <workspace>/tests and is registered
# here, once: `catkin_make run_tests` runs them, writing JUnit XML under build/test_results,
# and `make test` / `make unit-test` run these same targets.
if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  get_filename_component(WORKSPACE_DIR ${PROJECT_SOURCE_DIR}/../.. REALPATH)
  set(WORKSPACE_TESTS_DIR ${WORKSPACE_DIR}/tests)

  # Relays in this package's devel space let rostest find the test nodes of tests/ros by
  # package and type (<test pkg="project1" type="test_x.py"/>).
  file(GLOB PROJECT1_TEST_NODES CONFIGURE_DEPENDS ${WORKSPACE_TESTS_DIR}/ros/*.py)
  if(PROJECT1_TEST_NODES)
    catkin_install_python(PROGRAMS ${PROJECT1_TEST_NODES}
      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  endif()

  # add_rostest names a test after its path relative to this package's source or build
  # directory, and a file outside both would be named after its absolute path: the
  # tests/ros folder is reached through a link in the build directory instead.
  execute_process(COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/tests)
  execute_process(COMMAND ${CMAKE_COMMAND} -E create_symlink
    ${WORKSPACE_TESTS_DIR}/ros ${PROJECT_BINARY_DIR}/tests/ros)
  file(GLOB PROJECT1_ROSTESTS CONFIGURE_DEPENDS RELATIVE ${WORKSPACE_TESTS_DIR}/ros
    ${WORKSPACE_TESTS_DIR}/ros/*.test)
  foreach(rostest_file ${PROJECT1_ROSTESTS})
    add_rostest(${PROJECT_BINARY_DIR}/tests/ros/${rostest_file})
  endforeach()

  # The unit tests of both packages: one pytest run over tests/unit, from the workspace's
  # top (catkin's run_tests.py runs the command string through a shell).
  set(PROJECT1_PYTEST_XML ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pytest-unit.xml)
  catkin_run_tests_target(pytest unit pytest-unit.xml
    COMMAND "${PYTHON_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider --junitxml=${PROJECT1_PYTEST_XML} ${WORKSPACE_TESTS_DIR}/unit"
    WORKING_DIRECTORY ${WORKSPACE_DIR})
endif()

install(DIRECTORY launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
