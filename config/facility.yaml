# The facility a mission walks through (`roloma mission`; the simulator with `layout: facility`, config/system.yaml):
# where the robot stands to do each task, and the props placed for those stances, each at its task's default target
# for a robot standing there (config/tasks/<task>.yaml target_in_base). Poses: [x m, y m, heading deg], world.
stations:
  turn_wheel: [0.0, 0.0, 0.0]      # the hand wheel in front of the start
  pull_lever: [0.0, 3.0, 90.0]     # the lever 3 m to the left, facing +y
  pick_up: [3.0, -1.0, 0.0]        # the object on the floor in front of it
  push_gate: [1.55, -3.0, 0.0]     # 0.95 m up the ramp, the gate ahead on its landing
gate: [0.6, -3.0, 0.0]             # the ramp's low end and its uphill heading (models/props/gate.xml: ramp, landing, gate)
bucket: [-2.4, 0.0, 180.0]         # the rope handle's stand, its pulley and bucket beyond it
