<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>roloma</name>
  <version>0.1.0</version>
  <description>
    Robust loco-manipulation planning for quadrupeds with arms (ANYmal B + Kinova j2s6s200):
    whole-body trajectory optimisation that maximises the smallest unrejectable force, a MuJoCo
    simulator with a 400 Hz feed-forward + PD controller, MCAP logging and replay.
  </description>
  <maintainer email="roloma@example.com">roloma developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <depend>roloma_msgs</depend>
  <depend>tf2_msgs</depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>example-robot-data</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip-only dependencies (no rosdep keys): casadi, clarabel, mujoco, mcap, mcap-ros2-support,
       rosbags, imageio, imageio-ffmpeg, trimesh, pycollada; pinned in requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
