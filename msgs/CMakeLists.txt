cmake_minimum_required(VERSION 3.16)
project(pkm_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(unique_identifier_msgs REQUIRED)

# Every interface in msg/, srv/ and action/ (re-run CMake after adding one; the project's
# set-up does so whenever msgs/ changes).
file(GLOB _interfaces RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS msg/*.msg srv/*.srv action/*.action)
list(SORT _interfaces)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_interfaces}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs unique_identifier_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
