# Shared by the interface packages built against the pip ROS wheels (roloma_msgs, tf2_msgs):
# the generators, this interpreter, and a fix for the wheels' exported include paths.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

# The pip ROS wheels export include paths of the machine that built them
# (/opt/python/cp311-cp311/include/python3.11). Point the imported Python
# generator targets of the given dependencies at this interpreter's headers instead.
macro(roloma_fix_wheel_includes)
  foreach(dep ${ARGN} service_msgs)
    if(TARGET ${dep}::${dep}__rosidl_generator_py)
      set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
        INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
    endif()
  endforeach()
endmacro()
