<!-- A bucket on the ground hanging from a rope (a length-limited spatial tendon) that runs over a pulley to a
handle lying on a platform: pulling the handle lifts the bucket. The handle is grasped by a weld.

Frame of this file: origin on the ground at the handle's rest position, x = towards the pulley, z up. The
platform (0.35 m high) is under the handle, the pulley 1.3 m high 0.9 m further on a mast, the bucket 1.25 m from
the handle. Frames named *_floor hold what stands on the ground the planner sees (z = 0): roloma_sim.props puts
each the robot's foot radius lower, as roloma_sim.scene does for the floor, and extends the mast down to it. The
rope may be as long as its path handle -> pulley -> bucket with the bucket standing on the floor (it starts 1 mm
above it) plus bucket_rope_slack. Units: m, kg, degrees. Contact parameters come from config/sim.yaml. -->
<mujoco model="bucket">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>
  <custom>
    <numeric name="bucket_rope_slack" data="0.005"/>   <!-- [m] rope length beyond its rest path -->
  </custom>
  <default>
    <site size="0.005 0 0"/>
    <default class="wall"><geom type="box" size="0.01 0.09 0.1" rgba="0.15 0.3 0.7 1"/></default>
  </default>
  <worldbody>
    <body name="bucket_frame">
      <frame name="bucket_frame_floor">
        <geom name="bucket_platform" type="box" size="0.35 0.3 0.175" pos="0.25 0 0.175" rgba="0.55 0.4 0.25 1"/>
      </frame>
      <geom name="bucket_mast" type="capsule" size="0.03" fromto="0.9 0 0  0.9 0 1.22" rgba="0.55 0.57 0.6 1"/>
      <!-- visual only: the rope wraps over the two sites on top of it -->
      <geom name="bucket_pulley" type="cylinder" size="0.05 0.02" pos="0.9 0 1.3" euler="90 0 0"
            rgba="0.55 0.57 0.6 1" contype="0" conaffinity="0"/>
      <site name="bucket_pulley_in" pos="0.85 0 1.345" size="0.008"/>
      <site name="bucket_pulley_out" pos="0.95 0 1.345" size="0.008"/>
    </body>
    <frame name="bucket_floor">
      <body name="bucket_handle" pos="0 0 0.365">
        <freejoint name="bucket_handle_free"/>
        <geom name="bucket_handle_bar" type="capsule" size="0.015 0.06" quat="0.5 0.5 0.5 0.5"
              rgba="0.9 0.75 0.1 1"/>
        <site name="bucket_grasp" size="0.012"/>
        <site name="bucket_rope_a" pos="0.02 0 0"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="2e-4 2e-4 2e-4"/>
      </body>
      <body name="bucket_bucket" pos="1.25 0 0.001">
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
      <!-- the prop's target: the handle's rest pose (world-fixed, like a marker on the platform) -->
      <site name="bucket_target" pos="0 0 0.365" size="0.02"/>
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
