<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>redundant_pkm</name>
  <version>0.1.0</version>
  <description>Simulation and control of planar parallel kinematic manipulators with kinematic redundancy (3RRR, PRRR+2RRR, 2PRRR+RRR, 3PRRR): DAE simulator, redundancy planner and PID controller nodes.</description>
  <maintainer email="dev@example.com">redundant_pkm developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the code imports (tests/repo/test_package_xml.py compares this list with the imports
       of pkm_sim, pkm_planner, pkm_control and launch/, and with those of tests/, and every key
       with rosdistro's names in tests/data/rosdep_keys.yaml). -->
  <!-- ROS 2 packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>pkm_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>  <!-- /tf: tf2_msgs/TFMessage -->
  <exec_depend>trajectory_msgs</exec_depend>  <!-- the controller's input: pkm/joint_trajectory -->
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python packages, by their rosdep keys (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the compiled kernels; without numba the simulator and the feed-forward run the
       numpy reference, with one warning -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- pip key: rosdep installs rosbags from PyPI with pip -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- pkm sweep (the design studies) also needs dask, distributed and pyarrow, which have no rosdep
       key: the pip extra "studies" of setup.py (docs/install.md) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <!-- the sweep tests look for the Dask worker processes of a stopped sweep -->
  <test_depend>python3-psutil</test_depend>
  <!-- pip key: rosdep installs mcap-ros2-support (and mcap with it) from PyPI with pip -->
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
