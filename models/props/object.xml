<!-- A box with a handle on top (a toolbox or a jerrycan), lying on the ground, free to move; the gripper takes the
handle's middle by a weld (the pick_up task: config/tasks/pick_up.yaml, the same parameter names).

Frame of this file: origin on the ground below the box, z up. Drawn for its parameters' defaults (custom numerics
below); roloma_sim.props._fit_object moves what follows them: the box as tall as puts the handle's centre at
object_handle_height above the ground, its mass object_object_mass [kg] (the inertia a solid box's of that mass).
Frames named *_floor hold what stands on the ground the planner sees (z = 0): roloma_sim.props puts each the robot's
foot radius lower, as roloma_sim.scene does for the floor (the box starts 1 mm above it). Units: m, kg, degrees.
Contact parameters come from config/sim.yaml. -->
<mujoco model="object">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <custom>
    <numeric name="object_handle_height" data="0.2"/>     <!-- [m] handle centre above the ground -->
    <numeric name="object_object_mass" data="1.0"/>       <!-- [kg] the box and what is in it -->
  </custom>
  <worldbody>
    <frame name="object_floor">
      <!-- the body's origin is the box's centre; the handle 4.5 cm above the box's top -->
      <body name="object" pos="0 0 0.0785">
        <freejoint name="object_free"/>
        <geom name="object_box" type="box" size="0.08 0.06 0.0775" rgba="0.9 0.75 0.1 1"/>
        <geom name="object_post0" type="capsule" size="0.008" fromto="0 0.045 0.0775  0 0.045 0.1225"
              rgba="0.2 0.2 0.2 1"/>
        <geom name="object_post1" type="capsule" size="0.008" fromto="0 -0.045 0.0775  0 -0.045 0.1225"
              rgba="0.2 0.2 0.2 1"/>
        <geom name="object_handle" type="capsule" size="0.012" fromto="0 0.045 0.1225  0 -0.045 0.1225"
              rgba="0.2 0.2 0.2 1"/>
        <site name="object_grasp" pos="0 0 0.1225" size="0.012"/>
        <site name="object_target" pos="0 0 0.1225" size="0.015"/>
        <!-- m (b^2 + c^2) / 12 of the box -->
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.00320 0.00413 0.00333"/>
      </body>
    </frame>
  </worldbody>
</mujoco>
