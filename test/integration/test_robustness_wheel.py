"""SUF analysis (NLP Problem 2) of a planned wheel turn: conic solution vs an independent direction sweep,
the certificate at every mesh point, the paper's single-NLP formulation, leg faults, other frames and the
CLI. The hand-built static cases are in test/unit/nlp/test_robustness.py."""
import json

import numpy as np
import pytest

from roloma_planner.nlp import oracles as O
from roloma_planner.nlp import robustness as R
from test.unit.nlp.certificate import check_certificate

N_DIRS = 500


@pytest.fixture(scope="module")
def wheel_suf(robot, wheel_10hz):
    return R.suf_profile(robot, wheel_10hz)


# ---- independent check -------------------------------------------------------------------------------
def test_suf_is_below_the_direction_sweep(robot, wheel_10hz, wheel_suf):
    """SUF ρ (one affine response for all directions) <= min over directions of the LP's largest
    rejectable force; the LP admits any response per direction, so only a small gap is expected."""
    res = wheel_suf
    M = wheel_10hz.t.shape[0]
    dirs = O.fibonacci_sphere(N_DIRS)
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
    assert abs(dirs.mean(axis=0)).max() < 1e-2            # spread over the whole sphere
    ratios = []
    for k in (2, M // 2, M - 3):
        q, tau, lam, stance, normals, mu = O.mesh_point_inputs(robot, wheel_10hz, k)
        alpha = O.direction_sweep(robot, q, tau, lam, stance, res.frame, dirs, normals, mu)
        amin = float(alpha.min())
        rho = float(res.suf[k])
        print(f"mesh point {k}: SUF {rho:.3f} N, sweep min {amin:.3f} N (max {alpha.max():.1f} N), "
              f"gap {amin - rho:.3f} N ({100 * (1 - rho / amin):.1f} %), binding {res.binding[k]}")
        assert rho <= amin + 1e-6
        assert rho >= 0.3 * amin
        ratios.append(rho / amin)
        # the single-direction API gives the same number
        i = int(alpha.argmin())
        a1 = O.direction_sweep_max_force(robot, q, tau, lam, stance, res.frame, dirs[i], normals, mu)
        assert a1 == pytest.approx(amin, rel=1e-7, abs=1e-7)
        check_certificate(robot, wheel_10hz, res, k)
    assert np.all(res.suf > 0) and all(s == "optimal" for s in res.status)


def test_certificate_at_every_mesh_point(robot, wheel_10hz, wheel_suf):
    for k in range(wheel_10hz.t.shape[0]):
        check_certificate(robot, wheel_10hz, wheel_suf, k)
    # binding constraints have (near) zero slack and carry the whole dual share
    for k in range(wheel_10hz.t.shape[0]):
        shares = np.concatenate([wheel_suf.friction_share[k].ravel(), wheel_suf.torque_share[k]])
        assert shares.sum() == pytest.approx(1.0, abs=1e-4)


# ---- the paper's formulation ------------------------------------------------------------------------------
def test_conic_and_nlp_agree(robot, wheel_10hz, wheel_suf):
    nlp = R.suf_profile_nlp(robot, wheel_10hz)
    rel = np.abs(nlp.suf - wheel_suf.suf) / np.abs(wheel_suf.suf)
    print(f"conic vs IPOPT NLP: max relative difference {rel.max():.2e}; NLP {nlp.stats}")
    assert rel.max() < 1e-4
    assert nlp.stats["return_status"] == "Solve_Succeeded"
    assert nlp.stats["n_vars"] == 37 * wheel_10hz.t.shape[0]          # ρ + 3 x 12 gains per mesh point
    assert nlp.stats["n_eq"] >= 18 * wheel_10hz.t.shape[0]
    agree = np.mean([a == b for a, b in zip(nlp.binding, wheel_suf.binding)])
    assert agree >= 0.9
    # every way of batching the SOCPs gives the same optimum
    for batch in ("loop", "block"):
        other = R.suf_profile(robot, wheel_10hz, batch=batch)
        assert np.allclose(other.suf, wheel_suf.suf, rtol=1e-6)
    assert np.allclose(R.suf_profile(robot, wheel_10hz, drop_implied=False).suf, wheel_suf.suf, rtol=1e-6)


# ---- leg faults, other frames ----------------------------------------------------------------------------
def test_leg_faults(robot, wheel_10hz, wheel_suf):
    lf = R.leg_fault_profiles(robot, wheel_10hz)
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
    k = wheel_10hz.t.shape[0] // 2
    q, tau, lam, stance, normals, mu = O.mesh_point_inputs(robot, wheel_10hz, k)
    alpha = O.direction_sweep(robot, q, tau, lam, stance, robot.ee_frame, O.fibonacci_sphere(200), normals, mu,
                              fixed_legs=(lf.weakest_leg,))
    rho = lf.legs[lf.weakest_leg].suf[k]
    assert 0.3 * alpha.min() <= rho <= alpha.min() + 1e-6
    with pytest.raises(ValueError, match="unknown leg"):
        R.suf_profile(robot, wheel_10hz, exclude_legs=("XX",))


def test_any_frame(robot, wheel_10hz, wheel_suf):
    base = R.suf_profile(robot, wheel_10hz, frame="base")
    knee = R.suf_profile(robot, wheel_10hz, frame="LF_KFE")
    elbow = R.suf_profile(robot, wheel_10hz, frame="j2s6s200_link_3")
    for r in (base, knee, elbow):
        assert r.suf.shape == wheel_suf.suf.shape and np.all(r.suf > 0)
        assert np.abs(r.suf - wheel_suf.suf).max() > 1e-3
        check_certificate(robot, wheel_10hz, r, 3)
    assert np.all(base.K_tau[:, robot.arm_joint_indices] == 0.0)   # base-fixed frame: J_e^limbs = 0
    # a force on the LF knee cannot be rejected if the LF leg cannot adapt
    faulted = R.suf_profile(robot, wheel_10hz, frame="LF_KFE", exclude_legs=("LF",))
    assert np.all(faulted.suf == 0.0) and set(faulted.status) == {"faulted frame"}
    with pytest.raises(ValueError, match="unknown frame"):
        R.suf_profile(robot, wheel_10hz, frame="no_such_frame")


# ---- command line -------------------------------------------------------------------------------------------
def test_analyze_command(robot, wheel_10hz, wheel_suf, tmp_path, capsys):
    from roloma_planner.cli.main import main

    path = wheel_10hz.save(tmp_path / "wheel.npz")
    out_dir = tmp_path / "suf"
    rc = main(["analyze", str(path), "--json", "--legs", "--quiet", "--out", str(out_dir)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    data = json.loads(cap.out)                      # exactly one JSON object
    M = wheel_10hz.t.shape[0]
    assert len(data["suf"]) == M and len(data["binding"]) == M
    assert np.allclose(data["suf"], wheel_suf.suf, rtol=1e-6)
    assert data["frame"] == robot.ee_frame
    assert data["suf_min"] == pytest.approx(wheel_suf.suf_min, rel=1e-6)
    assert set(data["legs"]) == set(robot.legs) and all(len(v) == M for v in data["legs"].values())
    assert data["weakest_leg"] in robot.legs
    assert (out_dir / "suf.png").stat().st_size > 1000
    lines = (out_dir / "suf.csv").read_text().splitlines()
    assert lines[0] == ("t,suf,binding,suf_LF,suf_LH,suf_RF,suf_RH,suf_exact,ratio,exact_binding,"
                        "suf_exact_LF,suf_exact_LH,suf_exact_RF,suf_exact_RH")
    assert len(lines) == M + 1
    # the exact SUF beside the paper's: one value per mesh point, never below it, with the ratio
    exact = np.array(data["suf_exact"])
    assert exact.shape == (M,) and np.all(exact >= np.array(data["suf"]) - 1e-6)
    assert np.allclose(data["suf_ratio"], np.array(data["suf"]) / exact)
    assert data["suf_exact_min"] == pytest.approx(exact.min()) and len(data["exact_binding"]) == M
    for leg in robot.legs:                      # a faulted leg: the exact value bounds the paper's too
        assert np.all(np.array(data["legs_exact"][leg]) >= np.array(data["legs"][leg]) - 1e-6)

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


# ---- the exact SUF --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def wheel_exact(robot, wheel_10hz):
    from roloma_planner.nlp.exact_suf import exact_suf_profile

    return exact_suf_profile(robot, wheel_10hz)


def test_exact_suf_against_a_2000_direction_sweep(robot, wheel_10hz, wheel_exact):
    """The exact SUF is the minimum over all directions of the largest force the robot resists: never above
    a sweep's minimum (its directions are a subset), and within 0.5 % of it with 2,000 directions. The
    sweep in the returned worst direction gives the exact value."""
    M = wheel_10hz.t.shape[0]
    dirs = O.fibonacci_sphere(2000)
    for k in (0, M // 3, M // 2, M - 1):
        args = O.mesh_point_inputs(robot, wheel_10hz, k)
        q, tau, lam, stance, normals, mu = args
        sweep = O.direction_sweep(robot, q, tau, lam, stance, wheel_exact.frame, dirs, normals, mu)
        exact = float(wheel_exact.suf[k])
        print(f"mesh point {k}: exact {exact:.3f} N, sweep min {sweep.min():.3f} N")
        assert exact <= sweep.min() + 1e-6
        assert sweep.min() <= 1.005 * exact
        along = O.direction_sweep_max_force(robot, q, tau, lam, stance, wheel_exact.frame,
                                            wheel_exact.direction[k], normals, mu)
        assert along == pytest.approx(exact, rel=1e-6)


def test_exact_suf_bounds_the_papers_from_above(wheel_suf, wheel_exact):
    """One linear response for all forces (the paper's K̄λ) can do no better than any response per force."""
    assert np.all(wheel_exact.suf >= wheel_suf.suf - 1e-6)
    ratio = wheel_suf.suf / wheel_exact.suf
    print(f"paper / exact: min {ratio.min():.3f}, mean {ratio.mean():.3f}")
    assert all(s == "optimal" for s in wheel_exact.status) and all(wheel_exact.binding)
    assert np.allclose(np.linalg.norm(wheel_exact.direction, axis=1), 1.0)
