"""NLP 3 (robust, max SUF): the paper's experiments at low rates, checked independently.

Every SUF here is recomputed with `robustness.suf_profile` (conic NLP 2) on the returned trajectory,
never taken from the NLP 3 variables; the physics with `verify.check_trajectory` (Pinocchio).
"""
import math
import os

# single-threaded OpenBLAS in IPOPT/MUMPS (read when the IPOPT plugin is first loaded): on 2 shared cores
# a second thread gives no speed-up and doubles the CPU time (kernel spinning)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from roloma_planner.cli import experiments as ex  # noqa: E402
from roloma_planner.nlp.robustness import suf_profile  # noqa: E402
from roloma_planner.trajectory import Trajectory  # noqa: E402
from roloma_planner.nlp.verify import frame_positions  # noqa: E402
from test.integration.physics import assert_physical  # noqa: E402

pytestmark = pytest.mark.timeout(300)
RATE_MANIP = 25.0     # Hz, wheel and lever (100 intervals over 4 s)
RATE_SWITCH = 20.0    # Hz, contact switching and footsteps
SUF_TOL = 1e-2        # [N] per-point comparison tolerance (the SOCPs are solved to ~1e-6)


@pytest.fixture(scope="module")
def wheel(robot):
    e = ex.wheel_lever("turn_wheel", rate_hz=RATE_MANIP, start="free", floor=False, robot=robot)
    assert e.success, {k: r.status for k, r in e.runs.items()}
    return e


@pytest.fixture(scope="module")
def lever(robot):
    e = ex.wheel_lever("pull_lever", rate_hz=RATE_MANIP, start="free", floor=False, robot=robot)
    assert e.success, {k: r.status for k, r in e.runs.items()}
    return e


@pytest.fixture(scope="module")
def switching(robot):
    e = ex.contact_switching(rate_hz=RATE_SWITCH, robot=robot)
    assert e.success, {k: r.status for k, r in e.runs.items()}
    return e


@pytest.fixture(scope="module")
def footstep(footstep_20hz):
    assert footstep_20hz.settings["rate_hz"] == RATE_SWITCH
    return footstep_20hz


def _nlp1_checks(robot, traj):
    chk = assert_physical(robot, traj)
    assert chk["ee_pos_err"] < 1e-3, chk
    return chk


def _task_local(robot, traj):
    p = traj.meta["task_params"]
    c, R = np.array(p["target_position"]), np.array(p["target_rotation"])
    knots = [t["knot"] for t in traj.meta["ee_targets"]]
    ee = frame_positions(robot, traj, robot.ee_frame)[knots]
    return (ee - c) @ R, p


def _independent_suf(robot, e):
    b = suf_profile(robot, e.runs["baseline"].trajectory).suf
    p = suf_profile(robot, e.runs["proposed"].trajectory).suf
    return b, p


def _assert_more_robust(b, p, min_increase_pct):
    assert b.shape == p.shape
    worst = int(np.argmin(p - b))
    assert np.all(p >= b - SUF_TOL), f"proposed below baseline at mesh point {worst}: {p[worst]:.3f} < {b[worst]:.3f}"
    inc = 100.0 * (p.mean() / b.mean() - 1.0)
    assert inc >= min_increase_pct, f"mean SUF {b.mean():.1f} -> {p.mean():.1f} N (+{inc:.1f} %)"


@pytest.mark.parametrize("name", ["wheel", "lever"])
def test_proposed_suf_above_baseline_everywhere(robot, name, request):
    e = request.getfixturevalue(name)
    b, p = _independent_suf(robot, e)
    _assert_more_robust(b, p, 15.0)
    assert e.runs["proposed"].trajectory.meta["objective"] == "robust"
    assert e.settings["floor"] is False                      # pure NLP 3: no per-point SUF floor


@pytest.mark.parametrize("name", ["wheel", "lever"])
def test_exact_suf_reported_beside_the_papers(name, request):
    """Every run carries the exact SUF too; it bounds the paper's from above at every mesh point, and the
    reproduce metrics compare it between baseline and proposed (how much of the gain is the bound's slack)."""
    e = request.getfixturevalue(name)
    for r in e.runs.values():
        assert r.exact_values.shape == r.suf_values.shape and np.all(r.exact_values >= r.suf_values - 1e-6)
    x = e.metrics["exact"]
    print(f"{name}: paper's SUF +{e.metrics['increase_pct']:.1f} %, exact SUF {x['baseline_mean']:.1f} -> "
          f"{x['proposed_mean']:.1f} N (+{x['increase_pct']:.1f} %)")
    assert x["baseline_mean"] == pytest.approx(float(np.mean(e.runs["baseline"].exact_values)))


def test_wheel_both_trajectories_physical_and_on_the_rim(robot, wheel):
    for who in ("baseline", "proposed"):
        traj = wheel.runs[who].trajectory
        _nlp1_checks(robot, traj)
        local, p = _task_local(robot, traj)
        assert np.abs(local[:, 2]).max() < 1e-3, who
        assert np.abs(np.linalg.norm(local[:, :2], axis=1) - p["radius"]).max() < 1e-3, who
        ang = np.unwrap(np.arctan2(local[:, 1], local[:, 0]))
        assert ang[-1] - ang[0] == pytest.approx(-2 * math.pi * p["revolutions"], abs=1e-3)


def test_lever_both_trajectories_physical_and_on_the_arc(robot, lever):
    for who in ("baseline", "proposed"):
        traj = lever.runs[who].trajectory
        _nlp1_checks(robot, traj)
        local, p = _task_local(robot, traj)
        assert np.abs(local[:, 2]).max() < 1e-3, who
        assert np.abs(np.linalg.norm(local[:, :2], axis=1) - p["length"]).max() < 1e-3, who
        ang = np.degrees(np.arctan2(local[:, 1], local[:, 0]))
        assert ang[0] == pytest.approx(p["rest_angle_deg"], abs=0.2)
        assert ang[-1] == pytest.approx(p["final_angle_deg"], abs=0.2)


def test_contact_switching_suf_drops_in_swing_and_recovers(robot, switching):
    k0, k1 = switching.extra["swing_intervals"]
    first = switching.extra["reach_knot"]
    b, p = _independent_suf(robot, switching)
    for who, s in (("baseline", b), ("proposed", p)):
        before, during, after = s[first:k0].mean(), s[k0:k1].mean(), s[k1:].mean()
        assert during < before - 1.0 and during < after - 1.0, (who, before, during, after)
    # the optimised trajectory is the more robust one, on average and while the foot is in the air
    assert p.mean() > b.mean() + 1.0
    assert p[k0:k1].mean() > b[k0:k1].mean() + 1.0


def test_contact_switching_swing_foot_free_and_clear(robot, switching):
    k0, k1 = switching.extra["swing_intervals"]
    rh = robot.legs.index(switching.extra["swing_foot"])
    clearance = switching.runs["baseline"].trajectory.meta["task_params"]["swing_clearance"]
    for who in ("baseline", "proposed"):
        traj = switching.runs[who].trajectory
        chk = _nlp1_checks(robot, traj)
        assert not traj.stance[k0:k1, rh].any() and traj.stance[:k0, rh].all() and traj.stance[k1:, rh].all()
        assert np.abs(traj.lam[k0:k1, rh]).max() == 0.0                     # zero force in the air
        assert chk["swing_force"] == 0.0
        z = frame_positions(robot, traj, robot.foot_frames[rh])[:, 2]
        assert z[(k0 + k1) // 2] >= clearance - 1e-6, who                     # clears the ground mid-swing
        assert z[k0 + 1:k1].min() > 0.0, who                                 # never below it
        assert np.abs(z[k1 + 1:]).max() < 1e-3, who                           # back on the ground
        # the three stance feet carry the weight while the foot is up
        others = [f for f in range(4) if f != rh]
        assert traj.lam[k0:k1][:, others, 2].sum(axis=1).min() > 0.5 * robot.mass * 9.81


def test_footstep_optimisation_more_robust_and_feet_moved(robot, footstep):
    suf = {k: suf_profile(robot, r.trajectory).suf for k, r in footstep.runs.items()}
    hold = footstep.extra["hold_knot"]
    for k in ("nominal", "baseline"):
        assert suf["proposed"][-1] > suf[k][-1] + 1.0, (k, suf["proposed"][-1], suf[k][-1])
        assert suf["proposed"][hold:].mean() > suf[k][hold:].mean() + 1.0
    given = np.asarray(footstep.extra["given_footholds"])
    for k in ("baseline", "proposed"):
        traj = footstep.runs[k].trajectory
        _nlp1_checks(robot, traj)
        fh = np.array([ph["foothold"] for ph in traj.meta["stance_phases"]])
        assert np.linalg.norm(fh[:, :2] - given[:, :2], axis=1).max() > 0.01, k        # feet moved > 1 cm
        # the feet really are at the optimised footholds (FK, not just the variables)
        feet = np.stack([frame_positions(robot, traj, f)[-1] for f in robot.foot_frames])
        assert np.abs(feet - fh).max() < 1e-3
    nom = footstep.runs["nominal"].trajectory
    _nlp1_checks(robot, nom)
    np.testing.assert_allclose(nom.q[:, 7:19], np.tile(robot.q_standing[7:19], (len(nom.t), 1)), atol=1e-9)


@pytest.fixture(scope="module")
def reach_baseline_suf_exact(robot):
    """The exact SUF [N] of the baseline (NLP 1) of `roloma plan reach_point --rate-hz 10`, solved here the same way
    as the planner's warm start: what its robust plans are measured against."""
    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.planner import plan

    base = plan("reach_point", params={"rate_hz": 10}, objective="baseline", robot=robot, progress=None)
    assert base.success
    return exact_suf_profile(robot, base.trajectory).suf


@pytest.mark.parametrize("formulation", [None, "paper"])
def test_cli_plan_robust_writes_npz(tmp_path, robot, formulation, capsys, reach_baseline_suf_exact):
    """`roloma plan --objective robust` solves the exact-robust NLP 3 (config/solver.yaml) unless the paper's
    formulation is asked for; either keeps the planner's default floor: the baseline's value of its own robustness
    variable (the vertex radius, or the paper's SUF), recomputed here from the returned trajectory."""
    from roloma_planner.cli.main import main
    from roloma_planner.nlp.exact_suf import vertex_radius_profile

    out = tmp_path / "robust.npz"
    extra = ["--robust-formulation", formulation] if formulation else []
    assert main(["plan", "reach_point", "--objective", "robust", "--rate-hz", "10", "--quiet", "--out", str(out)]
                + extra) == 0
    traj = Trajectory.load(out)
    assert traj.meta["objective"] == "robust"
    assert traj.meta["nlp3"]["formulation"] == (formulation or "vertices")
    assert len(traj.meta["nlp3"]["rho"]) == traj.n_intervals
    assert "baseline" in traj.meta and len(traj.meta["baseline"]["suf"]) == len(traj.t)
    assert traj.meta["checks"]["eom_rel"] < 1e-6
    N = traj.n_intervals
    if formulation == "paper":
        s = suf_profile(robot, traj).suf
        assert np.all(s >= np.asarray(traj.meta["baseline"]["suf"]) - SUF_TOL)
    else:
        V = traj.meta["nlp3"]["vertices"]
        r = vertex_radius_profile(robot, traj, V).r[:N]
        assert np.all(r >= np.asarray(traj.meta["baseline"]["vertex_radius"])[:N] - SUF_TOL)
        _check_exact_floor_measure(robot, traj, capsys.readouterr().out, reach_baseline_suf_exact)
        _check_analyze_against_baseline(out, traj, capsys)


def _check_exact_floor_measure(robot, traj, stdout: str, s_base):
    """The exact-robust plan says, even without re-solves, how it stands against the baseline's exact SUF: the
    profiles it carries are the exact SUF recomputed here (plan, and `s_base` of a baseline NLP 1 of the same problem
    solved here), the count of mesh points below and the means follow from them, and `roloma plan` prints them."""
    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.nlp.solver_settings import load_solver_settings
    from roloma_planner.planner import EXACT_FLOOR_TOL

    ef, nlp3 = traj.meta["solver"]["exact_floor"], traj.meta["nlp3"]
    assert ef["rounds_allowed"] == load_solver_settings().nlp3.exact_floor_rounds
    s_rob = exact_suf_profile(robot, traj).suf
    np.testing.assert_allclose(nlp3["baseline_suf_exact"], s_base, atol=SUF_TOL)
    np.testing.assert_allclose(nlp3["suf_exact"], s_rob, atol=SUF_TOL)
    assert ef["points_below"] == int(np.count_nonzero(s_rob < s_base - EXACT_FLOOR_TOL))
    assert np.isclose(ef["plan_mean_n"], s_rob.mean(), atol=SUF_TOL)
    assert np.isclose(ef["baseline_mean_n"], s_base.mean(), atol=SUF_TOL)
    gain = 100.0 * (ef["plan_mean_n"] / ef["baseline_mean_n"] - 1.0)
    assert f"[plan] exact SUF: mean {ef['plan_mean_n']:.1f} N against the baseline's {ef['baseline_mean_n']:.1f} N " \
           f"({gain:+.1f} %)" in stdout
    assert f"mesh points below the baseline's exact SUF {ef['points_below']} " in stdout


def _check_analyze_against_baseline(path, traj, capsys):
    """`roloma analyze --json` of an exact-robust plan compares its exact SUF, recomputed, with the baseline's
    measured when it was planned: the same count below as the planner's."""
    import json

    from roloma_planner.cli.main import main

    capsys.readouterr()
    assert main(["analyze", str(path), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["baseline_suf_exact"] == traj.meta["nlp3"]["baseline_suf_exact"]
    assert out["points_below_baseline"] == traj.meta["solver"]["exact_floor"]["points_below"]


def test_cli_plan_exact_floor_rounds(tmp_path, robot, reach_baseline_suf_exact):
    """`roloma plan --objective robust --exact-floor-rounds N`: the exact-robust plan's exact SUF, recomputed here, is
    nowhere below the baseline's (NLP 1 of the same problem, solved here the same way as the planner's warm start),
    and the plan's meta says how many re-solves and cuts it took."""
    from roloma_planner.cli.main import main
    from roloma_planner.nlp.exact_suf import exact_suf_profile

    out = tmp_path / "robust.npz"
    assert main(["plan", "reach_point", "--objective", "robust", "--rate-hz", "10", "--exact-floor-rounds", "4",
                 "--quiet", "--out", str(out)]) == 0
    traj = Trajectory.load(out)
    ef = traj.meta["solver"]["exact_floor"]
    assert ef["points_below"] == 0 and ef["rounds"] <= 4
    s_base = reach_baseline_suf_exact
    s_rob = exact_suf_profile(robot, traj).suf
    assert np.all(s_rob >= s_base - SUF_TOL), float((s_rob - s_base).min())
