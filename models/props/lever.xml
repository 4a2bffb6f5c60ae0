<!-- Lever (pull_lever task) on a hinge, a spring pushing it up against its rest stop (the upper joint limit).

Frame of this file = the pivot frame of the task: origin at the pivot, z = the hinge axis, handle at
L (cos φ x + sin φ y); the hinge angle is φ itself. The gripper holds the handle by a ball (connect) constraint
at lever_grasp. roloma_sim.props attaches the file at the pivot's pose and then
- sets the arm, the handle and the inertia (a rod of its mass about its end) to `length`, and the joint range
  to [min(final, rest) - overtravel, rest] (the rest stop above, room below the final angle); the hinge starts
  at the rest angle;
- puts frame lever_foot (drawn at the pillar's top, the bracket's end) on the contact floor straight below,
  world-aligned, and stretches the pillar up to that top.
Custom numerics are the parameters (name = lever_<task parameter>) with the values this file is drawn for.
Units: m, kg, degrees. Contact parameters (friction, solref, solimp) come from config/sim.yaml. -->
<mujoco model="lever">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <custom>
    <numeric name="lever_length" data="0.3"/>              <!-- [m] pivot to handle -->
    <numeric name="lever_rest_angle_deg" data="60"/>       <!-- [deg] where the spring holds it -->
    <numeric name="lever_final_angle_deg" data="-20"/>     <!-- [deg] where the task pulls it to -->
    <numeric name="lever_overtravel_deg" data="10"/>       <!-- [deg] joint range beyond the lower of the two -->
  </custom>
  <default>
    <site size="0.01 0 0"/>
    <default class="metal"><geom rgba="0.55 0.57 0.6 1"/></default>
  </default>
  <worldbody>
    <body name="lever_base">
      <!-- pivot housing on the far side of the lever plane (-z), a bracket behind it (away from the handle) -->
      <geom name="lever_housing" class="metal" type="box" size="0.05 0.05 0.03" pos="0 0 -0.05"/>
      <geom name="lever_bracket" class="metal" type="capsule" size="0.02" fromto="0 0 -0.05  -0.12 0 -0.05"/>
      <frame name="lever_foot" pos="-0.12 0 -0.05">
        <geom name="lever_pillar" class="metal" type="capsule" size="0.03" fromto="0 0 0.03  0 0 0.6"/>
        <geom name="lever_plate" class="metal" type="box" size="0.12 0.12 0.015" pos="0 0 0.015"/>
      </frame>
      <site name="lever_target" size="0.02"/>
    </body>
    <body name="lever">
      <joint name="lever_hinge" type="hinge" axis="0 0 1" range="-30 60" stiffness="1.5" springref="90"
             damping="0.05" armature="0.001"/>
      <geom name="lever_arm" type="capsule" size="0.012" fromto="0 0 0  0.3 0 0" rgba="0.9 0.75 0.1 1"/>
      <!-- handle across the lever plane (along the hinge axis); visual only, the gripper holds it -->
      <geom name="lever_handle" type="capsule" size="0.016 0.05" pos="0.3 0 0" rgba="0.75 0.12 0.1 1"
            contype="0" conaffinity="0"/>
      <site name="lever_grasp" pos="0.3 0 0" size="0.012"/>
      <inertial pos="0.15 0 0" mass="0.4" diaginertia="0.002 0.012 0.012"/>
    </body>
  </worldbody>
  <contact>
    <exclude body1="lever_base" body2="lever"/>
  </contact>
</mujoco>
