"""Statics of the robot: joint torques and foot forces that hold a configuration at rest (Pinocchio).

Used for the planner's standing initial guess and by the controller's gravity compensation.
"""
from __future__ import annotations

import numpy as np

from roloma_planner.model.robot import RobotDescription


def static_torques_forces(robot: RobotDescription, q: np.ndarray, stance: np.ndarray):
    """Torques (N, nj) [N m] and foot forces (N, n_feet, 3) [N, world] holding configuration q at rest
    on each interval's stance feet (`stance` (N, n_feet) bool): minimum-norm forces balancing the base
    rows of the gravity wrench."""
    import pinocchio as pin

    m, d = robot.model, robot.model.createData()
    g = pin.computeGeneralizedGravity(m, d, q)
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    Js = [pin.getFrameJacobian(m, d, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED)[:3] for f in robot.foot_frames]
    N, n_feet, nb = stance.shape[0], len(robot.foot_frames), robot.n_base
    tau = np.zeros((N, robot.nj))
    lam = np.zeros((N, n_feet, 3))
    cache = {}
    for k in range(N):
        key = tuple(stance[k])
        if key not in cache:
            feet = [f for f in range(n_feet) if stance[k, f]]
            Jc = np.vstack([Js[f] for f in feet])                 # (3 nf, nv)
            A = Jc[:, :nb].T                                      # base rows
            # minimum-norm forces with a preference for vertical forces
            sol, *_ = np.linalg.lstsq(A, g[:nb], rcond=None)
            full = np.zeros((n_feet, 3))
            for i, f in enumerate(feet):
                full[f] = sol[3 * i:3 * i + 3]
            t = g[nb:] - Jc[:, nb:].T @ sol
            cache[key] = (t, full)
        tau[k], lam[k] = cache[key]
    return tau, lam
