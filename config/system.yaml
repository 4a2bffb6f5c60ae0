# The running system (roloma launch): the one source of topic and service names (read through
# roloma_planner.ros.names by every node, the launcher, the operator tools, replay and the tests), and
# the nodes' settings. Schema: roloma_planner/ros/settings.py (unknown or missing keys are errors).
domain_id: 42                            # default ROS_DOMAIN_ID of `roloma launch` / `roloma call` (env wins)
topics:
  joint_states: /joint_states            # sensor_msgs/JointState (simulator)
  odom: /roloma/odom                     # nav_msgs/Odometry (simulator)
  mode: /roloma/mode                     # std_msgs/String, latched (mode switcher)
  mode_request: /roloma/mode_request     # std_msgs/String: teleop | autonomous (operator -> mode switcher)
  reference: /roloma/reference           # roloma_msgs/JointReference, 400 Hz (planner -> controller)
  trajectory: /roloma/planned_trajectory # trajectory_msgs/JointTrajectory, latched
  whole_body_trajectory: /roloma/planned_whole_body  # roloma_msgs/WholeBodyTrajectory, latched
  suf: /roloma/suf                       # roloma_msgs/SufProfile, latched
  suf_markers: /roloma/suf_markers       # visualization_msgs/MarkerArray, latched
  progress: /roloma/progress             # roloma_msgs/SolverProgress
  execute: /roloma/execute               # roloma_msgs/WholeBodyTrajectory (planner -> streamer)
  streamer_status: /roloma/streamer/status  # std_msgs/String (JSON), latched
  planner_status: /roloma/planner/status # std_msgs/String (JSON), latched
  mocap: /roloma/mocap/{prop}/pose       # geometry_msgs/PoseStamped, world frame
  mocap_in_base: /roloma/mocap/{prop}/pose_in_base  # geometry_msgs/PoseStamped, base frame
  prop_joints: /roloma/prop_joints       # sensor_msgs/JointState: the props' hinge angles (simulator)
  terrain: /roloma/terrain               # std_msgs/String (JSON), latched: the surfaces the feet stand on
                                         # (simulator; roloma_planner.model.terrain), the planner plans on them
  joy: /joy                              # sensor_msgs/Joy
  cmd_vel: /cmd_vel                      # geometry_msgs/Twist: teleop velocity (base frame), the mobile-robot convention
  host_latency: /roloma/host/latency     # std_msgs/String (JSON), 2 Hz (host monitor)
  sim_outcome: /roloma/sim/outcome       # std_msgs/String (JSON), latched: what the robot did in a task
  sim_status: /roloma/sim/status         # std_msgs/String (JSON): sim time, real-time factor, counters
  sim_events: /roloma/sim/events         # std_msgs/String: the simulator's event log
  task_outcome: /roloma/task_outcome     # std_msgs/String (JSON), latched: judged outcome per trajectory
  clock: /clock                          # rosgraph_msgs/Clock: sim time (simulator)
  tf: /tf                                # tf2_msgs/TFMessage (simulator)
  tf_static: /tf_static                  # tf2_msgs/TFMessage, latched
  robot_description: /robot_description  # std_msgs/String, latched: the URDF
  diagnostics: /diagnostics              # diagnostic_msgs/DiagnosticArray, 1 Hz (every node)
  rosout: /rosout                        # rcl_interfaces/Log
services:
  task: /roloma/{task}                   # roloma_msgs/TaskRequest, one per task
  plan: /roloma/plan                     # roloma_msgs/TaskRequest, task named in the request
  analyze: /roloma/analyze               # roloma_msgs/AnalyzeTrajectory
  run_task: /roloma/run_task             # action roloma_msgs/RunTask: a task with feedback and cancel
  set_autonomous: /roloma/sim/set_autonomous   # std_srvs/SetBool
  start_task: /roloma/sim/start_task     # std_srvs/Trigger
  abort: /roloma/sim/abort               # std_srvs/Trigger
  grasp: /roloma/sim/grasp               # std_srvs/Trigger
  release: /roloma/sim/release           # std_srvs/Trigger
  stream_stop: /roloma/streamer/stop     # std_srvs/Trigger
host_monitor:                            # roloma_planner/system/host_latency.py: is a stall ours or the host's?
  enabled: false                         # off by default: its SCHED_FIFO 99 witness preempts every CPU 4000
                                         # times a second, which cost the simulator ~0.28 of its loop's wall
                                         # time (measured); execution runs in sim time, so host stalls no
                                         # longer change what the robot does. `roloma bench latency` or
                                         # enabled: true to watch the host
  period_us: 250                         # [µs] wake-up period of the SCHED_FIFO 99 witness thread on each CPU
  threshold_us: 500                      # [µs] later wake-ups are reported as silent intervals
simulator:                               # the simulator node (ROS parameters of the same names override these)
  task: turn_wheel                       # the task whose prop stands in front of the robot
  props: true                            # build the props (false: the robot alone)
  layout: task                           # task: the task's prop in front of the robot, the others at stations;
                                         # facility: every prop at its station (config/facility.yaml, the mission's)
  start_x: 0.0                           # [m] where the robot starts, standing on the terrain there (a ramp:
  start_y: 0.0                           # [m]   tilted with it, each foot on the surface under it)
  start_yaw_deg: 0.0                     # [deg] its heading
  initial_mode: ""                       # teleop | autonomous ("" = config/controller.yaml modes.initial)
  controller_config: controller          # the controller's config (a name under config/ or a path)
  physics_rate_hz: 0.0                   # [Hz] 0 = config/sim.yaml's timestep
  control_rate_hz: 0.0                   # [Hz] 0 = config/controller.yaml's rate_hz
  joint_state_rate_hz: 0.0               # [Hz] 0 = every control tick
  mocap_rate_hz: 50.0                    # [Hz] motion-capture poses of the props
  status_rate_hz: 10.0                   # [Hz] /roloma/sim/status
  clock_rate_hz: 100.0                   # [Hz] /clock
  tf_rate_hz: 50.0                       # [Hz] /tf
  publish_clock: true                    # publish /clock (the system's sim time)
  mocap_noise_position: 0.0              # [m] Gaussian noise on the motion-capture positions
  mocap_noise_rotation: 0.0              # [rad] Gaussian noise on the motion-capture rotations
  seed: 0                                # of the motion-capture noise
  realtime: true                         # pace the simulation (false: as fast as possible)
  rtf_window_s: 10.0                     # [s, wall] window of the reported real-time factor
  pace_period_s: 0.01                    # [s, wall] the pacing loop's step
  reference_topic: ""                    # "" = topics.reference
  joy_topic: ""                          # "" = topics.joy
  cmd_vel_topic: ""                      # "" = topics.cmd_vel
  real_time_factor: 1.0                  # pace: simulated seconds per wall second (< 1: a slow host on
                                         # purpose; `roloma launch --sim-rtf`). Tasks run in simulated
                                         # time, so their outcome does not depend on it
planner:
  stream_lookahead_s: 0.5                # [s, sim] samples are sent this far ahead of the sim clock
  stream_start_delay_s: 0.25             # [s, sim] the first sample applies this long after the clock seen
                                         # (covers the /clock message's own delivery delay on a busy host)
  default_objective: baseline
  default_rate_hz: 0.0                   # <= 0: the task's own default
  max_start_speed: 0.05                  # [m/s, rad/s] the robot must be at rest to plan from its state
  rest_timeout: 15.0                     # [s, sim] wait this long for it to come to rest before refusing
  state_timeout: 2.0                     # [s, wall] no joint states / odometry for this long: no state
  state_first_timeout: 10.0              # [s, wall] a request subscribes to the state and waits this long for its
                                         # first messages (discovery: 2 s were too short once on a loaded host)
  mocap_props: {turn_wheel: wheel, pull_lever: lever, reach_point: "", raise_foot: "", pull_rope: bucket,
                pick_up: object, push_gate: gate}
  execution_timeout: 120.0               # [s, sim] after the trajectory's end: no outcome by then = failed
  solve_time_limit_s: 300.0              # [s, wall] IPOPT's max_wall_time for every request (a request may ask less)
  solve_memory_limit_mb: 12000           # [MiB] resident memory of the planner: a solve above it is stopped
  progress_every: 1                      # publish every n-th solver iteration
  library: ""                            # behaviour library (SQLite) to serve requests from; "" = off,
                                         # "default" = config/library.yaml's database
