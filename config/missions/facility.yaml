# The default mission (`roloma mission`, `make demo`): what the paper's operator did in its facility (Sec. 4.1),
# in config/facility.yaml's layout. Walking legs are an operator's velocity stick on /cmd_vel, closed on /odom
# (roloma_planner.operator), through waypoints [x m, y m, heading deg]; `facing: false` walks without turning to face
# the way (backwards down a slope). Task legs are service calls: the planner plans from wherever the robot stopped,
# to the prop's motion-capture pose. Each leg is judged from the robot's state (position reached, prop angle, object
# height, no fall).
description: Turn the wheel, pull the lever, push the gate from the ramp, pick the object up, walk back
start: [0.0, 0.0, 0.0]                  # [x m, y m, heading deg] the robot starts standing here
walk_limits: [0.2, 0.1, 0.3]            # [m/s, m/s, rad/s] the operator's stick: forward, sideways, turning
                                        # (at 0.25 m/s, 0.4 rad/s the trot once tilted 12 deg on the flat and fell)
walk_tolerance: [0.05, 5.0]             # [m, deg] a waypoint is reached within this
legs:
  - {name: turn the wheel, task: turn_wheel}
  - {name: walk to the lever, walk: [[0.0, 3.0, 90.0]]}
  - {name: pull the lever, task: pull_lever}
  - {name: walk up the ramp, walk: [[-0.9, 0.0, -90.0], [-0.9, -3.0, 0.0], [1.55, -3.0, 0.0]]}
  - {name: push the gate open, task: push_gate}
  - {name: back down the ramp, walk: [[-0.9, -3.0, 0.0]], facing: false}   # (on the old 1 m ramp 2 of 3 off-centre turns at the gate station stepped off its edge; README)
  - {name: walk to the object, walk: [[-0.9, -1.6, 90.0], [3.0, -1.0, 0.0]]}
  - {name: pick the object up, task: pick_up}
  - {name: walk back, walk: [[-0.5, -1.0, 180.0], [0.0, 0.0, 0.0]]}
