<!-- A ramp rising 8° to a landing, and on the landing a gate on a vertical hinge (damping and friction: it stays where it is left) across
the way up; its knob is grasped by a ball (connect) constraint at gate_grasp and pushed open away from the ramp.

Frame of this file: origin at the ramp's low end on the ground, x = uphill, z up. The ramp is 1.4 m long and
2 m wide, from y = 0.5 (left) to y = -1.5 (top end at x = 1.4 cos 8° = 1.38638, z = 1.4 sin 8° = 0.194842); the
landing (1.4 m deep, as wide) follows it at the top's height. The gate's hinge stands 0.264 m into the landing
(x = 1.65) and 0.3 m to the left of the origin; its panel (0.42 m wide, 0.8 m high) closes along -y, across the
ramp's left metre: the right metre is a lane to the landing beside the gate, room for the robot to stand on the
landing and turn on it; hinge angle 0 = closed, positive = open away from the ramp (+x). The knob sits
gate_knob_distance from the hinge along the closed panel and gate_knob_offset in front of it (towards the ramp), at
gate_knob_height above the landing; the target frame `gate_target` is the hinge's axis at the knob's height, its x
axis the way up (the push task, config/tasks/push_gate.yaml, uses the same parameter names).
Walkable surfaces (the planner's terrain, `roloma_sim.props.terrain_patches`): the top faces of the box geoms whose
names end in _ramp or _landing.
Frames named *_floor hold what stands on a surface the planner sees (the ground z = 0, the ramp's top face):
roloma_sim.props puts each the robot's foot radius below that surface, as roloma_sim.scene does for the floor
and ramps, and extends the post down to the floor. The ramp uses the scene's material ramp_material (so this
file does not compile alone). Units: m, kg, degrees. Contact parameters come from config/sim.yaml. -->
<mujoco model="gate">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <custom>
    <numeric name="gate_knob_distance" data="0.35"/>    <!-- [m] knob from the hinge along the closed panel -->
    <numeric name="gate_knob_offset" data="0.05"/>      <!-- [m] knob in front of the panel (towards the ramp) -->
    <numeric name="gate_knob_height" data="0.45"/>      <!-- [m] knob above the landing -->
  </custom>
  <default>
    <site size="0.01 0 0"/>
  </default>
  <worldbody>
    <!-- the ramp's top face (its middle), a 5 cm plate below it; the scene's ramp material -->
    <frame name="gate_ramp_top" pos="0.693187648119 0 0.097421170672" euler="0 -8 0">
      <frame name="gate_ramp_floor">
        <geom name="gate_ramp" type="box" size="0.7 1.0 0.025" pos="0 -0.5 -0.025" material="ramp_material"/>
      </frame>
    </frame>
    <frame name="gate_floor">
      <geom name="gate_landing" type="box" size="0.7 1.0 0.097421170672" pos="2.08637529624 -0.5 0.097421170672"
            rgba="0.55 0.4 0.25 1"/>
    </frame>
    <body name="gate_post">
      <geom name="gate_post" type="capsule" size="0.03" fromto="1.65 0.3 0  1.65 0.3 1.0"
            rgba="0.55 0.57 0.6 1"/>
      <site name="gate_target" pos="1.65 0.3 0.644842341344" size="0.02"/>
    </body>
    <body name="gate" pos="1.65 0.3 0.194842341344">
      <joint name="gate_hinge" type="hinge" axis="0 0 1" range="-5 100" damping="2" frictionloss="0.5"/>
      <geom name="gate_panel" type="box" size="0.015 0.19 0.4" pos="0 -0.23 0.45" rgba="0.15 0.3 0.7 1"/>
      <!-- visual only: the gripper holds the knob -->
      <geom name="gate_knob" type="capsule" size="0.015 0.035" pos="-0.05 -0.35 0.45" euler="0 90 0"
            rgba="0.9 0.75 0.1 1" contype="0" conaffinity="0"/>
      <site name="gate_grasp" pos="-0.05 -0.35 0.45" size="0.012"/>
      <!-- a 3 kg panel (0.38 x 0.8 x 0.03 m) about its centre: m (b^2 + c^2) / 12 -->
      <inertial pos="0 -0.23 0.45" mass="3" diaginertia="0.196 0.16 0.036"/>
    </body>
  </worldbody>
  <contact>
    <exclude body1="gate_post" body2="gate"/>
  </contact>
</mujoco>
