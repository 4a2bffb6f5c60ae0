# Pick an object up from the floor (the paper's Fig. 5a): the gripper reaches down to the object's handle,
# grasps it and lifts it straight up, the four feet on the ground. The object (models/props/object.xml, the same
# parameter names) is in the plan's dynamics as a known force at the gripper from the grasp on (Problem.ee_load):
# its weight plus what accelerates it.
description: Reach down, grasp an object lying on the floor and lift it
duration: 5.0            # [s] whole motion: reach, lift, hold
rate_hz: 50.0            # [Hz] transcription rate
reach_time: 2.4          # [s] free motion of the gripper down to the handle (from the arm's carried pose in the
                         # running system the arm's joints reach their 0.84 rad/s limit: at 1.5 s the base crouched
                         # 9 cm, the arm lagged 0.35 rad and the grasp missed by 20 cm)
hold_time: 0.5           # [s] at rest at the top of the lift
lift_height: 0.35        # [m] the handle's rise (smooth, reach_time .. end - hold)
object_mass: 1.0         # [kg] the planned object
pos_tol: 0.0             # [m] per-axis tolerance on the handle path
angle_tol_deg: 30.0      # gripper approach axis within this angle of approach_in_base
ee_approach_axis: [1.0, 0.0, 0.0]   # gripper approach direction in the end-effector frame
approach_in_base: [1.0, 0.0, -2.0]  # the handle from above, leaning forward (normalised)
target_in_base:          # the handle's position relative to the start base frame (z: height above the ground)
  position: [0.70, 0.0, 0.20]
  rpy_deg: [0.0, 0.0, 0.0]
