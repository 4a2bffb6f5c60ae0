# Reach a point with the gripper and hold it (the paper's Section 5 footstep experiment).
description: Reach a point in task space with the gripper and hold the pose
duration: 1.5
rate_hz: 20.0
reach_time: 0.5          # [s] free motion to the point
hold_time: 0.0           # [s] (the whole task phase is a hold)
pos_tol: 0.0
angle_tol_deg: null      # no orientation constraint
ee_approach_axis: null
target_in_base:          # target point relative to the start base frame; only the position is used
  position: [0.85, -0.35, 0.35]
  rpy_deg: [0.0, 0.0, 0.0]
