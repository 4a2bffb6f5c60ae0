"""Simulated pushes against the SUF predictions (issue 14, item 3): the physics check, the protocol's failure
criteria, and the experiment that puts measurements beside both predictions."""
import numpy as np
import pytest

from roloma_planner.cli import experiments as ex
from roloma_planner.nlp.exact_suf import exact_suf_profile
from roloma_planner.nlp.robustness import suf_profile
from roloma_sim.push_test import run_push_test

BALANCE_FAILURES = {"slip", "lift", "tilt", "saturation"}


@pytest.mark.parametrize("plan_fixture", ["wheel_25hz", "lever_25hz"])
def test_measured_capacity_does_not_exceed_the_exact_suf(robot, plan_fixture, request):
    """Physics check: pushed slowly at the held final pose from the exact SUF's worst direction, the robot fails
    by losing balance or contact, at a force no more than 10 % above the exact SUF of that mesh point (the largest
    ball of forces any admissible response resists: nothing the controller does can beat it by more than what
    the pose's deflection under the push changes)."""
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
