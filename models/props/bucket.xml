<!-- A bucket on the ground hanging from a rope (a length-limited spatial tendon) that runs over a pulley to a
handle resting on two pegs: pulling the handle lifts the bucket. The handle is grasped by a weld.

Frame of this file: origin on the ground under the handle's rest position, x = along the rope towards the pulley,
z up. Drawn for its parameters' defaults (custom numerics below); roloma_sim.props._fit_bucket moves what follows
them: the handle at bucket_handle_height, the pulley's inlet bucket_pulley_distance further on and
bucket_pulley_height above the handle, the bucket right below the pulley's outlet (10 cm further), the mast 20 cm to
the side (the bucket rises clear of it), the bucket's mass bucket_bucket_mass [kg]. The pulling task's rope geometry uses
the same parameters (config/tasks/pull_rope.yaml, the same names). Frames named *_floor hold what stands on the
ground the planner sees (z = 0): roloma_sim.props puts each the robot's foot radius lower, as roloma_sim.scene does
for the floor. The rope may be as long as its path handle -> pulley -> bucket with the bucket standing on the floor
(it starts 1 mm above it) plus bucket_rope_slack. Units: m, kg, degrees. Contact parameters come from
config/sim.yaml. -->
<mujoco model="bucket">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <custom>
    <numeric name="bucket_rope_slack" data="0.005"/>        <!-- [m] rope length beyond its rest path -->
    <numeric name="bucket_handle_height" data="0.45"/>      <!-- [m] handle centre above the ground -->
    <numeric name="bucket_pulley_distance" data="1.0"/>     <!-- [m] pulley inlet from the handle, along x -->
    <numeric name="bucket_pulley_height" data="0.5"/>       <!-- [m] pulley inlet above the handle -->
    <numeric name="bucket_bucket_mass" data="1.1"/>         <!-- [kg] the bucket and what is in it -->
  </custom>
  <default>
    <site size="0.005 0 0"/>
    <default class="wall"><geom type="box" size="0.01 0.09 0.1" rgba="0.15 0.3 0.7 1"/></default>
    <default class="peg"><geom type="box" size="0.01 0.01 0.1" rgba="0.55 0.4 0.25 1" contype="2" conaffinity="2"/>
    </default>
  </default>
  <worldbody>
    <body name="bucket_frame">
      <frame name="bucket_frame_floor">
        <!-- two pegs under the handle's ends (the gripper takes its middle) on a low base. Contact bits 2/2: they
             hold the handle (bits 3/3) but never touch the robot (1/0): the planner knows nothing of them, they
             stand for a hook the gripper takes the handle off -->
        <geom name="bucket_base" type="box" size="0.06 0.1 0.02" pos="0 0 0.02" rgba="0.55 0.4 0.25 1"
              contype="2" conaffinity="2"/>
        <geom name="bucket_peg0" class="peg" pos="0 0.05 0.2"/>
        <geom name="bucket_peg1" class="peg" pos="0 -0.05 0.2"/>
        <geom name="bucket_mast" type="capsule" size="0.03" fromto="1.05 -0.2 0  1.05 -0.2 0.95"
              rgba="0.55 0.57 0.6 1"/>
      </frame>
      <!-- visual only: the pulley's arm and wheel; the rope wraps over the two sites on top of the wheel -->
      <geom name="bucket_arm" type="capsule" size="0.015" fromto="1.05 -0.2 0.95  1.05 0 0.95"
            rgba="0.55 0.57 0.6 1" contype="0" conaffinity="0"/>
      <geom name="bucket_pulley" type="cylinder" size="0.05 0.02" pos="1.05 0 0.95" euler="90 0 0"
            rgba="0.55 0.57 0.6 1" contype="0" conaffinity="0"/>
      <site name="bucket_pulley_in" pos="1.0 0 0.95" size="0.008"/>
      <site name="bucket_pulley_out" pos="1.1 0 0.95" size="0.008"/>
    </body>
    <frame name="bucket_floor">
      <body name="bucket_handle" pos="0 0 0.45">
        <freejoint name="bucket_handle_free"/>
        <geom name="bucket_handle_bar" type="capsule" size="0.015 0.06" euler="90 0 0"
              rgba="0.9 0.75 0.1 1" contype="3" conaffinity="3"/>
        <site name="bucket_grasp" size="0.012"/>
        <site name="bucket_rope_a" pos="0.02 0 0"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="2e-4 2e-4 2e-4"/>
      </body>
      <body name="bucket_bucket" pos="1.1 0 0.001">
        <freejoint name="bucket_bucket_free"/>
        <geom name="bucket_bucket_bottom" type="box" size="0.11 0.11 0.01" pos="0 0 0.01" rgba="0.15 0.3 0.7 1"/>
        <!-- walls start above the bottom plate: only the plate touches the floor (cheap contacts) -->
        <geom name="bucket_bucket_wall0" class="wall" pos="0.11 0 0.125"/>
        <geom name="bucket_bucket_wall1" class="wall" pos="0 0.11 0.125" euler="0 0 90"/>
        <geom name="bucket_bucket_wall2" class="wall" pos="-0.11 0 0.125" euler="0 0 180"/>
        <geom name="bucket_bucket_wall3" class="wall" pos="0 -0.11 0.125" euler="0 0 270"/>
        <site name="bucket_rope_b" pos="0 0 0.3"/>
        <inertial pos="0 0 0.1" mass="1.1" diaginertia="0.02 0.02 0.015"/>
      </body>
      <!-- the prop's target: the handle's rest pose (world-fixed, like a marker on the pegs) -->
      <site name="bucket_target" pos="0 0 0.45" size="0.02"/>
    </frame>
  </worldbody>
  <tendon>
    <spatial name="bucket_rope" range="0 2.2" width="0.006" rgba="0.8 0.75 0.6 1">
      <site site="bucket_rope_a"/>
      <site site="bucket_pulley_in"/>
      <site site="bucket_pulley_out"/>
      <site site="bucket_rope_b"/>
    </spatial>
  </tendon>
</mujoco>
