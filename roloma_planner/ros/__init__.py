"""ROS 2 adapters of the planner (rclpy): planner node, recorder, launcher, operator tools, replay.

Everything outside this subpackage is ROS-free; these modules are thin layers over it.
"""
