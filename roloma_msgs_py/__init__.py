"""roloma's ROS interfaces.

`roloma_msgs_py/roloma_msgs/` is the CMake interface package (`roloma_msgs`: msg/, srv/), built with
the pip rosidl wheels by `make install`. `roloma_msgs_py.convert` maps those messages to the
planner's plain data classes (`roloma_planner.requests`).
"""
