cmake_minimum_required(VERSION 3.21)
project(roloma_msgs)

include(${CMAKE_CURRENT_SOURCE_DIR}/../cmake/pip_ros_wheels.cmake)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointReference.msg"
  "msg/SufProfile.msg"
  "msg/SolverProgress.msg"
  "msg/WholeBodyTrajectory.msg"
  "srv/TaskRequest.srv"
  "srv/AnalyzeTrajectory.srv"
  "action/RunTask.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)
roloma_fix_wheel_includes(builtin_interfaces std_msgs geometry_msgs action_msgs unique_identifier_msgs)

ament_package()
