# The running system (roloma launch): topic and service names shared by the planner node, the
# launcher, the operator tools and the tests. The simulator node's own names are documented in
# roloma_sim/node.py; the ones the planner uses are repeated here.
domain_id: 42                            # default ROS_DOMAIN_ID of `roloma launch` / `roloma call` (env wins)
topics:
  joint_states: /joint_states            # sensor_msgs/JointState (simulator)
  odom: /roloma/odom                     # nav_msgs/Odometry (simulator)
  mode: /roloma/mode                     # std_msgs/String, latched (mode switcher)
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
  joy: /joy                              # sensor_msgs/Joy
  host_latency: /roloma/host/latency     # std_msgs/String (JSON), 2 Hz (host monitor)
services:
  task: /roloma/{task}                   # roloma_msgs/TaskRequest, one per task
  plan: /roloma/plan                     # roloma_msgs/TaskRequest, task named in the request
  analyze: /roloma/analyze               # roloma_msgs/AnalyzeTrajectory
  set_autonomous: /roloma/sim/set_autonomous   # std_srvs/SetBool
  grasp: /roloma/sim/grasp               # std_srvs/Trigger
  release: /roloma/sim/release           # std_srvs/Trigger
  stream_stop: /roloma/streamer/stop     # std_srvs/Trigger
host_monitor:                            # roloma_planner/host_latency.py: is a stall ours or the host's?
  enabled: true
  period_us: 250                         # [µs] wake-up period of the SCHED_FIFO 99 witness thread on each CPU
  threshold_us: 500                      # [µs] later wake-ups are reported as silent intervals
planner:
  stream_rate_hz: 400.0
  default_objective: baseline
  default_rate_hz: 0.0                   # <= 0: the task's own default
  max_start_speed: 0.05                  # [m/s, rad/s] the robot must be at rest to plan from its state
  rest_timeout: 15.0                     # [s] wait this long for it to come to rest before refusing
  state_timeout: 2.0                     # [s] joint states / odometry older than this are stale
  mocap_props: {turn_wheel: wheel, pull_lever: lever, reach_point: "", raise_foot: "", pull_rope: ""}
  grasp_tasks: [turn_wheel, pull_lever]  # grasp the prop at the end of the reach phase
  progress_every: 1                      # publish every n-th solver iteration
