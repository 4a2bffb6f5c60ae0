# Robot description for roloma: ANYmal B + Kinova j2s6s200 (example-robot-data).
# Everything the code needs to know about the robot beyond the URDF lives here;
# no other file hard-codes joint names, frames or limits.
urdf:
  package: example-robot-data            # resolved under <site-packages>/cmeel.prefix/share/
  path: robots/anymal_b_simple_description/robots/anymal-kinova.urdf
  srdf: robots/anymal_b_simple_description/srdf/anymal-kinova.srdf
  reference_configuration: standing_with_arm_up
legs:                                    # order used for feet, forces and stance arrays
  LF: {foot: LF_FOOT, joints: [LF_HAA, LF_HFE, LF_KFE]}
  LH: {foot: LH_FOOT, joints: [LH_HAA, LH_HFE, LH_KFE]}
  RF: {foot: RF_FOOT, joints: [RF_HAA, RF_HFE, RF_KFE]}
  RH: {foot: RH_FOOT, joints: [RH_HAA, RH_HFE, RH_KFE]}
arm:
  joints: [j2s6s200_joint_1, j2s6s200_joint_2, j2s6s200_joint_3,
           j2s6s200_joint_4, j2s6s200_joint_5, j2s6s200_joint_6]
  end_effector: j2s6s200_end_effector
# Reflected rotor inertia [kg m^2] added to both Pinocchio (model.armature) and
# MuJoCo (dof_armature). Arm joint 6 has a link inertia of only 8e-4 kg m^2.
armature:
  legs: 0.0
  arm: [0.0, 0.0, 0.0, 0.005, 0.005, 0.005]
# Leg joint ranges [rad]. The URDF allows ±9.42 rad (no limit), which lets an optimiser fold a leg
# through a full turn or crouch the base onto the ground; these keep the knees bent the ANYmal way.
# Keys are joint-name suffixes per leg side (front/hind); values [lower, upper].
leg_limits:
  front: {HAA: [-0.7, 0.7], HFE: [-0.6, 1.8], KFE: [-2.6, -0.1]}
  hind:  {HAA: [-0.7, 0.7], HFE: [-1.8, 0.6], KFE: [0.1, 2.6]}
# Planner-only posture bounds: base height [m] above the start footholds.
planning:
  base_height: [0.30, 0.70]
# Arm "parked" configuration used in teleop (stowed on the base).
arm_parked: [4.71238898038469, 2.8, 0.6, 0.0, 1.5, 0.0]
contact:
  foot_radius: 0.031   # [m] MuJoCo sphere centred on the foot frame; floor lowered by this amount
  mu: 0.7              # default friction coefficient of the ground
