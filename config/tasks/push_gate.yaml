# Push a gate open while standing on the ramp below it (the paper's Sec. 4.1 facility): the gripper takes the gate's
# knob and pushes it around the hinge, away from the robot, the four feet on the terrain where the robot stands
# (the friction pyramids turned to the ramp's normal under each foot). Gate frame (the target, the prop's
# gate_target): origin on the hinge's axis at the knob's height, x = the way the gate opens (away from the robot),
# closed panel along -y; the knob at (-knob_offset, -knob_distance, 0) when closed (models/props/gate.xml, the same
# parameter names).
description: Push a gate open around its hinge, standing on the ramp
duration: 6.0            # [s] whole motion: reach, push, hold
rate_hz: 50.0            # [Hz] transcription rate
reach_time: 2.4          # [s] free motion of the gripper to the knob (from the arm's carried pose in the running
                         # system the arm's joints reach their 0.84 rad/s limit: at 1.6 s the arm lagged 0.33 rad
                         # and the grasp missed by 30 cm)
hold_time: 0.4           # [s] at rest with the gate open
open_angle_deg: 65.0     # [deg] the planned opening (positive: away from the robot)
min_open_angle_deg: 60.0 # [deg] the task is done when the gate opened at least this much (measured)
knob_distance: 0.35      # [m] knob from the hinge along the closed panel
knob_offset: 0.05        # [m] knob in front of the panel (towards the robot)
knob_height: 0.45        # [m] knob above the gate's landing (the prop's; the target frame is at the knob's height)
pos_tol: 0.0             # [m] per-axis tolerance on the knob path
angle_tol_deg: 35.0      # gripper approach axis within this angle of the panel's normal (pushing into it)
ee_approach_axis: [1.0, 0.0, 0.0]   # gripper approach direction in the end-effector frame
target_in_base:          # the gate frame relative to the start base frame (z: height above the ground)
  position: [0.70, 0.30, 0.645]
  rpy_deg: [0.0, 0.0, 0.0]
