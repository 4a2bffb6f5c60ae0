# Pull a lever down from its rest angle to a final angle, gripper on the handle.
# Pivot frame: z = hinge axis, handle at p(φ) = c + L (cos φ x + sin φ y).
description: Pull a lever down from its resting angle, gripper on the handle
duration: 4.0
rate_hz: 50.0
reach_time: 0.8
hold_time: 0.3
length: 0.30             # [m] pivot to handle
rest_angle_deg: 60.0
final_angle_deg: -20.0
pos_tol: 0.0
angle_tol_deg: 15.0      # gripper approach axis within this angle of perpendicular to the hinge axis
ee_approach_axis: [1.0, 0.0, 0.0]
target_in_base:          # pivot pose relative to the robot's start base frame
  position: [0.95, -0.40, 0.60]   # to the right of the wheel, so both props stand in front of the robot
  rpy_deg: [90.0, 0.0, 180.0]    # z_l = +y (hinge sideways), x_l = towards the robot, y_l = up
