"""Simulated pushes against the SUF predictions (issue 14, item 3): the physics check, the protocol's failure
criteria, and the experiment that puts measurements beside both predictions."""
import numpy as np
import pytest

from roloma_planner.cli import experiments as ex
from roloma_planner.nlp.exact_suf import exact_suf_profile
from roloma_planner.nlp.oracles import mesh_point_inputs
from roloma_planner.nlp.pd_response import pd_capacity
from roloma_planner.nlp.robustness import suf_profile
from roloma_sim.control.controller import ControllerConfig
from roloma_sim.push_test import run_push_test

BALANCE_FAILURES = {"slip", "lift", "tilt", "saturation"}


@pytest.mark.parametrize("plan_fixture", ["wheel_25hz", "lever_25hz", "footstep proposed"])
def test_measured_capacity_below_the_exact_suf_and_at_the_pd_response(robot, plan_fixture, request):
    """Physics check: pushed slowly at the held final pose from the exact SUF's worst direction, the robot fails
    by losing balance or contact, at a force no more than 10 % above the exact SUF of that mesh point (the largest
    ball of forces any admissible response resists: nothing the controller does can beat it by more than what
    the pose's deflection under the push changes). What the force follows is the PD controller's own response: its
    capacity (`pd_response.pd_capacity`) is within [0.9, 1.35] of the measured force. 'footstep proposed': the
    footstep experiment's robust plan, its footholds optimised and its base tilted ~30 deg."""
    if plan_fixture.startswith("footstep "):
        traj = request.getfixturevalue("footstep_20hz").runs[plan_fixture.split()[1]].trajectory
    else:
        traj = request.getfixturevalue(plan_fixture)
    exact = exact_suf_profile(robot, traj)
    k = traj.t.shape[0] - 1
    d = exact.direction[k]
    rep = run_push_test(traj, directions=[d], push_start=traj.duration + 0.3, rate=ex.PUSH_RATES["final"],
                        max_force=400.0, hold_after=40.0, robot=robot, **ex.PUSH_PROTOCOL)
    r = rep["results"][0]
    assert r["failure"] in BALANCE_FAILURES, r
    assert r["survived_n"] <= 1.10 * exact.suf[k], (r, exact.suf[k])
    assert r["survived_n"] > 0.3 * exact.suf[k], (r, exact.suf[k])   # the push did load the robot
    # what the measurement follows: the PD controller's own quasi-static response predicts the onset of the
    # failure (a foot leaving its cone or lifting, a joint saturating); the trial ends a little later (a foot
    # must slide 2 cm, a joint stay saturated 0.1 s, and a foot that slides sheds load onto the others)
    ctrl = ControllerConfig.from_yaml(robot)
    q, tau, lam, stance, normals, mu = mesh_point_inputs(robot, traj, k)
    pd, binds = pd_capacity(robot, q, tau, lam, stance, normals, mu, robot.ee_frame, d, ctrl.kp, ctrl.tau_max)
    print(f"{plan_fixture}: measured {r['survived_n']:.1f} N ({r['failure']}), PD response {pd:.1f} N ({binds}), "
          f"exact SUF {exact.suf[k]:.1f} N")
    assert 0.9 * pd <= r["survived_n"] <= 1.35 * pd, (r, pd, binds)


def test_protocol_failures_saturation_and_reported_gripper_deviation(robot, wheel_25hz):
    """A push straight up at the held wheel pose saturates an arm joint before any foot slips: with the protocol's
    saturation limit that ends the trial as `saturation`; without it (None) the trial runs on to a balance failure
    at a larger force. The gripper's deviation is reported, never a failure."""
    up = np.array([0.0, 0.0, 1.0])
    kw = dict(directions=[up], push_start=wheel_25hz.duration + 0.3, rate=20.0, max_force=400.0, hold_after=40.0,
              robot=robot, slip_threshold=0.02, lift_time=0.02, tilt_threshold_deg=10.0, ee_threshold=None)
    with_sat = run_push_test(wheel_25hz, saturation_time=0.1, **kw)["results"][0]
    without = run_push_test(wheel_25hz, saturation_time=None, **kw)["results"][0]
    assert with_sat["failure"] == "saturation" and "torque limit" in with_sat["detail"], with_sat
    assert without["failure"] != "saturation" and without["survived_n"] > with_sat["survived_n"], without
    assert with_sat["ee_deviation_m"] > 0.0


def test_push_decision_puts_measurements_beside_both_predictions(robot, wheel_25hz, tmp_path):
    """The reproduce experiment on one plan: each trial row has the measured force, the failure and the paper's,
    the exact and the along-direction predictions of the mesh point it starts from; mid-motion rows also the
    smallest SUF until the failure."""
    run = ex.Run("baseline", True, "Solve_Succeeded", wheel_25hz, suf_profile(robot, wheel_25hz), {}, 0, 0.0, 0.0,
                 {}, exact_suf_profile(robot, wheel_25hz))
    e = ex.push_decision({"turn_wheel baseline": run}, n_others=1, robot=robot)
    rows = e.extra["rows"]
    assert [(r["point"], r["direction"]) for r in rows] == [("final", "exact worst"), ("final", "opposite"),
                                                            ("final", "+x"), ("mid", "exact worst"),
                                                            ("mid", "opposite")]
    M = wheel_25hz.t.shape[0]
    for r in rows:
        k = M - 1 if r["point"] == "final" else M // 2
        assert r["exact_suf_n"] == pytest.approx(run.suf_exact.suf[k]) and r["paper_suf_n"] == pytest.approx(
            run.suf.suf[k])
        assert r["exact_along_n"] >= r["exact_suf_n"] - 1e-6     # the inradius is the smallest along any direction
        assert r["pd_along_n"] > 0        # (not bounded by 'exact along': the simulator's cones are circular, μ)
        assert r["pd_binding"].endswith(("slips", "lifts", "saturates")), r
        assert r["measured_n"] > 0 and r["failure"] in BALANCE_FAILURES | {"none"}
        if r["point"] == "mid" and r["failure"] != "none":
            assert r["exact_suf_window_min_n"] <= r["exact_suf_n"] + 1e-9
    m = e.metrics["turn_wheel baseline"]
    assert m["final_worst_over_exact"] == pytest.approx(rows[0]["measured_n"] / rows[0]["exact_suf_n"])
    # roloma reproduce's table and figure of it
    from roloma_planner.cli.reproduce import plot_pushes, push_table

    table = push_table(e)
    assert sum(ln.startswith("| turn_wheel baseline |") for ln in table) == len(rows)
    png = plot_pushes(e, tmp_path / "pushes.png")
    assert png.stat().st_size > 10_000


def test_held_final_pose_is_kept_not_blended_to_the_stand(robot, footstep_20hz):
    """Pushes at the held final pose push the plan's pose: its last knot is streamed as a hold
    (`Trajectory.with_hold`). A robot left at the end of its stream would blend to the safe stand after the
    controller's stand timeout, and the footstep plan's ~30 deg base tilt would fall back towards level with its
    feet sliding. Here a negligible push (under 1 N over 8 s) ends with no failure and the tilt kept."""
    traj = footstep_20hz.runs["proposed"].trajectory
    rep = run_push_test(traj, directions=[np.array([1.0, 0.0, 0.0])], push_start=traj.duration + 0.3, rate=0.1,
                        max_force=0.8, hold_after=10.0, robot=robot, **ex.PUSH_PROTOCOL)
    r = rep["results"][0]
    assert r["failure"] == "none" and r["detail"] == "reached max force", r
    assert r["survived_n"] == pytest.approx(0.8, abs=0.01)
