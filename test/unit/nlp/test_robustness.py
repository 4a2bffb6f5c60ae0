"""SUF analysis (NLP Problem 2) on hand-built static states: a case with a known answer (a torque
bottleneck), a lifted foot, violated states. The analysis of a planned trajectory is in
test/integration/test_robustness_wheel.py."""
import numpy as np
import pinocchio as pin

from roloma_planner.nlp import robustness as R
from roloma_planner.model.statics import static_torques_forces
from roloma_planner.trajectory import Trajectory
from test.unit.nlp.certificate import check_certificate


def _static(robot, stance, q=None, dt=0.1):
    """Standing still at q on the given stance schedule (N, 4), static torques and forces."""
    q = robot.q_standing if q is None else q
    N = stance.shape[0]
    tau, lam = static_torques_forces(robot, q, stance)
    return Trajectory(np.arange(N + 1) * dt, np.tile(q, (N + 1, 1)), np.zeros((N + 1, 24)), tau, lam,
                      stance, {"mu": robot.mu})


# ---- a case with a known answer --------------------------------------------------------------------
def torque_bottleneck(robot):
    """Standing on four feet, leg torques 1e4 N m, the elbow (j2s6s200_joint_3) 0.5 N m from its limit:
    (trajectory, torque limits, elbow index, the EE Jacobian's joint-column norms, per arm joint the force
    bound (τ_max,j − |τ_j|) / ‖J_e[:, j]‖, the EE Jacobian)."""
    traj = _static(robot, np.ones((4, 4), dtype=bool))
    tau = traj.tau[0]
    j3 = robot.joint_index("j2s6s200_joint_3")
    tmax = robot.tau_max.copy()
    tmax[:12] = 1e4
    tmax[j3] = abs(tau[j3]) + 0.5
    _, Je = R.frame_jacobians(robot, robot.q_standing, robot.ee_frame)
    col = np.linalg.norm(Je[0][:, 6:], axis=0)
    bounds = {j: (tmax[j] - abs(tau[j])) / col[j] for j in robot.arm_joint_indices if col[j] > 1e-12}
    return traj, tmax, j3, col, bounds, Je[0]


def test_torque_bottleneck_matches_hand_computation(robot):
    """Arm joints are moved by no foot, so Δτ_j = −J_e[:, j]ᵀ ρ u and the SUF can be no larger than
    (τ_max,j − |τ_j|) / ‖J_e[:, j]‖. With generous leg torques and friction and a tight limit on the
    elbow, that bound is the answer."""
    traj, tmax, j3, col, bounds, _ = torque_bottleneck(robot)
    tau = traj.tau[0]
    expected = min(bounds.values())
    assert min(bounds, key=bounds.get) == j3
    for solver in ("clarabel", "ipopt"):
        res = R.suf_profile(robot, traj, solver=solver, tau_max=tmax, mu=50.0)
        assert np.allclose(res.suf, expected, rtol=1e-6, atol=1e-6), (solver, res.suf, expected)
        assert set(res.binding) == {"torque j2s6s200_joint_3"}
        assert np.allclose(res.torque_slack[:, j3], 0.0, atol=1e-6)
    # with the real limits that bound still holds
    full = R.suf_profile(robot, traj)
    real = min((robot.tau_max[j] - abs(tau[j])) / col[j] for j in robot.arm_joint_indices if col[j] > 1e-12)
    assert np.all(full.suf <= real + 1e-6)


# ---- contact changes, violated states -----------------------------------------------------------------
def _com_in_support(robot, q, feet):
    """CoM ground projection strictly inside the convex polygon of the given stance feet."""
    d = robot.model.createData()
    c = pin.centerOfMass(robot.model, d, q)[:2]
    p = robot.foot_positions(q)[list(feet), :2]
    order = np.argsort(np.arctan2(*(p - p.mean(axis=0)).T[::-1]))
    p = p[order]
    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    cross = [cross(p[(i + 1) % len(p)] - p[i], c - p[i]) for i in range(len(p))]
    return all(x > 0 for x in cross) or all(x < 0 for x in cross)


def test_lifting_a_foot_lowers_the_suf(robot):
    N = 10
    stance = np.ones((N, 4), dtype=bool)
    rh = robot.legs.index("RH")
    stance[3:7, rh] = False                      # RH swings on intervals 3..6 -> mesh points 3..6
    assert _com_in_support(robot, robot.q_standing, [f for f in range(4) if f != rh])
    traj = _static(robot, stance)
    res = R.suf_profile(robot, traj)
    lifted, planted = res.suf[3:7], np.r_[res.suf[:3], res.suf[7:]]
    print(f"SUF 4 feet {planted.min():.2f} N, RH lifted {lifted.max():.2f} N")
    assert np.all(res.friction_margin[3:7, rh] != res.friction_margin[3:7, rh])   # NaN: not a stance foot
    assert np.all(res.K_lambda[3:7, rh] == 0.0)
    assert np.all(lifted > 0.0)
    assert lifted.max() < 0.9 * planted.min()
    assert all(s == "optimal" for s in res.status)
    for k in (0, 4):
        check_certificate(robot, traj, res, k)
    # the same for the NLP formulation
    nlp = R.suf_profile_nlp(robot, traj)
    assert np.allclose(nlp.suf, res.suf, rtol=1e-4, atol=1e-6)


def test_violated_state_gives_zero_not_a_crash(robot):
    """Lifting LF: the CoM (forward, the arm is up) is outside the LH-RF-RH triangle, the static
    forces need a pulling foot; and a torque above its limit. Both give SUF 0, reported as such."""
    N = 6
    lf = robot.legs.index("LF")
    stance = np.ones((N, 4), dtype=bool)
    stance[2:4, lf] = False
    assert not _com_in_support(robot, robot.q_standing, [f for f in range(4) if f != lf])
    traj = _static(robot, stance)
    j = robot.joint_index("j2s6s200_joint_2")
    traj.tau[5, j] = robot.tau_max[j] + 1.0        # interval 5: mesh points 5 and 6
    for solver in ("clarabel", "ipopt"):
        res = R.suf_profile(robot, traj, solver=solver)
        assert np.all(res.suf[2:4] == 0.0) and np.all(res.suf[5:] == 0.0)
        assert np.all(res.suf[[0, 1, 4]] > 0.0)
        assert [res.status[k] for k in (2, 3, 5, 6)] == ["violated"] * 4
        assert res.binding[2].endswith("normal (violated)") and res.binding[2].startswith("friction")
        assert res.binding[5] == "torque j2s6s200_joint_2 (violated)"
        assert res.violated.sum() == 4
