# Joint controller, mode switcher and teleop gait of the MuJoCo simulator (roloma_sim).
# Units: s, rad, rad/s, N m, m. Joints are named as in config/robot.yaml.
#
# Control law per joint (400 Hz, torques held between ticks):
#   tau = clamp(tau_ff + kp (q_ref - q) + kd (v_ref - v), -tau_max, +tau_max)

rate_hz: 400.0

# Gains per joint group. A group lists joint-name suffixes (legs, matched as <LEG>_<suffix>) or full
# names (arm). Values may be scalars or one per joint of the group.
gains:
  HAA: {kp: 250.0, kd: 4.0}
  HFE: {kp: 250.0, kd: 4.0}
  KFE: {kp: 250.0, kd: 3.0}
  arm:
    joints: [j2s6s200_joint_1, j2s6s200_joint_2, j2s6s200_joint_3,
             j2s6s200_joint_4, j2s6s200_joint_5, j2s6s200_joint_6]
    kp: [500.0, 600.0, 500.0, 200.0, 200.0, 60.0]
    kd: [8.0, 10.0, 6.0, 2.0, 2.0, 0.6]

# Torque limits: the URDF's effort limits scaled by this factor (1 = full range).
effort_limit_scale: 1.0

references:
  # One clock: every sample carries the sim (robot) time at which it applies; it waits in a buffer and
  # is applied at the first tick at or after that time (interpolated between consecutive samples). A
  # sample that arrives after its time is late: rejected and counted, as if the stream had stalled.
  max_lead: 2.0              # [s] samples stamped further ahead of the controller's clock are rejected
  max_buffer: 2000           # samples waiting for their time, at most
  hold_timeout: 0.02         # [s] no new sample for this long: hold the last position (v_ref = 0); after
  stand_timeout: 0.5         # [s] ... this long, blend to the safe stand
  max_step: 0.15             # [rad] a new sample farther than this (any joint) from the applied
                             #   reference is reached by a rate-limited transition, never a jump
  transition_speed: 0.5      # [rad/s] speed of transitions and of blends to the safe stand
  min_blend_time: 1.0        # [s] shortest blend to the safe stand
  max_abs_position: 20.0     # [rad] sanity bounds: a sample beyond them is rejected
  max_abs_velocity: 50.0     # [rad/s]
  max_abs_effort: 500.0      # [N m]

safe_stand:
  arm: hold                  # hold | parked | standing: where the arm goes when the stream stops
                             # (hold = keep the last reference: safe while grasping)

modes:
  initial: teleop            # teleop | autonomous
  complete_after: 0.3        # [s] after the last sample (index == count-1) the task counts as done
  auto_start_on_reference: true   # a sample with index 0 of a new trajectory_id starts a task
  fall_tilt_deg: 45.0        # [deg] base tilt at which the robot counts as fallen (a running task fails)
  fall_base_height_m: 0.08   # [m] base height below which the robot counts as fallen

joystick:
  # sensor_msgs/Joy: command = scale * axes[axis] (with deadband); buttons by index.
  axes:
    vx: {axis: 1, scale: 0.25}     # [m/s] forward (left stick up)
    vy: {axis: 0, scale: 0.15}     # [m/s] left (left stick left)
    yaw_rate: {axis: 3, scale: 0.5} # [rad/s] counter-clockwise (right stick left)
  deadband: 0.08
  timeout: 0.5               # [s] no Joy message for this long: command zero
  buttons:
    teleop: 0                # request teleop mode (also aborts a running task)
    autonomous: 1            # request autonomous mode

gait:
  period: 0.5                # [s] one trot cycle (two diagonal steps)
  duty: 0.55                 # stance fraction of each leg
  step_height: 0.07          # [m]
  base_height: null          # [m] base above the planner ground while walking (null: standing height)
  stance_width_extra: 0.0    # [m] lateral foot offset added to the standing footprint
  centre_on_com: true        # shift the footprint under the centre of mass (arm parked)
  k_velocity: 0.06           # [s] Raibert foot placement gain on the velocity error
  k_attitude: 1.5            # [-] roll/pitch feedback through the feet (0: off). Turning in place on the 8° ramp,
                             # 4 half-turns from each of 3 stances: 0 -> 3 of 3 fell, 1.0-2.0 -> none fell
  max_accel: 0.5             # [m/s^2] command rate limit
  stop_after: 0.6            # [s] of zero command before the legs stop stepping
  ik_iterations: 2            # Newton steps per tick (warm-started)
