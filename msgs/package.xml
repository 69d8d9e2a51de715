<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pkm_msgs</name>
  <version>0.1.0</version>
  <description>Messages and services of redundant_pkm: actuator setpoints, kinematic and controller state, disturbance injection and simulation control, goals (pkm/move_to) and their progress.</description>
  <maintainer email="dev@example.com">redundant_pkm developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <!-- the MoveTo action (goal id and status types of every action) -->
  <depend>action_msgs</depend>
  <depend>unique_identifier_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
