# MuJoCo simulation parameters for roloma_sim (units: s, m, kg, rad).
# The robot itself (joints, masses, limits, foot radius, default friction) comes from config/robot.yaml
# and the URDF; this file only holds simulator settings.
physics:
  timestep: 0.001            # [s]
  integrator: implicitfast   # euler | rk4 | implicit | implicitfast
  solver: newton             # newton | cg | pgs
  iterations: 50
  tolerance: 1.0e-10
  ls_iterations: 20
  cone: elliptic             # elliptic | pyramidal
  impratio: 10.0             # friction-to-normal impedance ratio (elliptic cones): less slip
  noslip_iterations: 5       # post-solve no-slip iterations. Measured (standing, joint PD 400 Hz, 30 s):
                             # feet settle by ~1 mm then stay; with 0 here, elliptic + impratio 10 +
                             # implicitfast creeps ~8 mm/s (pyramidal + impratio 1 does not)
  noslip_tolerance: 1.0e-6
  gravity: [0.0, 0.0, -9.81] # [m/s^2], same as Pinocchio's model.gravity

contact:
  # Applied to the robot's collision geoms and to environment geoms (floor, ramps, props).
  solref: [0.005, 1.0]                  # [time constant s, damping ratio]; keep time constant >= 2 timestep
  solimp: [0.9, 0.95, 0.001, 0.5, 2.0]  # impedance (dmin, dmax, width m, midpoint, power)
  condim: 3                             # point contact with friction cone (3) ; 4/6 add torsion/rolling
  margin: 0.0                           # [m]
  torsional_friction: 0.005             # geom friction[1] [m]
  rolling_friction: 0.0001              # geom friction[2] [m]

floor:
  size: [20.0, 20.0]          # [m] half sizes of the ground plane (rendered)
  checker: [0.35, 0.4, 0.45, 0.55, 0.6, 0.65]   # rgb1, rgb2 of the checker texture
  texrepeat: 4                # checker repeats per metre (texuniform): 0.25 m cells
  reflectance: 0.15          # only drawn when render.reflections is true

meshes:
  max_faces: 6000             # per converted visual mesh (vertex-clustering decimation)
  visual: true                # add the converted URDF meshes as visual geoms (group 2)

render:
  width: 640
  height: 480
  shadows: false              # ~0.2 s instead of ~0.06-0.09 s per 640x480 frame on CPU (llvmpipe)
  shadow_size: 2048           # shadow map [px]
  shadow_clip: 2.0            # directional-light shadow range (x model extent); 1 gives shadow acne
  reflections: false
  skybox: true
  fovy: 45.0                  # [deg] free-camera vertical field of view
  camera:                     # default 3/4 view of the robot base
    distance: 2.6             # [m]
    azimuth: 135.0            # [deg] about world z, 0 = looking along +x
    elevation: -20.0          # [deg]
    lookat_offset: [0.0, 0.0, -0.05]   # [m] added to the base position
  show_collision: false       # also show collision geoms (group 3)
  show_sites: false           # show sites (group 4)
  fps: 30                     # MP4 default frame rate
