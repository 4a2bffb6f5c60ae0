# Pull a rope handle backwards along a line with the gripper while stepping backwards with a
# prescribed static crawl gait (the paper's Sec. 4.6 bucket task, Fig. 7-8: loco-manipulation).
# The rope runs from the handle over a pulley down to a bucket (models/props/bucket.xml, the same
# parameter names): its tension, the bucket's weight plus what accelerates it, is in the plan's dynamics
# as a known force at the gripper once the handle is grasped (Problem.ee_load).
description: Pull a rope handle backwards while stepping back with a static crawl gait
duration: 5.0            # [s] whole motion
rate_hz: 50.0            # [Hz] transcription rate
reach_time: 1.2          # [s] free motion of the gripper to the handle (from the arm's carried pose in the running
                         # system the arm's 0.84 rad/s limit needs ~1.2 s: at 0.8 s the base crouched 10 cm to reach it)
hold_time: 0.4           # [s] at rest at the end of the pull
pull_distance: 0.30      # [m] handle travel along the pull direction (smooth, reach_time .. end - hold)
pull_direction_in_base: [-1.0, 0.0, 0.0]   # the line, in the start base frame (normalised)
gait: [RH, RF, LH, LF]   # static crawl backwards: one foot at a time (hind leads, then same-side front)
cycles: 1                # gait cycles: every foot steps `cycles` times
step_length: 0.10        # [m] each step moves the foot backwards (along -x of the start base frame)
first_step: 1.4          # [s] lift-off of the first step (after the grasp)
swing_duration: 0.5      # [s] per step
support_duration: 0.4    # [s] four feet on the ground between steps (CoM shift)
swing_clearance: 0.05    # [m] minimum foot height in the middle 40 % of a swing
pos_tol: 0.0             # [m] per-axis tolerance on the handle path
angle_tol_deg: 35.0      # gripper approach axis within this angle of approach_in_base
ee_approach_axis: [1.0, 0.0, 0.0]          # gripper approach direction in the end-effector frame
approach_in_base: [1.0, 0.0, -1.0]         # grasp the handle from above and in front (normalised)
bucket_mass: 1.1         # [kg] the planned bucket (the paper's empty bucket)
pulley_distance: 1.0     # [m] the pulley's inlet from the handle's start, along the target frame's x (away from the robot)
pulley_height: 0.5       # [m] the pulley's inlet above the handle's start
target_in_base:          # handle start position relative to the start base frame
  position: [0.80, 0.0, 0.45]
  rpy_deg: [0.0, 0.0, 0.0]
