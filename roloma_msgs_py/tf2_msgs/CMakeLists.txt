cmake_minimum_required(VERSION 3.21)
# tf2_msgs/TFMessage with the standard definition (ROS 2 Jazzy): no wheel of tf2_msgs exists here, and
# Foxglove, rosbags and RViz know the type by this name. Only the message is built (no services/actions).
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

# The pip ROS wheels export include paths of the machine that built them
# (/opt/python/cp311-cp311/include/python3.11). Point the imported Python
# generator targets at this interpreter's headers instead.
foreach(dep builtin_interfaces std_msgs geometry_msgs service_msgs)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

ament_package()
