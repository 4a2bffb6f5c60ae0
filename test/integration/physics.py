"""The independent physics check of a planned trajectory, written once for every test that plans one."""
import math

import numpy as np

from roloma_planner.nlp.verify import check_trajectory


def assert_physical(robot, traj) -> dict:
    """Asserts what every NLP 1 / NLP 3 solution must satisfy, with Pinocchio (`verify.check_trajectory`) and by
    independent formulas; returns the check's figures."""
    chk = check_trajectory(robot, traj)
    # equations of motion (eq. 2) with Pinocchio's rnea at every mesh point, relative to m g
    assert chk["eom_rel"] < 1e-6, chk
    assert chk["stance_drift"] < 1e-3, chk
    assert chk["friction_viol"] <= 1e-6, chk
    assert chk["tau_viol"] <= 1e-6, chk
    assert chk["v_viol"] <= 1e-6, chk
    # forces inside the pyramid also by the independent formula: |f_t| <= mu/sqrt(2) f_n per axis
    mu = traj.meta["mu"]
    assert np.all(traj.lam[..., 2] >= -1e-9)
    assert np.all(np.abs(traj.lam[..., :2]) <= mu / math.sqrt(2) * traj.lam[..., 2:3] + 1e-6)
    assert np.all(np.abs(traj.tau) <= robot.tau_max + 1e-6)
    assert np.allclose(traj.v[0], 0) and np.allclose(traj.v[-1], 0)
    return chk
