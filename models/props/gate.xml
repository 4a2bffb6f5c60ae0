<!-- A ramp rising 8° and, beside its top, a gate on a vertical hinge (damping, weak closing spring) closing
across the path beyond a landing; grasped at its knob by a ball (connect) constraint at gate_grasp.

Frame of this file: origin at the ramp's low end on the ground, x = uphill, z up. The ramp is 1.4 m long and
1 m wide (top end at x = 1.4 cos 8° = 1.38638, z = 1.4 sin 8° = 0.194842); the landing (0.8 m) follows it at the
top's height; the gate hinge stands 0.5 m beyond the top, 0.5 m to the left; the panel (0.8 m wide, 0.9 m high)
closes along -y; hinge angle 0 = closed, it opens away from the ramp (negative angles).
Frames named *_floor hold what stands on a surface the planner sees (the ground z = 0, the ramp's top face):
roloma_sim.props puts each the robot's foot radius below that surface, as roloma_sim.scene does for the floor
and ramps, and extends the post down to the floor. The ramp uses the scene's material ramp_material (so this
file does not compile alone). Units: m, kg, degrees. Contact parameters come from config/sim.yaml. -->
<mujoco model="gate">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <default>
    <site size="0.01 0 0"/>
  </default>
  <worldbody>
    <!-- the ramp's top face (its middle), a 5 cm plate below it; the scene's ramp material -->
    <frame name="gate_ramp_top" pos="0.693187648119 0 0.097421170672" euler="0 -8 0">
      <frame name="gate_ramp_floor">
        <geom name="gate_ramp" type="box" size="0.7 0.5 0.025" pos="0 0 -0.025" material="ramp_material"/>
      </frame>
    </frame>
    <frame name="gate_floor">
      <geom name="gate_landing" type="box" size="0.4 0.5 0.097421170672" pos="1.78637529624 0 0.097421170672"
            rgba="0.55 0.4 0.25 1"/>
    </frame>
    <body name="gate_post">
      <geom name="gate_post" type="capsule" size="0.03" fromto="1.88637529624 0.5 0  1.88637529624 0.5 1.14484234134"
            rgba="0.55 0.57 0.6 1"/>
      <site name="gate_target" pos="1.88637529624 0.5 0.194842341344" size="0.02"/>
    </body>
    <body name="gate" pos="1.88637529624 0.5 0.194842341344">
      <joint name="gate_hinge" type="hinge" axis="0 0 1" range="-100 5" damping="2" stiffness="2" springref="0"/>
      <geom name="gate_panel" type="box" size="0.015 0.4 0.45" pos="0 -0.44 0.5" rgba="0.15 0.3 0.7 1"/>
      <!-- visual only: the gripper holds the knob -->
      <geom name="gate_knob" type="capsule" size="0.015 0.05" pos="-0.05 -0.75 0.54" euler="0 90 0"
            rgba="0.9 0.75 0.1 1" contype="0" conaffinity="0"/>
      <site name="gate_grasp" pos="-0.05 -0.75 0.54" size="0.012"/>
      <!-- 6 kg panel: m w^2/3, m w^2/3 + m h^2/12, m h^2/12 (w = 0.8, h = 0.9 m) -->
      <inertial pos="0 -0.4 0.45" mass="6" diaginertia="1.28 1.685 0.405"/>
    </body>
  </worldbody>
  <contact>
    <exclude body1="gate_post" body2="gate"/>
  </contact>
</mujoco>
