"""The exact-robust NLP 3 (`formulation: vertices`): wheel and lever with the start fixed, as the running system
plans them. Everything is recomputed from the returned trajectories: the exact SUF with the support-LP inradius
(`exact_suf`), the vertex radius with one LP per mesh point, the physics with Pinocchio (`verify`).

What holds by construction and is checked here: the NLP's certificate (the exact SUF >= the inscribed ratio x the
vertex radius at every mesh point), the floor (the vertex radius never below the baseline's) and, from both, the
exact SUF never below the inscribed ratio x the baseline's vertex radius. What the exact cuts add
(`planner._exact_floor`): the exact SUF itself never below the baseline's at any mesh point. The measured gain of
the exact SUF's mean is small (+3 % at 12 vertices; the bound over every posture with these footholds is +9 %,
`test_suf_bound`).
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from roloma_planner.cli import experiments as ex  # noqa: E402
from roloma_planner.nlp.exact_suf import exact_suf_profile, vertex_radius_profile  # noqa: E402
from roloma_planner.nlp.verify import check_trajectory  # noqa: E402

pytestmark = pytest.mark.timeout(400)
RATE = 25.0
TOL = 1e-3           # [N] LP and NLP tolerances (the NLP's constraints hold to 1e-7 relative)
EXACT_FLOOR_ROUNDS = 3   # re-solves with exact cuts (off in config/solver.yaml: see there)


def _experiment(task, robot):
    e = ex.wheel_lever(task, rate_hz=RATE, start="fixed", floor=True, warm=None, robot=robot,
                       formulations=("vertices",), exact_floor_rounds=EXACT_FLOOR_ROUNDS)
    assert e.success, {k: r.status for k, r in e.runs.items()}
    return e


@pytest.fixture(scope="module")
def wheel(robot):
    return _experiment("turn_wheel", robot)


@pytest.fixture(scope="module")
def lever(robot):
    return _experiment("pull_lever", robot)


@pytest.mark.parametrize("name", ["wheel", "lever"])
def test_exact_robust_plan_is_physical(robot, name, request):
    traj = request.getfixturevalue(name).runs["exact-robust"].trajectory
    chk = check_trajectory(robot, traj)
    assert chk["eom_rel"] < 1e-6 and chk["stance_drift"] < 1e-3 and chk["ee_pos_err"] < 1e-3, chk
    assert chk["friction_viol"] <= 1e-6 and chk["tau_viol"] <= 1e-6, chk
    assert traj.meta["nlp3"]["formulation"] == "vertices"
    np.testing.assert_allclose(traj.q[0], request.getfixturevalue(name).runs["baseline"].trajectory.q[0], atol=1e-9)


@pytest.mark.parametrize("name", ["wheel", "lever"])
def test_certificate_floor_and_exact_gain(robot, name, request):
    e = request.getfixturevalue(name)
    base, rob = e.runs["baseline"].trajectory, e.runs["exact-robust"].trajectory
    V, N = rob.meta["nlp3"]["vertices"], rob.n_intervals
    vr_base, vr_rob = vertex_radius_profile(robot, base, V), vertex_radius_profile(robot, rob, V)
    exact_base, exact_rob = exact_suf_profile(robot, base).suf, exact_suf_profile(robot, rob).suf
    ratio = vr_rob.ratio
    # the certificate, on both plans: ratio r <= exact SUF <= r
    for vr, exact in ((vr_base, exact_base), (vr_rob, exact_rob)):
        assert np.all(ratio * vr.r <= exact + TOL) and np.all(exact <= vr.r + TOL)
    # the NLP's own claim (its variables) holds on the returned plan
    assert np.all(np.asarray(rob.meta["nlp3"]["certified_suf"]) <= exact_rob[:N] + TOL)
    # the floor: the vertex radius never below the baseline's; so the exact SUF is never below ratio x that
    assert np.all(vr_rob.r[:N] >= vr_base.r[:N] - TOL)
    assert np.all(exact_rob[:N] >= ratio * vr_base.r[:N] - TOL)
    gain = 100.0 * (exact_rob.mean() / exact_base.mean() - 1.0)
    margin = exact_rob - exact_base
    print(f"{name}: exact SUF {exact_base.mean():.1f} -> {exact_rob.mean():.1f} N ({gain:+.1f} %), smallest "
          f"per-point margin {margin.min():+.2f} N at mesh point {int(margin.argmin())}; vertex radius "
          f"{vr_base.r.mean():.1f} -> {vr_rob.r.mean():.1f} N")
    assert gain > 1.0
    # never below the baseline: the exact SUF at every mesh point, the last knot included
    assert np.all(margin >= -TOL), (margin.min(), int(margin.argmin()))
    assert rob.meta["solver"]["exact_floor"]["points_below"] == 0
    assert e.metrics["exact_robust"]["increase_pct"] == pytest.approx(gain, abs=1e-6)


def _unseen_start(robot):
    """The standing pose moved by (0.08 m, 0.04 m) and turned by -0.2 rad about z: a pose no default was tuned on."""
    return robot.standing(0.08, 0.04, -0.2)


@pytest.mark.parametrize("task", ["turn_wheel", "pull_lever"])
def test_never_below_the_baseline_at_an_unseen_pose(robot, task):
    """From an unseen start pose (start fixed, as the running system plans): the exact-robust plan is physical and
    its exact SUF is at or above the baseline's at every mesh point, its mean higher."""
    import copy

    from roloma_planner.nlp.transcription import solve
    from roloma_planner.planner import solve_robust
    from roloma_planner.tasks import get_task

    pb = get_task(task).problem(robot, _unseen_start(robot), None, {"rate_hz": RATE}, "robust", start="fixed")
    pb.robust_formulation = "vertices"
    b = copy.copy(pb)
    b.objective = "baseline"
    r1 = solve(b, progress=None)
    assert r1.success, r1.reason
    r3 = solve_robust(pb, guess=r1.trajectory, progress=None, exact_floor_rounds=EXACT_FLOOR_ROUNDS)
    assert r3.success, r3.reason
    chk = check_trajectory(robot, r3.trajectory)
    assert chk["eom_rel"] < 1e-6 and chk["friction_viol"] <= 1e-6 and chk["tau_viol"] <= 1e-6, chk
    base, rob = exact_suf_profile(robot, r1.trajectory).suf, exact_suf_profile(robot, r3.trajectory).suf
    assert np.all(rob >= base - TOL), ((rob - base).min(), int((rob - base).argmin()))
    assert rob.mean() > base.mean()
