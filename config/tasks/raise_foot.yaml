# Raise one foot off the ground for part of the motion while the gripper holds still at a point
# (the paper's Sec. 4.5 / Fig. 6: making and breaking contacts, right-hind foot).
description: Raise the right-hind foot for part of the motion, gripper holding still at a point
duration: 2.8            # [s] whole motion
rate_hz: 50.0            # [Hz] transcription rate
reach_time: 0.5          # [s] free motion of the gripper to the point (0: held from the first knot,
                         #     needs start "free" or a point equal to the start pose's gripper position)
hold_time: 0.0           # [s] (the whole task phase is a hold)
swing_foot: RH           # leg that breaks contact: LF, LH, RF or RH
swing_start: 1.0         # [s] lift-off (the foot is in the air on [swing_start, swing_end))
swing_end: 1.8           # [s] touch-down at the same foothold
swing_clearance: 0.05    # [m] minimum foot height in the middle 40 % of the swing
pos_tol: 0.0             # [m] per-axis tolerance on the gripper point
angle_tol_deg: null      # no orientation constraint
ee_approach_axis: null
target_in_base:          # the point relative to the start base frame (only the position is used);
  position: [0.80, 0.0, 0.55]    # null: hold the start pose's gripper position
  rpy_deg: [0.0, 0.0, 0.0]
