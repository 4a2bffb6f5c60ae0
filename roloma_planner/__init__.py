"""roloma planner: robust loco-manipulation trajectory optimisation (no ROS in the core).

Modules
-------
robot        the robot description (Pinocchio model, joints, frames, limits)
mrp          modified Rodrigues parameters (numpy and CasADi)
dynamics     CasADi inverse dynamics, kinematics and Jacobians with an MRP base
codegen      compiled CasADi kernels, cached on disk
"""
__version__ = "0.1.0"
