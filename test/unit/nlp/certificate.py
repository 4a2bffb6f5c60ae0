"""The SUF certificate: the gains a SUF analysis returns, checked against the equations they must satisfy."""
import numpy as np

from roloma_planner.model.contacts import friction_pyramid
from roloma_planner.nlp import oracles as O
from roloma_planner.nlp import robustness as R


def check_certificate(robot, traj, res, k, tol=1e-6):
    """The returned gains satisfy eq. 17 and the robust constraints (eq. 16, 19) at mesh point k."""
    q, tau, lam, stance, normals, mu = O.mesh_point_inputs(robot, traj, k)
    Js, Je = R.frame_jacobians(robot, q, res.frame)
    Js, Je = Js[0], Je[0]
    Kl, Kt, rho = res.K_lambda[k], res.K_tau[k], res.suf[k]
    resid = np.vstack([np.zeros((6, 3)), Kt]) + sum(Js[f].T @ Kl[f] for f in range(4)) + Je.T * rho
    assert np.abs(resid).max() < 1e-6 * max(1.0, rho)
    for f in range(4):
        if not stance[f]:
            assert np.all(Kl[f] == 0.0)
            continue
        A = friction_pyramid(normals[f], mu[f])
        assert np.all(A @ lam[f] + np.linalg.norm(Kl[f].T @ A.T, axis=0) <= tol * max(1.0, rho))
    assert np.all(np.abs(tau) + np.linalg.norm(Kt, axis=1) <= robot.tau_max + tol * max(1.0, rho))
