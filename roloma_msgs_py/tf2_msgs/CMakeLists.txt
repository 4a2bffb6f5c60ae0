cmake_minimum_required(VERSION 3.21)
# tf2_msgs/TFMessage with the standard definition (ROS 2 Jazzy): no wheel of tf2_msgs exists here, and
# Foxglove, rosbags and RViz know the type by this name. Only the message is built (no services/actions).
project(tf2_msgs)

include(${CMAKE_CURRENT_SOURCE_DIR}/../cmake/pip_ros_wheels.cmake)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)
roloma_fix_wheel_includes(builtin_interfaces std_msgs geometry_msgs)

ament_package()
