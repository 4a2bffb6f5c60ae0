# Turn a hand wheel clockwise (seen from the robot) by one revolution with the gripper on the rim.
# Wheel frame: z = rotation axis pointing towards the robot, rim point p(θ) = c + r (cos θ x + sin θ y);
# clockwise seen from the robot = decreasing θ.
description: Turn a hand wheel one full revolution clockwise, gripper on the rim
duration: 4.0            # [s] whole motion: reach, turn, hold
rate_hz: 50.0            # [Hz] transcription rate
reach_time: 0.8          # [s] free motion to the first rim point
hold_time: 0.3           # [s] at rest on the final rim point
radius: 0.15             # [m]
start_angle_deg: 90.0    # where the gripper grasps the rim (90 = top)
revolutions: 1.0         # clockwise revolutions
pos_tol: 0.0             # [m] per-axis tolerance on the rim point (0 = exact)
angle_tol_deg: 15.0      # gripper approach axis within this angle of the wheel axis
ee_approach_axis: [1.0, 0.0, 0.0]   # gripper approach direction in the end-effector frame
# Default wheel pose relative to the robot's start base frame (x forward, y left; z is height above
# the ground), used when a request does not give a world pose.
target_in_base:
  position: [0.95, 0.0, 0.72]
  rpy_deg: [90.0, 0.0, -90.0]    # z_w = -x_base (facing the robot), y_w = up, x_w = robot's right
