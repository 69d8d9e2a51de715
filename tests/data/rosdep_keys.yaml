# Names rosdep resolves, for tests/repo/test_package_xml.py: every dependency the two package.xml
# files declare must be one of them (or a package of this repository), so that
# `rosdep install --from-paths . msgs --ignore-src -y` finds a definition for each.
#
# Taken 2026-08 from ros/rosdistro (master), only the names this repository needs plus those
# its issues named:
#   rosdep_keys:  https://github.com/ros/rosdistro/blob/master/rosdep/python.yaml
#                 and https://github.com/ros/rosdistro/blob/master/rosdep/base.yaml
#   ros_packages: https://github.com/ros/rosdistro/blob/master/jazzy/distribution.yaml
#                 and https://github.com/ros/rosdistro/blob/master/kilted/distribution.yaml
#                 (rosdep resolves a ROS package by its name, from the distribution file)
#   not_keys:     names looked for in both rosdep files and not found there (2026-08); a
#                 package.xml that declares one stops rosdep at "Cannot locate rosdep definition"

rosdep_keys:
  - mcap-ros2-support
  - python3-catkin-pkg
  - python3-matplotlib
  - python3-numba
  - python3-numpy
  - python3-pil
  - python3-psutil
  - python3-pytest
  - python3-rosbags-pip
  - python3-scipy
  - python3-yaml

ros_packages:
  - action_msgs
  - ament_cmake
  - ament_index_python
  - builtin_interfaces
  - diagnostic_msgs
  - geometry_msgs
  - launch
  - launch_ros
  - rcl_interfaces
  - rclpy
  - rosgraph_msgs
  - rosidl_default_generators
  - rosidl_default_runtime
  - sensor_msgs
  - std_msgs
  - std_srvs
  - tf2_msgs
  - trajectory_msgs
  - unique_identifier_msgs
  - visualization_msgs

not_keys:
  - python3-dask
  - python3-distributed
  - python3-pyarrow
