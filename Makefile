# The workspace's front door: `make demo` and `make test` (see README.md).
SHELL := /bin/bash
export PATH := /usr/bin:/bin:$(PATH)
ROS := scripts/with_ros.sh
BAG ?=
RATE ?= 1

.PHONY: all setup build demo test unit-test ros-test clean

all: build

setup:
	bash scripts/install_deps.sh

build: setup
	@mkdir -p build
	$(ROS) flock build/.build.lock catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCMAKE_BUILD_TYPE=Release

demo: build
	DEMO_RATE=$(RATE) $(ROS) bash scripts/demo.sh $(BAG)

test: build
	$(ROS) bash scripts/run_tests.sh

unit-test: build
	$(ROS) bash scripts/run_tests.sh unit

ros-test: build
	$(ROS) bash scripts/run_tests.sh ros

clean:
	rm -rf build devel install src/CMakeLists.txt
