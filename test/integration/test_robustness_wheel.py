"""SUF analysis (NLP Problem 2): conic solution vs an independent direction sweep, a hand-computed
case, contact changes, the paper's single-NLP formulation, leg faults, other frames and the CLI."""
import json

import numpy as np
import pinocchio as pin
import pytest

from roloma_planner.nlp import robustness as R
from roloma_planner.model.contacts import friction_pyramid
from roloma_planner.model.robot import load_robot
from roloma_planner.trajectory import Trajectory
from roloma_planner.nlp.transcription import static_torques_forces

N_DIRS = 500


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def wheel(robot):
    from roloma_planner.planner import plan

    res = plan("turn_wheel", params={"rate_hz": 10}, progress=None)
    assert res.success, res.reason
    return res.trajectory


@pytest.fixture(scope="module")
def wheel_suf(robot, wheel):
    return R.suf_profile(robot, wheel)


def _static(robot, stance, q=None, dt=0.1):
    """Standing still at q on the given stance schedule (N, 4), static torques and forces."""
    q = robot.q_standing if q is None else q
    N = stance.shape[0]
    tau, lam = static_torques_forces(robot, q, stance)
    return Trajectory(np.arange(N + 1) * dt, np.tile(q, (N + 1, 1)), np.zeros((N + 1, 24)), tau, lam,
                      stance, {"mu": robot.mu})


def _check_certificate(robot, traj, res, k, tol=1e-6):
    """The returned gains satisfy eq. 17 and the robust constraints (eq. 16, 19) at mesh point k."""
    q, tau, lam, stance, normals, mu = R.mesh_point_inputs(robot, traj, k)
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


# ---- independent check -------------------------------------------------------------------------------
def test_suf_is_below_the_direction_sweep(robot, wheel, wheel_suf):
    """SUF ρ (one affine response for all directions) <= min over directions of the LP's largest
    rejectable force; the LP admits any response per direction, so only a small gap is expected."""
    res = wheel_suf
    M = wheel.t.shape[0]
    dirs = R.fibonacci_sphere(N_DIRS)
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
    assert abs(dirs.mean(axis=0)).max() < 1e-2            # spread over the whole sphere
    ratios = []
    for k in (2, M // 2, M - 3):
        q, tau, lam, stance, normals, mu = R.mesh_point_inputs(robot, wheel, k)
        alpha = R.direction_sweep(robot, q, tau, lam, stance, res.frame, dirs, normals, mu)
        amin = float(alpha.min())
        rho = float(res.suf[k])
        print(f"mesh point {k}: SUF {rho:.3f} N, sweep min {amin:.3f} N (max {alpha.max():.1f} N), "
              f"gap {amin - rho:.3f} N ({100 * (1 - rho / amin):.1f} %), binding {res.binding[k]}")
        assert rho <= amin + 1e-6
        assert rho >= 0.3 * amin
        ratios.append(rho / amin)
        # the single-direction API gives the same number
        i = int(alpha.argmin())
        a1 = R.direction_sweep_max_force(robot, q, tau, lam, stance, res.frame, dirs[i], normals, mu)
        assert a1 == pytest.approx(amin, rel=1e-7, abs=1e-7)
        _check_certificate(robot, wheel, res, k)
    assert np.all(res.suf > 0) and all(s == "optimal" for s in res.status)


def test_certificate_at_every_mesh_point(robot, wheel, wheel_suf):
    for k in range(wheel.t.shape[0]):
        _check_certificate(robot, wheel, wheel_suf, k)
    # binding constraints have (near) zero slack and carry the whole dual share
    for k in range(wheel.t.shape[0]):
        shares = np.concatenate([wheel_suf.friction_share[k].ravel(), wheel_suf.torque_share[k]])
        assert shares.sum() == pytest.approx(1.0, abs=1e-4)


# ---- a case with a known answer --------------------------------------------------------------------
def test_torque_bottleneck_matches_hand_computation(robot):
    """Arm joints are moved by no foot, so Δτ_j = −J_e[:, j]ᵀ ρ u and the SUF can be no larger than
    (τ_max,j − |τ_j|) / ‖J_e[:, j]‖. With generous leg torques and friction and a tight limit on the
    elbow, that bound is the answer."""
    stance = np.ones((4, 4), dtype=bool)
    traj = _static(robot, stance)
    tau = traj.tau[0]
    j3 = robot.joint_index("j2s6s200_joint_3")
    tmax = robot.tau_max.copy()
    tmax[:12] = 1e4
    tmax[j3] = abs(tau[j3]) + 0.5
    _, Je = R.frame_jacobians(robot, robot.q_standing, robot.ee_frame)
    col = np.linalg.norm(Je[0][:, 6:], axis=0)
    bounds = {j: (tmax[j] - abs(tau[j])) / col[j] for j in robot.arm_joint_indices if col[j] > 1e-12}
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
        _check_certificate(robot, traj, res, k)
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


# ---- the paper's formulation ------------------------------------------------------------------------------
def test_conic_and_nlp_agree(robot, wheel, wheel_suf):
    nlp = R.suf_profile_nlp(robot, wheel)
    rel = np.abs(nlp.suf - wheel_suf.suf) / np.abs(wheel_suf.suf)
    print(f"conic vs IPOPT NLP: max relative difference {rel.max():.2e}; NLP {nlp.stats}")
    assert rel.max() < 1e-4
    assert nlp.stats["return_status"] == "Solve_Succeeded"
    assert nlp.stats["n_vars"] == 37 * wheel.t.shape[0]          # ρ + 3 x 12 gains per mesh point
    assert nlp.stats["n_eq"] >= 18 * wheel.t.shape[0]
    agree = np.mean([a == b for a, b in zip(nlp.binding, wheel_suf.binding)])
    assert agree >= 0.9
    # every way of batching the SOCPs gives the same optimum
    for batch in ("loop", "block"):
        other = R.suf_profile(robot, wheel, batch=batch)
        assert np.allclose(other.suf, wheel_suf.suf, rtol=1e-6)
    assert np.allclose(R.suf_profile(robot, wheel, drop_implied=False).suf, wheel_suf.suf, rtol=1e-6)


# ---- leg faults, other frames ----------------------------------------------------------------------------
def test_leg_faults(robot, wheel, wheel_suf):
    lf = R.leg_fault_profiles(robot, wheel)
    assert set(lf.legs) == set(robot.legs)
    assert np.allclose(lf.full.suf, wheel_suf.suf, rtol=1e-6)
    for leg, r in lf.legs.items():
        assert np.all(r.suf <= lf.full.suf + 1e-6), leg
        assert r.suf_mean < lf.full.suf_mean
        f = robot.legs.index(leg)
        assert np.all(r.K_lambda[:, f] == 0.0)
        assert np.all(r.K_tau[:, robot.leg_joint_indices(leg)] == 0.0)
    means = {leg: r.suf_mean for leg, r in lf.legs.items()}
    assert lf.weakest_leg == min(means, key=means.get)
    print("leg faults, mean SUF:", {k: round(v, 2) for k, v in means.items()}, "weakest", lf.weakest_leg)
    # independent check of one faulted profile: its SUF is below the sweep with that leg fixed
    k = wheel.t.shape[0] // 2
    q, tau, lam, stance, normals, mu = R.mesh_point_inputs(robot, wheel, k)
    alpha = R.direction_sweep(robot, q, tau, lam, stance, robot.ee_frame, R.fibonacci_sphere(200), normals, mu,
                              fixed_legs=(lf.weakest_leg,))
    rho = lf.legs[lf.weakest_leg].suf[k]
    assert 0.3 * alpha.min() <= rho <= alpha.min() + 1e-6
    with pytest.raises(ValueError, match="unknown leg"):
        R.suf_profile(robot, wheel, exclude_legs=("XX",))


def test_any_frame(robot, wheel, wheel_suf):
    base = R.suf_profile(robot, wheel, frame="base")
    knee = R.suf_profile(robot, wheel, frame="LF_KFE")
    elbow = R.suf_profile(robot, wheel, frame="j2s6s200_link_3")
    for r in (base, knee, elbow):
        assert r.suf.shape == wheel_suf.suf.shape and np.all(r.suf > 0)
        assert np.abs(r.suf - wheel_suf.suf).max() > 1e-3
        _check_certificate(robot, wheel, r, 3)
    assert np.all(base.K_tau[:, robot.arm_joint_indices] == 0.0)   # base-fixed frame: J_e^limbs = 0
    # a force on the LF knee cannot be rejected if the LF leg cannot adapt
    faulted = R.suf_profile(robot, wheel, frame="LF_KFE", exclude_legs=("LF",))
    assert np.all(faulted.suf == 0.0) and set(faulted.status) == {"faulted frame"}
    with pytest.raises(ValueError, match="unknown frame"):
        R.suf_profile(robot, wheel, frame="no_such_frame")


# ---- command line -------------------------------------------------------------------------------------------
def test_analyze_command(robot, wheel, wheel_suf, tmp_path, capsys):
    from roloma_planner.cli.main import main

    path = wheel.save(tmp_path / "wheel.npz")
    out_dir = tmp_path / "suf"
    rc = main(["analyze", str(path), "--json", "--legs", "--quiet", "--out", str(out_dir)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    data = json.loads(cap.out)                      # exactly one JSON object
    M = wheel.t.shape[0]
    assert len(data["suf"]) == M and len(data["binding"]) == M
    assert np.allclose(data["suf"], wheel_suf.suf, rtol=1e-6)
    assert data["frame"] == robot.ee_frame
    assert data["suf_min"] == pytest.approx(wheel_suf.suf_min, rel=1e-6)
    assert set(data["legs"]) == set(robot.legs) and all(len(v) == M for v in data["legs"].values())
    assert data["weakest_leg"] in robot.legs
    assert (out_dir / "suf.png").stat().st_size > 1000
    lines = (out_dir / "suf.csv").read_text().splitlines()
    assert lines[0] == "t,suf,binding,suf_LF,suf_LH,suf_RF,suf_RH" and len(lines) == M + 1

    rc = main(["analyze", str(path), "--frame", "base", "--json", "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0 and json.loads(cap.out)["frame"] == "base"

    assert main(["analyze", str(tmp_path / "missing.npz")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    bad.write_text("not a trajectory")
    assert main(["analyze", str(bad)]) == 2
    assert "not a roloma trajectory" in capsys.readouterr().err
    assert main(["analyze", str(path), "--frame", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown frame 'nope'" in err and "Traceback" not in err
