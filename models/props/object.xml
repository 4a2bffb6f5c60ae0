<!-- A box (0.1 m, 0.3 kg) resting on the ground, free to move; grasped by a weld at its centre.

Frame of this file: origin on the ground below the box, z up. Frames named *_floor hold what stands on the
ground the planner sees (z = 0): roloma_sim.props puts each the robot's foot radius lower, as roloma_sim.scene
does for the floor (the box starts 1 mm above it). Units: m, kg. Contact parameters come from config/sim.yaml. -->
<mujoco model="object">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <worldbody>
    <frame name="object_floor">
      <body name="object" pos="0 0 0.051">
        <freejoint name="object_free"/>
        <geom name="object_box" type="box" size="0.05 0.05 0.05" rgba="0.9 0.75 0.1 1"/>
        <site name="object_grasp" size="0.01 0 0"/>
        <site name="object_target" size="0.015 0 0"/>
        <!-- m (2a)^2 / 6 about each axis (a = 0.05 half size) -->
        <inertial pos="0 0 0" mass="0.3" diaginertia="0.0005 0.0005 0.0005"/>
      </body>
    </frame>
  </worldbody>
</mujoco>
