"""roloma_planner.nlp.pd_response: the PD-held robot's linear response against the nonlinear statics it linearises
(solved independently with the feet pinned), and the capacity's binding limit."""
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import root

from roloma_planner.model.statics import static_torques_forces
from roloma_planner.nlp.pd_response import pd_capacity, pd_response


def _standing(robot):
    q0 = robot.q_standing.copy()
    tau, lam = static_torques_forces(robot, q0, np.ones((1, len(robot.foot_frames)), bool))
    return q0, tau[0], lam[0]


def _nonlinear_statics(robot, q0, tau_ff, lam0, kp, frame, f):
    """(q, λ) at rest under the force f [N, world] at `frame`: g(q) = Sᵀ(τ_ff − kp (q_j − q0_j)) + Σ J_iᵀ λ_i
    + J_eᵀ f with every foot at its position at q0."""
    m, d = robot.model, robot.model.createData()
    nv, nb, nf = m.nv, robot.n_base, len(robot.foot_frames)

    def feet(q):
        pin.framesForwardKinematics(m, d, q)
        return np.concatenate([d.oMf[robot.frame_id(ff)].translation for ff in robot.foot_frames])

    p0 = feet(q0)

    def residual(z):
        q = pin.integrate(m, q0, z[:nv])
        lam = lam0 + z[nv:].reshape(nf, 3)          # unknowns: Δq and Δλ [N], both starting at 0
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        r = pin.computeGeneralizedGravity(m, d, q).copy()
        for i, ff in enumerate(robot.foot_frames):
            r -= pin.getFrameJacobian(m, d, robot.frame_id(ff), pin.LOCAL_WORLD_ALIGNED)[:3].T @ lam[i]
        r -= pin.getFrameJacobian(m, d, robot.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)[:3].T @ f
        r[nb:] -= tau_ff - kp * z[nb:nv]
        return np.concatenate([r, feet(q) - p0])

    sol = root(residual, np.zeros(nv + 3 * nf), tol=1e-13)
    assert np.abs(residual(sol.x)).max() < 1e-8, sol.message
    return sol.x[:nv], lam0 + sol.x[nv:].reshape(nf, 3)


@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (0.3, -0.5, 0.8)])
def test_response_matches_the_nonlinear_statics(robot, direction):
    """For a small push (2 N) the deflection and the force changes of the independently solved nonlinear statics
    equal 2 N x the linear response, to 2 % of their size."""
    q0, tau, lam = _standing(robot)
    kp = np.full(robot.nj, 200.0)
    r = pd_response(robot, q0, lam, np.ones(4, bool), robot.ee_frame, direction, kp)
    F = 2.0
    dq, lam_f = _nonlinear_statics(robot, q0, tau, lam, kp, robot.ee_frame, F * r.direction)
    assert np.linalg.norm(dq - F * r.dq) <= 0.02 * np.linalg.norm(F * r.dq)
    assert np.linalg.norm((lam_f - lam) - F * r.dlam) <= 0.02 * np.linalg.norm(F * r.dlam)
    # the response balances the push: the force changes sum to minus it (nothing else carries load at rest)
    np.testing.assert_allclose(r.dlam.sum(axis=0), -r.direction, atol=1e-6)


def test_capacity_names_the_limit_that_binds(robot):
    """Pushed straight down at the gripper nothing slips or lifts before an arm joint saturates; with tiny torque
    limits on the arm that joint binds at once. The force returned puts exactly one limit on its bound."""
    q0, tau, lam = _standing(robot)
    kp = np.full(robot.nj, 300.0)
    normals, mu = np.tile([0.0, 0.0, 1.0], (4, 1)), 0.8
    s, why = pd_capacity(robot, q0, tau, lam, np.ones(4, bool), normals, mu, robot.ee_frame, (0, 0, -1), kp)
    assert 0 < s < np.inf and why.endswith("saturates"), (s, why)
    r = pd_response(robot, q0, lam, np.ones(4, bool), robot.ee_frame, (0, 0, -1), kp)
    assert np.max(np.abs(tau + s * r.dtau) / robot.tau_max) == pytest.approx(1.0, abs=1e-9)
    # sideways: a foot slips (on its cone) or lifts (zero normal force) first
    s, why = pd_capacity(robot, q0, tau, lam, np.ones(4, bool), normals, mu, robot.ee_frame, (0, 1, 0), kp,
                         tau_max=robot.tau_max * 100)
    r = pd_response(robot, q0, lam, np.ones(4, bool), robot.ee_frame, (0, 1, 0), kp)
    new = lam + s * r.dlam
    margin = np.minimum(mu * new[:, 2] - np.linalg.norm(new[:, :2], axis=1), new[:, 2])
    assert why.endswith(("slips", "lifts")) and margin.min() == pytest.approx(0.0, abs=1e-6), (why, margin)
    assert (margin > -1e-6).all()
