<!-- Hand wheel (turn_wheel task) on a hinge with damping and dry friction, on a post behind it.

Frame of this file = the wheel frame of the task: origin at the hub, z = the axle pointing towards the robot,
rim point p(θ) = r (cos θ x + sin θ y). The hinge angle is θ - θ0 (θ0 = the grasp angle, where the handle knob
sits on the rim; the knob spins freely on its own hinge, and the gripper holds it by a ball (connect)
constraint). roloma_sim.props attaches the file at the wheel's pose and then
- scales the rim and the spokes to `radius`, turns the spokes with θ0 (none under the knob), puts the knob at θ0
  on the rim and gives the wheel the inertia of a ring of its mass (2 m r^2 / 2, m r^2 / 2, m r^2 about the axle);
- puts frame wheel_foot (drawn at the pillar's top, the axle's back end) on the contact floor straight below,
  world-aligned, and stretches the pillar up to that top.
Custom numerics are the parameters (name = wheel_<task parameter>) with the values this file is drawn for.
Units: m, kg, degrees. Contact parameters (friction, solref, solimp) come from config/sim.yaml. -->
<mujoco model="wheel">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <custom>
    <numeric name="wheel_radius" data="0.15"/>            <!-- [m] rim radius -->
    <numeric name="wheel_start_angle_deg" data="90"/>     <!-- [deg] θ0: the knob's angle on the rim -->
  </custom>
  <default>
    <site size="0.01 0 0"/>
    <default class="metal"><geom rgba="0.55 0.57 0.6 1"/></default>
    <default class="red"><geom rgba="0.75 0.12 0.1 1"/></default>
  </default>
  <worldbody>
    <body name="wheel_stand">
      <geom name="wheel_axle" class="metal" type="capsule" size="0.02" fromto="0 0 -0.015  0 0 -0.12"/>
      <frame name="wheel_foot" pos="0 0 -0.12">
        <geom name="wheel_pillar" class="metal" type="capsule" size="0.035" fromto="0 0 0.03  0 0 0.75"/>
        <geom name="wheel_plate" class="metal" type="box" size="0.15 0.15 0.015" pos="0 0 0.015"/>
      </frame>
      <site name="wheel_target" size="0.02"/>
    </body>
    <body name="wheel">
      <joint name="wheel_hinge" type="hinge" axis="0 0 1" damping="0.15" frictionloss="0.25" armature="0.002"/>
      <geom name="wheel_rim0" class="red" type="capsule" size="0.012" fromto="0.15 0 0  0.138581929877 0.0574025148548 0"/>
      <geom name="wheel_rim1" class="red" type="capsule" size="0.012" fromto="0.138581929877 0.0574025148548 0  0.106066017178 0.106066017178 0"/>
      <geom name="wheel_rim2" class="red" type="capsule" size="0.012" fromto="0.106066017178 0.106066017178 0  0.0574025148548 0.138581929877 0"/>
      <geom name="wheel_rim3" class="red" type="capsule" size="0.012" fromto="0.0574025148548 0.138581929877 0  0 0.15 0"/>
      <geom name="wheel_rim4" class="red" type="capsule" size="0.012" fromto="0 0.15 0  -0.0574025148548 0.138581929877 0"/>
      <geom name="wheel_rim5" class="red" type="capsule" size="0.012" fromto="-0.0574025148548 0.138581929877 0  -0.106066017178 0.106066017178 0"/>
      <geom name="wheel_rim6" class="red" type="capsule" size="0.012" fromto="-0.106066017178 0.106066017178 0  -0.138581929877 0.0574025148548 0"/>
      <geom name="wheel_rim7" class="red" type="capsule" size="0.012" fromto="-0.138581929877 0.0574025148548 0  -0.15 0 0"/>
      <geom name="wheel_rim8" class="red" type="capsule" size="0.012" fromto="-0.15 0 0  -0.138581929877 -0.0574025148548 0"/>
      <geom name="wheel_rim9" class="red" type="capsule" size="0.012" fromto="-0.138581929877 -0.0574025148548 0  -0.106066017178 -0.106066017178 0"/>
      <geom name="wheel_rim10" class="red" type="capsule" size="0.012" fromto="-0.106066017178 -0.106066017178 0  -0.0574025148548 -0.138581929877 0"/>
      <geom name="wheel_rim11" class="red" type="capsule" size="0.012" fromto="-0.0574025148548 -0.138581929877 0  0 -0.15 0"/>
      <geom name="wheel_rim12" class="red" type="capsule" size="0.012" fromto="0 -0.15 0  0.0574025148548 -0.138581929877 0"/>
      <geom name="wheel_rim13" class="red" type="capsule" size="0.012" fromto="0.0574025148548 -0.138581929877 0  0.106066017178 -0.106066017178 0"/>
      <geom name="wheel_rim14" class="red" type="capsule" size="0.012" fromto="0.106066017178 -0.106066017178 0  0.138581929877 -0.0574025148548 0"/>
      <geom name="wheel_rim15" class="red" type="capsule" size="0.012" fromto="0.138581929877 -0.0574025148548 0  0.15 0 0"/>
      <frame name="wheel_spokes" euler="0 0 90">   <!-- turned by θ0; spokes at θ0 + 60°, 180°, 300°, 0.95 r long -->
        <geom name="wheel_spoke0" class="red" type="capsule" size="0.008" fromto="0 0 0  0.07125 0.123408620039 0"/>
        <geom name="wheel_spoke1" class="red" type="capsule" size="0.008" fromto="0 0 0  -0.1425 0 0"/>
        <geom name="wheel_spoke2" class="red" type="capsule" size="0.008" fromto="0 0 0  0.07125 -0.123408620039 0"/>
      </frame>
      <geom name="wheel_hub" class="red" type="cylinder" size="0.03 0.02"/>
      <inertial pos="0 0 0" mass="2" diaginertia="0.0225 0.0225 0.045"/>
      <body name="wheel_handle" pos="0 0.15 0">
        <joint name="wheel_handle_spin" type="hinge" axis="0 0 1" damping="0.002" armature="0.0005"/>
        <!-- visual only: the gripper holds the knob, it does not collide with it -->
        <geom name="wheel_knob" type="cylinder" size="0.014 0.03" pos="0 0 0.03" rgba="0.9 0.75 0.1 1"
              contype="0" conaffinity="0"/>
        <site name="wheel_grasp" size="0.012"/>
        <inertial pos="0 0 0.03" mass="0.05" diaginertia="2e-5 2e-5 5e-6"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="wheel_stand" body2="wheel"/>
    <exclude body1="wheel_stand" body2="wheel_handle"/>
  </contact>
</mujoco>
